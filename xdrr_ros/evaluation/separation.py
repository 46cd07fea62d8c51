# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Paper Table II (Sec. IV.A): rigid registration errors with and without structure separation.

Command line: :mod:`.separation_cli` (``xdrr evaluate separation --trials N --seed S --json OUT``).

For each level, the ground-truth vertebra (real-CT mesh and landmarks from the phantom) gives the targets in
both views (patches centred on its body centre): *isolated* (only the vertebra) and *superimposed* (the
vertebra plus its adjacent vertebrae that exist in the case, ``render_objects(..., combine="sum")``).
Each trial displaces the model from the ground truth about its own frame by translations uniform in
[-5, 5] mm and rotations uniform in [-10, 10] deg per axis (seeded; the same starts for every metric and
condition), then registers it rigidly with each metric. Error = RMS 3D distance of the four landmarks
(fitted vs ground truth). Per (condition, metric, level): ``rms_mm`` (RMS over trials and landmarks),
``success_rate`` (share of trials with landmark RMS < 2 mm), ``median_seconds``, ``trials``.
"""
from __future__ import annotations

import time
from dataclasses import asdict, replace

import numpy as np

from ..anatomy.labels import neighbours
from ..geometry.patch import patch_views
from ..geometry.pose import pose_vector_to_matrix
from ..registration import COARSE_SUFFIX, RegistrationConfig, add_registration_object, register
from ..similarity import METRICS
from .errors import SUCCESS_MM, landmark_rms, random_starts

CONDITIONS = ("isolated", "superimposed")
DEFAULT_LEVELS = ("T1", "T4", "T8", "T12", "L1")


def _renderer(case, levels, cfg, patch_size, field_mm, full_model):
    """One renderer holding every vertebra of the case: the registered levels as their decimated twins
    (``cfg.coarse_faces`` faces per layer) unless ``full_model``; targets always from the full meshes."""
    from ..drr.renderer import MeshDRRRenderer

    first = case.vertebrae[levels[0]]
    renderer = MeshDRRRenderer(patch_views(case.views, first.pose[:3, 3], patch_size, field_mm))
    for lv, m in case.vertebrae.items():
        if lv in levels and not full_model:
            add_registration_object(renderer, lv, m.mesh, coarse_faces=cfg.coarse_faces)
        else:
            renderer.add_object(lv, m.mesh)
    return renderer


def _targets(renderer, case, lv):
    """{condition: targets (V, H, W)} of level ``lv`` at its ground-truth pose (renderer views set)."""
    gt = case.vertebrae[lv]
    others = [x for x in neighbours(lv) if x and x in case.vertebrae]
    superimposed = [(lv, gt.pose[None])] + [(o, case.vertebrae[o].pose[None]) for o in others]
    return {"isolated": renderer.render(lv, gt.pose[None])[0],
            "superimposed": renderer.render_objects(superimposed, combine="sum")[0]}


def _row(cond, metric, lv, trials):
    """Table row of one (condition, metric, level) from its per-trial records."""
    errs = np.asarray([t["rms_mm"] for t in trials])
    statuses = [t["status"] for t in trials]
    return {"condition": cond, "metric": metric, "level": lv,
            "rms_mm": float(np.sqrt((errs ** 2).mean())), "median_rms_mm": float(np.median(errs)),
            "success_rate": float((errs < SUCCESS_MM).mean()),
            "median_seconds": float(np.median([t["seconds"] for t in trials])), "trials": int(len(errs)),
            "status_counts": {s: statuses.count(s) for s in sorted(set(statuses))}}


def _mean_over_levels(rows, key, metrics):
    return {c: {m: float(np.mean([r[key] for r in rows if r["condition"] == c and r["metric"] == m]))
                for m in metrics} for c in CONDITIONS}


def _model_name(renderer, lv):
    return lv + COARSE_SUFFIX if lv + COARSE_SUFFIX in renderer.object_names else lv


def run_separation(case, levels=DEFAULT_LEVELS, metrics=METRICS, trials=10, seed=0, config=None,
                   patch_size=128, field_mm=100.0, progress=print, full_model=False):
    """Run the experiment; returns the JSON-ready document (see module docstring).

    Targets are always rendered from the full ground-truth meshes; the registered model is the decimated
    twin (``config.coarse_faces`` faces per layer, for speed) unless ``full_model``."""
    cfg = config or RegistrationConfig()
    levels = [lv for lv in levels if lv in case.vertebrae]
    starts = random_starts(trials, seed)
    renderer = _renderer(case, levels, cfg, patch_size, field_mm, full_model)
    rows, examples, per_trial = [], {}, []
    t0 = time.perf_counter()
    for lv in levels:
        gt = case.vertebrae[lv]
        views = patch_views(case.views, gt.pose[:3, 3], patch_size, field_mm)
        renderer.set_views(views)
        targets, truth = _targets(renderer, case, lv), gt.landmarks_world()
        for cond in CONDITIONS:
            for metric in metrics:
                cell = []
                for k, dv in enumerate(starts):
                    res = register(renderer, lv, views, targets[cond], gt.pose @ pose_vector_to_matrix(dv),
                                   replace(cfg, metric=metric, seed=seed * 1000 + k),
                                   landmarks_local=gt.landmarks_local)
                    e = landmark_rms(res.landmarks_world, truth)
                    cell.append({"level": lv, "condition": cond, "metric": metric, "trial": k,
                                 "start": dv.tolist(), "rms_mm": e, "seconds": res.wall_time_s,
                                 "evaluations": res.evaluations, "status": res.status.name,
                                 "confidence": res.confidence})
                    if k == 0 and metric in ("NCC", metrics[0]) and (cond, metric) not in examples:
                        examples[(cond, metric)] = {"level": lv, "condition": cond, "metric": metric,
                                                    "history": res.history, "rms_mm": e}
                per_trial += cell
                row = _row(cond, metric, lv, cell)
                rows.append(row)
                progress(f"[{time.perf_counter() - t0:7.1f} s] {lv:>4} {cond:>12} {metric:>8}: "
                         f"rms {row['rms_mm']:6.2f} mm  success {row['success_rate']:.2f}  "
                         f"median {row['median_seconds']:.2f} s")
    return {
        "experiment": "paper Table II: structure separation (rigid, landmark RMS)",
        "source": case.source, "levels": levels, "metrics": list(metrics), "trials": int(trials),
        "seed": int(seed), "patch_size": int(patch_size), "field_mm": float(field_mm),
        "start_ranges": {"translation_mm": 5.0, "rotation_deg": 10.0}, "success_threshold_mm": SUCCESS_MM,
        "config": asdict(cfg), "triangles_target": {lv: int(renderer.n_triangles(lv)) for lv in levels},
        "triangles_model": {lv: int(renderer.n_triangles(_model_name(renderer, lv))) for lv in levels},
        "rows": rows, "mean_rms_mm": _mean_over_levels(rows, "rms_mm", metrics),
        "mean_success_rate": _mean_over_levels(rows, "success_rate", metrics),
        "wall_seconds": time.perf_counter() - t0,
        "convergence_examples": list(examples.values()), "per_trial": per_trial,
    }
