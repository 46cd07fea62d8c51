# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr bench register --json OUT``: wall time (and accuracy) of rigid and non-rigid registrations.

Case: one real-CT vertebra of the phantom (default L1; ``--synthetic`` for the primitive stand-in), the
phantom's biplanar C-arm views, square patches of ``--field-mm`` centred on the vertebra. Targets are DRRs
of the full ground-truth mesh (non-rigid: with known shape coefficients, uniform in +-1.5 SD); starts are
seeded displacements, translations U[-5, 5] mm and rotations U[-10, 10] deg (non-rigid: half of that). The
registered model is the decimated twin (``RegistrationConfig.coarse_faces``). Per run: wall time of the whole
``register`` call (both views, all stages), landmark RMS error, evaluations, status. ``--patch-sizes`` and
``--popsizes`` sweep the rigid case (accuracy vs speed).
"""
from __future__ import annotations

import json
import platform
import time
from dataclasses import asdict, replace

import numpy as np

from .. import cli_args as check
from . import write_json
from ..geometry.pose import apply_transform, pose_vector_to_matrix
from ..evaluation.errors import landmark_rms
from ..registration import RegistrationConfig, add_registration_object, register
from ..similarity import METRICS


def _case(level, synthetic):
    if synthetic:
        from ..drr.synthetic import ap_lat_views
        from ..evaluation.synthetic import synthetic_vertebra, world_pose

        m = synthetic_vertebra(level)
        m.pose = world_pose()
        return m, ap_lat_views(size=1024, field_mm=256.0), "synthetic"
    from ..evaluation.cases import phantom_case

    case = phantom_case([level])
    return case.vertebrae[level], case.views, case.source


def bench_rigid(model, full_views, cfg, trials, seed, patch_size, field_mm):
    """Rigid runs -> (summary dict, per-run list)."""
    from ..drr.renderer import MeshDRRRenderer
    from ..geometry.patch import patch_views

    views = patch_views(full_views, model.pose[:3, 3], patch_size, field_mm)
    r = MeshDRRRenderer(views)
    add_registration_object(r, "v", model.mesh, coarse_faces=cfg.coarse_faces)
    target = r.render("v", model.pose[None])[0]
    truth = model.landmarks_world()
    rng = np.random.default_rng(seed)
    runs = []
    for k in range(trials):
        dv = np.r_[rng.uniform(-5, 5, 3), rng.uniform(-10, 10, 3)]
        res = register(r, "v", views, target, model.pose @ pose_vector_to_matrix(dv), replace(cfg, seed=seed + k),
                       landmarks_local=model.landmarks_local)
        runs.append({"seconds": res.wall_time_s, "rms_mm": landmark_rms(res.landmarks_world, truth),
                     "evaluations": res.evaluations, "status": res.status.name, "confidence": res.confidence})
    return _summary(runs, patch_size, cfg, r), runs


def bench_nonrigid(model, full_views, cfg, trials, seed, patch_size, field_mm, n_modes):
    """Non-rigid runs (t, r, s, u) -> (summary dict, per-run list)."""
    from ..anatomy.shape_model import build_shape_model
    from ..drr.renderer import MeshDRRRenderer
    from ..geometry.patch import patch_views

    sm = build_shape_model(model.label, model.mesh, model.landmarks_local, seed=seed)
    if n_modes:
        sm = sm.truncated(n_modes)
    views = patch_views(full_views, model.pose[:3, 3], patch_size, field_mm)
    r = MeshDRRRenderer(views)
    add_registration_object(r, "v", model.mesh, modes=sm.modes, coarse_faces=cfg.coarse_faces)
    rng = np.random.default_rng(seed + 1)
    runs = []
    for k in range(trials):
        u = rng.uniform(-1.5, 1.5, sm.n_modes)
        target = r.render("v", model.pose[None], u[None])[0]
        dv = np.r_[rng.uniform(-2.5, 2.5, 3), rng.uniform(-5, 5, 3)]
        res = register(r, "v", views, target, model.pose @ pose_vector_to_matrix(dv),
                       replace(cfg, mode="nonrigid", seed=seed + k), shape_model=sm)
        fitted = apply_transform(res.pose, sm.outer(res.shape_coefficients))
        truth = apply_transform(model.pose, sm.outer(u))
        runs.append({"seconds": res.wall_time_s,
                     "rms_mm": landmark_rms(res.landmarks_world, apply_transform(model.pose, sm.landmarks(u))),
                     "mean_vertex_mm": float(np.linalg.norm(fitted - truth, axis=1).mean()),
                     "evaluations": res.evaluations, "status": res.status.name, "confidence": res.confidence})
    out = _summary(runs, patch_size, cfg, r)
    out["n_modes"] = sm.n_modes
    out["explained_variance"] = float(sm.explained_variance_ratio.sum())
    out["median_mean_vertex_mm"] = float(np.median([x["mean_vertex_mm"] for x in runs]))
    return out, runs


def _summary(runs, patch_size, cfg, renderer):
    st = [x["status"] for x in runs]
    uses_coarse = any(kind == "coarse" for kind, _ in cfg.stages)
    model = "v@coarse" if uses_coarse and "v@coarse" in renderer.object_names else "v"
    return {"median_seconds": float(np.median([x["seconds"] for x in runs])),
            "median_rms_mm": float(np.median([x["rms_mm"] for x in runs])),
            "max_rms_mm": float(np.max([x["rms_mm"] for x in runs])),
            "median_evaluations": float(np.median([x["evaluations"] for x in runs])),
            "runs": len(runs), "status_counts": {s: st.count(s) for s in sorted(set(st))},
            "patch_size": int(patch_size), "popsize": cfg.popsize, "metric": cfg.metric,
            "stages": [list(s) for s in cfg.stages],
            "triangles_model": int(renderer.n_triangles(model)), "triangles_target": int(renderer.n_triangles("v"))}


def add_arguments(parser):
    """Arguments of ``xdrr bench register``."""
    parser.add_argument("--json", type=check.output_file, metavar="OUT", help="write the results as JSON to OUT")
    parser.add_argument("--level", type=check.level, default="L1")
    parser.add_argument("--trials", type=check.integer(0, 100000), default=10, help="rigid runs (default 10)")
    parser.add_argument("--nonrigid-trials", type=check.integer(0, 100000), default=5)
    parser.add_argument("--n-modes", type=check.integer(0, 100), default=0,
                        help="non-rigid: keep this many modes (0: 95 %% var)")
    parser.add_argument("--seed", type=check.integer(0, 2 ** 32 - 1), default=0)
    parser.add_argument("--patch-size", type=check.integer(16, 1024), default=128)
    parser.add_argument("--field-mm", type=check.real(1.0, 1000.0), default=100.0)
    parser.add_argument("--metric", type=str.upper, choices=METRICS, default="NCC")
    parser.add_argument("--restarts", type=check.integer(0, 20), default=None)
    parser.add_argument("--stages", default="", help="e.g. 'coarse:1,full:1' (default: the config's)")
    parser.add_argument("--patch-sizes", type=check.int_list(16, 1024), default="", help="rigid sweep, e.g. 64,128")
    parser.add_argument("--popsizes", type=check.int_list(4, 200), default="", help="rigid sweep, e.g. 6,10,14")
    parser.add_argument("--synthetic", action="store_true", help="primitive stand-in instead of the real CT")


def run(args):
    """Entry point of ``xdrr bench register``."""
    model, views, source = _case(args.level, args.synthetic)
    cfg = RegistrationConfig(metric=args.metric.upper())
    if args.restarts is not None:
        cfg = replace(cfg, restarts=args.restarts)
    if args.stages:
        cfg = replace(cfg, stages=tuple((a, int(b)) for a, b in (x.split(":") for x in args.stages.split(","))))
    t0 = time.perf_counter()
    rigid, rigid_runs = ({}, [])
    if args.trials > 0:
        rigid, rigid_runs = bench_rigid(model, views, cfg, args.trials, args.seed, args.patch_size, args.field_mm)
        print(f"rigid: median {rigid['median_seconds']:.3f} s, median RMS {rigid['median_rms_mm']:.3f} mm, "
              f"{rigid['status_counts']}")
    nonrigid, nonrigid_runs = ({}, [])
    if args.nonrigid_trials > 0:
        nonrigid, nonrigid_runs = bench_nonrigid(model, views, cfg, args.nonrigid_trials, args.seed,
                                                 args.patch_size, args.field_mm, args.n_modes)
        print(f"non-rigid: median {nonrigid['median_seconds']:.3f} s, median mean vertex distance "
              f"{nonrigid['median_mean_vertex_mm']:.3f} mm, {nonrigid['status_counts']}")
    sweep = []
    for ps in [int(x) for x in args.patch_sizes.split(",") if x.strip()]:
        for pop in [int(x) for x in args.popsizes.split(",") if x.strip()] or [cfg.popsize]:
            s, _ = bench_rigid(model, views, replace(cfg, popsize=pop), args.trials, args.seed, ps, args.field_mm)
            sweep.append(s)
            print(f"sweep patch {ps} pop {pop}: median {s['median_seconds']:.3f} s, median RMS "
                  f"{s['median_rms_mm']:.3f} mm, max {s['max_rms_mm']:.3f} mm, {s['status_counts']}")
    doc = {"benchmark": "register", "source": source, "level": args.level, "seed": args.seed,
           "machine": {"cpus": __import__("os").cpu_count(), "platform": platform.platform()},
           "median_seconds_rigid": rigid.get("median_seconds"),
           "median_seconds_nonrigid": nonrigid.get("median_seconds"),
           "patch_size": args.patch_size, "field_mm": args.field_mm, "counts": {
               "rigid": rigid.get("runs", 0), "nonrigid": nonrigid.get("runs", 0)},
           "rigid": rigid, "nonrigid": nonrigid, "sweep": sweep, "config": asdict(cfg),
           "rigid_runs": rigid_runs, "nonrigid_runs": nonrigid_runs, "wall_seconds": time.perf_counter() - t0}
    brief = {k: doc[k] for k in ("median_seconds_rigid", "median_seconds_nonrigid", "patch_size", "counts")}
    print(json.dumps(brief, indent=1))
    if args.json:
        write_json(args.json, doc)
    return 0
