# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr demo``: the main job on the bundled default case, printing accuracy and timing, leaving pictures.

The default case is a seeded scoliotic variant of the real CT (phantom) with its own vertebra shapes
(anatomical shape variation), never used to train the translator. What runs today:
1. simulate the biplanar PA + LAT X-rays of the case (written as PNG);
2. initial models = the level's mean shape (the undeformed CT mesh, never the case's own varied mesh) at the
   ground-truth pose displaced by seeded errors (±5 mm, ±10° per axis, the paper's Sec. IV.A ranges),
   standing in for the automatic initialisation;
3. the X-ray -> DRR translator (shipped weights) crops each vertebra's patch about its initial model in
   both views and translates it; the middle channel is the registration target (the levels held out of the
   translator's training are printed and marked with *);
4. rigid CMA-ES registration of every complete vertebra (T1-L2) with NCC, both views (paper Eq. 4);
5. landmark RMS before / after, status, confidence and time per vertebra; pictures and JSON in ``--out``.
Per vertebra and rigid on purpose (paper Table III's setting on one case); the whole method (initialisation,
non-rigid registration, spine-model regularisation, clinical angles) is ``xdrr evaluate pipeline``, and the
main job through the ROS nodes with its MCAP recording is ``xdrr session``.
"""
from __future__ import annotations

import json
import pathlib
import time

import numpy as np

from . import cli_args as check
from .anatomy.labels import sort_cranial_to_caudal
from .evaluation.errors import landmark_rms, random_starts


def add_arguments(parser):
    parser.add_argument("--out", type=check.output_dir, default="out/demo", help="output directory (default out/demo)")
    parser.add_argument("--seed", type=check.integer(0, 2 ** 32 - 1), default=7,
                        help="seed of the case and of every random draw")
    parser.add_argument("--cobb", type=check.real(-90.0, 90.0), default=35.0,
                        help="Cobb angle of the default case, degrees")
    parser.add_argument("--patch-size", type=check.integer(16, 1024), default=128, help="DRR patch side, pixels")
    parser.add_argument("--levels", type=check.level_list, default="",
                        help="comma-separated levels (default: all complete)")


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


def _summary(params, levels, rows, timings, held_out):
    """The JSON summary of the demo run."""
    fitted = np.array([r["fitted_rms_mm"] for r in rows])
    secs = np.array([r["seconds"] for r in rows])
    return {
        "case": params, "levels": levels, "targets": "translator middle channel (shipped weights)",
        "translator_held_out_levels": held_out,
        "initial_errors": "mean shape at the ground-truth pose displaced by U[-5,5] mm, U[-10,10] deg per axis",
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


def _translate(translator, xrays, views, initial_models, seed):
    """{level: (patch views, middle channels (V, S, S), X-ray patches (V, S, S))} and a line saying what the
    translator is and what it never saw."""
    from .evaluation.pipeline import translated_targets
    from .geometry.projection import VIEW_NAMES

    displays = {n: xrays[n].display for n in VIEW_NAMES}
    targets = translated_targets(translator, displays, views, initial_models)
    meta = translator.metadata[VIEW_NAMES[0]]
    kind = "prior-guided " if translator.prior_input else ""
    line = (f"translator: shipped {kind}weights ({', '.join(VIEW_NAMES)}), {translator.size} px patches, the X-ray "
            f"patch as second target; levels held out of its training: {', '.join(meta['held_out_levels'])} "
            f"(marked *); this case (seed {seed}) is not a training variant (training seeds "
            f"{meta['train_seeds'][0]}-{meta['train_seeds'][-1]})")
    return targets, line


def _register_all(levels, initial_models, truth_models, translated, translator, seed):
    """Rigid NCC registration of every level onto the translated middle channels, the X-ray patches beside them
    (as registration_node's defaults) -> (rows, fitted, montage)."""
    from .anatomy.vertebra import VertebraModel
    from .geometry.projection import VIEW_NAMES
    from .registration import XRAY_WEIGHT, RegistrationConfig, VertebraRegistrar

    held_out = translator.metadata[VIEW_NAMES[0]]["held_out_levels"]
    registrar = VertebraRegistrar(RegistrationConfig(seed=seed, restarts=0, auxiliary_weight=XRAY_WEIGHT))
    rows, fitted_models, montage = [], {}, ([], [], [])
    for lv in levels:
        gt = truth_models[lv]
        model = initial_models[lv]          # the level's mean shape, never the patient's own mesh
        registrar.add_model(lv, model.mesh, model.landmarks_local)
        pviews, targets, xray = translated[lv]      # the middle channels in the translator's patch views
        initial_pose = initial_models[lv].pose
        res = registrar.register(lv, pviews, targets, initial_pose, auxiliary_targets=xray)
        truth = gt.landmarks_world()
        fitted_models[lv] = VertebraModel(lv, model.mesh, model.landmarks_local, res.pose)
        row = {"level": lv, "held_out_of_training": lv in held_out, "status": res.status.name,
               "confidence": res.confidence,
               "initial_rms_mm": landmark_rms(initial_models[lv].landmarks_world(), truth),
               "fitted_rms_mm": landmark_rms(fitted_models[lv].landmarks_world(), truth),
               "seconds": res.wall_time_s, "evaluations": res.evaluations}
        rows.append(row)
        print(f"{lv:>4}{'*' if lv in held_out else ' '} {row['status']:<15} conf {row['confidence']:.3f}  RMS "
              f"{row['initial_rms_mm']:5.2f} -> {row['fitted_rms_mm']:5.2f} mm  {row['seconds']:5.2f} s  "
              f"{row['evaluations']} evals")
        r = registrar.renderer  # already holds this view set and the mesh
        montage[0].append(targets)
        montage[1].append(r.render(lv, initial_pose[None])[0])
        montage[2].append(r.render(lv, res.pose[None])[0])
    return rows, fitted_models, montage


def run(args):
    import cv2

    from .anatomy.vertebra import VertebraModel
    from .geometry.pose import pose_vector_to_matrix
    from .geometry.projection import VIEW_NAMES
    from .phantom.models import ct_vertebra_models
    from .phantom.variants import make_variant
    from .phantom.xray import hu_to_mu, simulate_biplanar
    from .translation.translator import Translator

    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    timings = {}
    t0 = time.perf_counter()
    case = make_variant(seed=args.seed, cobb_deg=args.cobb, shape_variation=1.0)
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

    starts = random_starts(len(levels), args.seed)
    templates = ct_vertebra_models(levels)   # mean shapes: the undeformed CT (the variant's shapes vary about it)
    initial_models = {lv: VertebraModel(lv, templates[lv].mesh, templates[lv].landmarks_local,
                                        case.models[lv].pose @ pose_vector_to_matrix(starts[k]))
                      for k, lv in enumerate(levels)}
    t0 = time.perf_counter()
    translator = Translator(size=args.patch_size)
    translated, line = _translate(translator, xrays, views, initial_models, args.seed)
    timings["translation_s"] = time.perf_counter() - t0
    print(line)

    t0 = time.perf_counter()
    rows, fitted_models, montage = _register_all(levels, initial_models, case.models, translated, translator, args.seed)
    timings["registration_total_s"] = time.perf_counter() - t0

    summary = _summary(case.params, levels, rows, timings, translator.metadata[VIEW_NAMES[0]]["held_out_levels"])
    _write_outputs(out, summary, fitted_models, initial_models, xrays, views, montage)
    print(f"landmark RMS over {len(levels)} vertebrae: {summary['landmark_rms_mm_overall']:.2f} mm "
          f"(mean {summary['mean_landmark_rms_mm']:.2f} mm); median {summary['median_seconds_per_vertebra']:.2f} s "
          f"per vertebra, {timings['registration_total_s']:.1f} s for the spine; statuses {summary['status_counts']}")
    print(f"wrote {out}/: xray_*.png, overlay_initial.png, overlay_fitted.png, "
          "patches_target_initial_fitted.png, fitted_vertebrae.json, summary.json")
    return 0
