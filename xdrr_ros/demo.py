# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr demo``: the main job on the bundled default case, printing accuracy and timing, leaving pictures.

The default case is a seeded scoliotic variant of the real CT (phantom). What runs today:
1. simulate the biplanar PA + LAT X-rays of the case (written as PNG with the ground-truth silhouettes);
2. targets = the ground-truth DRR patches' middle channel. The X-ray -> DRR translator is not built yet, so
   this stage is an *oracle* stand-in and the demo says so; it becomes the translator's output when it lands;
3. initial models = the ground truth displaced by seeded errors (±5 mm, ±10° per axis, the paper's
   Sec. IV.A ranges), standing in for the automatic initialisation;
4. rigid CMA-ES registration of every complete vertebra (T1-L2) with NCC, both views (paper Eq. 4);
5. landmark RMS before / after, status, confidence and time per vertebra; pictures and JSON in ``--out``.
The spine model, the ROS nodes and the MCAP recording of the session come with their issues.
"""
from __future__ import annotations

import json
import pathlib
import time

import numpy as np

from .anatomy.labels import sort_cranial_to_caudal
from .evaluation.errors import landmark_rms, random_starts


def add_arguments(parser):
    parser.add_argument("--out", default="out/demo", help="output directory (default out/demo)")
    parser.add_argument("--seed", type=int, default=7, help="seed of the case and of every random draw")
    parser.add_argument("--cobb", type=float, default=35.0, help="Cobb angle of the default case, degrees")
    parser.add_argument("--patch-size", type=int, default=128, help="DRR patch side, pixels")
    parser.add_argument("--levels", default="", help="comma-separated levels (default: all complete)")


def _patch_montage(targets, initial, fitted):
    """Rows = vertebrae, columns per view: target | initial DRR | fitted DRR, each scaled to its maximum."""
    rows = []
    for tgt, ini, fit in zip(targets, initial, fitted):
        tiles = []
        for v in range(tgt.shape[0]):
            for im in (tgt[v], ini[v], fit[v]):
                tiles.append(im / max(float(im.max()), 1e-6))
        rows.append(np.hstack(tiles))
    return np.vstack(rows)


def _summary(params, levels, rows, timings):
    """The JSON summary of the demo run."""
    fitted = np.array([r["fitted_rms_mm"] for r in rows])
    secs = np.array([r["seconds"] for r in rows])
    return {
        "case": params, "levels": levels, "targets": "ground-truth DRR patches (oracle translator)",
        "initial_errors": "ground truth displaced by U[-5,5] mm, U[-10,10] deg per axis (seeded)",
        "rows": rows, "mean_landmark_rms_mm": float(fitted.mean()),
        "landmark_rms_mm_overall": float(np.sqrt((fitted ** 2).mean())),
        "median_seconds_per_vertebra": float(np.median(secs)), "timings": timings,
        "status_counts": {s: sum(r["status"] == s for r in rows) for s in sorted({r["status"] for r in rows})},
    }


def _write_outputs(out, summary, fitted_models, initial_models, xrays, views, montage):
    """fitted_vertebrae.json, summary.json, the overlays and the patch montage under ``out``."""
    import cv2

    from .anatomy.vertebra_io import dump_vertebrae, vertebra_record
    from .geometry.projection import VIEW_NAMES
    from .phantom.simulate_cli import overlay_picture

    dump_vertebrae([vertebra_record(lv, m.pose, m.landmarks_local) for lv, m in fitted_models.items()],
                   out / "fitted_vertebrae.json")
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    displays = {n: xrays[n].display for n in VIEW_NAMES}
    cv2.imwrite(str(out / "overlay_initial.png"), overlay_picture(displays, views, initial_models))
    cv2.imwrite(str(out / "overlay_fitted.png"), overlay_picture(displays, views, fitted_models))
    cv2.imwrite(str(out / "patches_target_initial_fitted.png"),
                np.round(255 * np.clip(_patch_montage(*montage), 0, 1)).astype(np.uint8))


def run(args):
    import cv2

    from .anatomy.vertebra import VertebraModel
    from .geometry.pose import pose_vector_to_matrix
    from .geometry.projection import VIEW_NAMES
    from .phantom.ground_truth import ground_truth_patches
    from .phantom.variants import make_variant
    from .phantom.xray import hu_to_mu, simulate_biplanar
    from .registration import RegistrationConfig, VertebraRegistrar

    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    timings = {}
    t0 = time.perf_counter()
    case = make_variant(seed=args.seed, cobb_deg=args.cobb)
    views = {n: case.views[n] for n in VIEW_NAMES}
    requested = [lv.strip() for lv in args.levels.split(",") if lv.strip()] if args.levels else list(case.models)
    unknown = [lv for lv in requested if lv not in case.models]
    if unknown:
        print(f"levels not in the case (skipped): {unknown}; complete levels: {list(case.models)}")
    levels = sort_cranial_to_caudal([lv for lv in requested if lv in case.models])
    timings["case_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    xrays = simulate_biplanar(hu_to_mu(case.hu), case.affine, views, seed=args.seed)
    timings["xray_simulation_s"] = time.perf_counter() - t0
    for n, im in xrays.items():
        cv2.imwrite(str(out / f"xray_{n}.png"), np.round(im.display * 65535).astype(np.uint16))

    t0 = time.perf_counter()
    patches = ground_truth_patches(case.models, views, levels=levels, size=args.patch_size)
    timings["targets_s"] = time.perf_counter() - t0
    print("translator: not built yet -> targets are the ground-truth DRR patches (oracle stand-in)")

    starts = random_starts(len(levels), args.seed)
    registrar = VertebraRegistrar(RegistrationConfig(seed=args.seed))
    rows, fitted_models, initial_models, montage = [], {}, {}, ([], [], [])
    t_all = time.perf_counter()
    for k, lv in enumerate(levels):
        gt = case.models[lv]
        registrar.add_model(lv, gt.mesh, gt.landmarks_local)
        pviews = [patches[lv][n].view for n in VIEW_NAMES]
        targets = np.stack([patches[lv][n].image[1] for n in VIEW_NAMES])  # middle channel
        initial_pose = gt.pose @ pose_vector_to_matrix(starts[k])
        res = registrar.register(lv, pviews, targets, initial_pose)
        truth = gt.landmarks_world()
        initial_models[lv] = VertebraModel(lv, gt.mesh, gt.landmarks_local, initial_pose)
        fitted_models[lv] = VertebraModel(lv, gt.mesh, gt.landmarks_local, res.pose)
        row = {"level": lv, "status": res.status.name, "confidence": res.confidence,
               "initial_rms_mm": landmark_rms(initial_models[lv].landmarks_world(), truth),
               "fitted_rms_mm": landmark_rms(fitted_models[lv].landmarks_world(), truth),
               "seconds": res.wall_time_s, "evaluations": res.evaluations}
        rows.append(row)
        print(f"{lv:>4}  {row['status']:<15} conf {row['confidence']:.3f}  landmark RMS "
              f"{row['initial_rms_mm']:5.2f} -> {row['fitted_rms_mm']:5.2f} mm  {row['seconds']:5.2f} s  "
              f"{row['evaluations']} evals")
        r = registrar.renderer  # already holds this view set and the mesh
        montage[0].append(targets)
        montage[1].append(r.render(lv, initial_pose[None])[0])
        montage[2].append(r.render(lv, res.pose[None])[0])
    timings["registration_total_s"] = time.perf_counter() - t_all

    summary = _summary(case.params, levels, rows, timings)
    _write_outputs(out, summary, fitted_models, initial_models, xrays, views, montage)
    print(f"landmark RMS over {len(levels)} vertebrae: {summary['landmark_rms_mm_overall']:.2f} mm "
          f"(mean {summary['mean_landmark_rms_mm']:.2f} mm); median {summary['median_seconds_per_vertebra']:.2f} s "
          f"per vertebra, {timings['registration_total_s']:.1f} s for the spine; statuses {summary['status_counts']}")
    print(f"wrote {out}/: xray_*.png, overlay_initial.png, overlay_fitted.png, "
          "patches_target_initial_fitted.png, fitted_vertebrae.json, summary.json")
    return 0
