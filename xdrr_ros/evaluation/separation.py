# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Paper Table II (Sec. IV.A): rigid registration errors with and without structure separation.

``xdrr evaluate separation --trials N --seed S --json OUT [--levels T1,T4,T8,T12,L1] [--metrics ...]``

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

import json
import pathlib
import time
from dataclasses import asdict, dataclass

import numpy as np

from ..anatomy.labels import neighbours, sort_cranial_to_caudal
from ..geometry.pose import apply_transform, pose_vector_to_matrix
from ..registration import COARSE_SUFFIX, RegistrationConfig, add_registration_object, register
from ..geometry.patch import patch_views

METRICS = ("SSD", "NCC", "NGI", "NCC_GRAD", "NMI")
CONDITIONS = ("isolated", "superimposed")
DEFAULT_LEVELS = ("T1", "T4", "T8", "T12", "L1")
SUCCESS_MM = 2.0


@dataclass
class Case:
    """Ground truth of a spine: vertebrae (label -> VertebraModel with its world pose) and full views."""

    vertebrae: dict
    views: list
    source: str


def synthetic_case(levels=DEFAULT_LEVELS, spacing_mm=32.0):
    """A development stand-in: synthetic vertebrae stacked along z (each level with both neighbours)."""
    from ..anatomy.labels import level_index
    from .synthetic import biplanar_views, synthetic_vertebra, world_pose

    labels = set()
    for lv in levels:
        labels.update(x for x in (lv, *neighbours(lv)) if x)
    labels = sort_cranial_to_caudal(labels)
    top = level_index(labels[0])
    verts = {}
    for lv in labels:
        m = synthetic_vertebra(lv)
        m.pose = world_pose((0.0, 0.0, 0.0), (0.0, 0.0, -spacing_mm * (level_index(lv) - top)))
        verts[lv] = m
    return Case(verts, biplanar_views(size=1024, pixel_mm=0.25), "synthetic (stacked primitive vertebrae)")


def phantom_case():
    """The real-CT case from the phantom module (ground-truth meshes, landmarks, poses, views)."""
    from ._phantom_adapter import load_phantom_case

    return load_phantom_case()


def landmark_rms(fitted_world, truth_world):
    """RMS 3D distance between landmark sets (4, 3)."""
    d = np.asarray(fitted_world, float) - np.asarray(truth_world, float)
    return float(np.sqrt((d ** 2).sum(-1).mean()))


def random_starts(n, seed, t_range=5.0, r_range=10.0):
    """Seeded displacements (n, 6): translations U[-t, t] mm, rotations U[-r, r] deg per axis."""
    rng = np.random.default_rng(seed)
    return np.c_[rng.uniform(-t_range, t_range, (n, 3)), rng.uniform(-r_range, r_range, (n, 3))]


def run_separation(case, levels=DEFAULT_LEVELS, metrics=METRICS, trials=10, seed=0, config=None,
                   patch_size=128, field_mm=100.0, progress=print, full_model=False):
    """Run the experiment; returns the JSON-ready document (see module docstring).

    Targets are always rendered from the full ground-truth meshes; the registered model is the decimated
    twin (``config.coarse_faces`` faces per layer, for speed) unless ``full_model``."""
    from ..drr.renderer import MeshDRRRenderer

    cfg = config or RegistrationConfig()
    levels = [lv for lv in levels if lv in case.vertebrae]
    starts = random_starts(trials, seed)
    first = case.vertebrae[levels[0]]
    renderer = MeshDRRRenderer(patch_views(case.views, first.pose[:3, 3], patch_size, field_mm))
    for lv, m in case.vertebrae.items():
        if lv in levels and not full_model:  # the registered model: decimated twin (RegistrationConfig)
            add_registration_object(renderer, lv, m.mesh, coarse_faces=cfg.coarse_faces)
        else:
            renderer.add_object(lv, m.mesh)
    rows, examples, per_trial = [], {}, []
    t0 = time.perf_counter()
    for lv in levels:
        gt = case.vertebrae[lv]
        others = [x for x in neighbours(lv) if x and x in case.vertebrae]
        views = patch_views(case.views, gt.pose[:3, 3], patch_size, field_mm)
        renderer.set_views(views)
        targets = {"isolated": renderer.render(lv, gt.pose[None])[0],
                   "superimposed": renderer.render_objects(
                       [(lv, gt.pose[None])] + [(o, case.vertebrae[o].pose[None]) for o in others],
                       combine="sum")[0]}
        truth = gt.landmarks_world()
        for cond in CONDITIONS:
            for metric in metrics:
                errs, secs, statuses = [], [], []
                for k, dv in enumerate(starts):
                    init = gt.pose @ pose_vector_to_matrix(dv)
                    res = register(renderer, lv, views, targets[cond], init,
                                   RegistrationConfig(**{**asdict(cfg), "metric": metric, "seed": seed * 1000 + k}),
                                   landmarks_local=gt.landmarks_local)
                    e = landmark_rms(res.landmarks_world, truth)
                    errs.append(e)
                    secs.append(res.wall_time_s)
                    statuses.append(res.status.name)
                    per_trial.append({"level": lv, "condition": cond, "metric": metric, "trial": k,
                                      "start": dv.tolist(), "rms_mm": e, "seconds": res.wall_time_s,
                                      "evaluations": res.evaluations, "status": res.status.name,
                                      "confidence": res.confidence})
                    if k == 0 and metric in ("NCC", metrics[0]) and (cond, metric) not in examples:
                        examples[(cond, metric)] = {"level": lv, "condition": cond, "metric": metric,
                                                    "history": res.history, "rms_mm": e}
                errs = np.asarray(errs)
                row = {"condition": cond, "metric": metric, "level": lv,
                       "rms_mm": float(np.sqrt((errs ** 2).mean())), "median_rms_mm": float(np.median(errs)),
                       "success_rate": float((errs < SUCCESS_MM).mean()),
                       "median_seconds": float(np.median(secs)), "trials": int(len(errs)),
                       "status_counts": {s: statuses.count(s) for s in sorted(set(statuses))}}
                rows.append(row)
                progress(f"[{time.perf_counter() - t0:7.1f} s] {lv:>4} {cond:>12} {metric:>8}: "
                         f"rms {row['rms_mm']:6.2f} mm  success {row['success_rate']:.2f}  "
                         f"median {row['median_seconds']:.2f} s")
    mean = {c: {m: float(np.mean([r["rms_mm"] for r in rows if r["condition"] == c and r["metric"] == m]))
                for m in metrics} for c in CONDITIONS}
    return {
        "experiment": "paper Table II: structure separation (rigid, landmark RMS)",
        "source": case.source, "levels": levels, "metrics": list(metrics), "trials": int(trials),
        "seed": int(seed), "patch_size": int(patch_size), "field_mm": float(field_mm),
        "start_ranges": {"translation_mm": 5.0, "rotation_deg": 10.0}, "success_threshold_mm": SUCCESS_MM,
        "config": asdict(cfg), "triangles_target": {lv: int(renderer.n_triangles(lv)) for lv in levels},
        "triangles_model": {lv: int(renderer.n_triangles(lv + COARSE_SUFFIX if lv + COARSE_SUFFIX in
                                                         renderer.object_names else lv)) for lv in levels},
        "rows": rows, "mean_rms_mm": mean,
        "mean_success_rate": {c: {m: float(np.mean([r["success_rate"] for r in rows
                                                     if r["condition"] == c and r["metric"] == m]))
                                  for m in metrics} for c in CONDITIONS},
        "wall_seconds": time.perf_counter() - t0,
        "convergence_examples": list(examples.values()), "per_trial": per_trial,
    }


def plot_table(doc, path):
    """PNG of the table: rms_mm per level x metric, one block per condition (+ mean row)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics, levels = doc["metrics"], doc["levels"]
    fig, axes = plt.subplots(2, 1, figsize=(1.6 + 1.3 * len(metrics), 1.2 + 0.75 * (len(levels) + 2)))
    for ax, cond in zip(axes, ("superimposed", "isolated")):
        cells = []
        for lv in levels + ["mean"]:
            line = []
            for m in metrics:
                if lv == "mean":
                    line.append(f"{doc['mean_rms_mm'][cond][m]:.2f}")
                else:
                    r = next(r for r in doc["rows"] if r["condition"] == cond and r["metric"] == m
                             and r["level"] == lv)
                    line.append(f"{r['rms_mm']:.2f} ({100 * r['success_rate']:.0f}%)")
            cells.append(line)
        ax.axis("off")
        ax.set_title(f"{'All objects superimposed' if cond == 'superimposed' else 'Isolated vertebra'}: "
                     f"landmark RMS mm (share < {doc['success_threshold_mm']:g} mm)", fontsize=8)
        tab = ax.table(cellText=cells, rowLabels=levels + ["mean"], colLabels=[m.replace("_", " ") for m in metrics],
                       loc="center", cellLoc="center")
        tab.auto_set_font_size(False)
        tab.set_fontsize(8)
        tab.scale(1.0, 1.3)
    fig.suptitle(f"Table II, {doc['trials']} trials/cell, {doc['patch_size']} px, seed {doc['seed']}",
                 fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_convergence(examples, path):
    """PNG of convergence curves (best -cost per CMA-ES iteration, as paper Fig. 9)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = list(dict.fromkeys(ex["metric"] for ex in examples))
    fig, axes = plt.subplots(1, max(1, len(metrics)), figsize=(4.2 * max(1, len(metrics)), 3.4), squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        for ex in (e for e in examples if e["metric"] == metric):
            ax.plot(np.arange(1, len(ex["history"]) + 1), ex["history"],
                    label=f"{ex['level']} {ex['condition']} (RMS {ex['rms_mm']:.2f} mm)")
        ax.set_title(f"{metric}: best -cost per iteration (Eq. 4, Fig. 9)", fontsize=8)
        ax.set_xlabel("CMA-ES iteration (population 10)", fontsize=8)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def add_arguments(parser):
    """Arguments of ``xdrr evaluate separation``."""
    parser.add_argument("--trials", type=int, default=10, help="random starts per level (default 10)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", required=True, help="output JSON path (PNGs are written next to it)")
    parser.add_argument("--levels", default=",".join(DEFAULT_LEVELS))
    parser.add_argument("--metrics", default=",".join(METRICS))
    parser.add_argument("--patch-size", type=int, default=128, help="patch side in pixels (default 128)")
    parser.add_argument("--field-mm", type=float, default=100.0, help="patch field of view in mm")
    parser.add_argument("--popsize", type=int, default=None)
    parser.add_argument("--max-evaluations", type=int, default=None)
    parser.add_argument("--restarts", type=int, default=RegistrationConfig.restarts,
                        help="independent CMA-ES restarts while confidence is low (default: the registration's "
                             f"default, {RegistrationConfig.restarts}; 0 = one run per start as in the paper)")
    parser.add_argument("--full-model", action="store_true",
                        help="register the full ground-truth mesh instead of its decimated twin (slow)")
    parser.add_argument("--synthetic", action="store_true",
                        help="use synthetic stacked vertebrae instead of the real-CT phantom (development)")


def run(args):
    """Entry point of ``xdrr evaluate separation``."""
    levels = [x.strip() for x in args.levels.split(",") if x.strip()]
    metrics = [x.strip().upper() for x in args.metrics.split(",") if x.strip()]
    bad = [m for m in metrics if m not in METRICS]
    if bad:
        raise SystemExit(f"unknown metric(s) {bad}; choose from {METRICS}")
    case = synthetic_case(levels) if args.synthetic else phantom_case()
    missing = [lv for lv in levels if lv not in case.vertebrae]
    if missing:
        print(f"levels not in the case (skipped): {missing}")
    # The restart rule keys on NCC to the target, which is low by construction in the superimposed
    # condition: there every start gets its restarts.
    cfg = RegistrationConfig(restarts=args.restarts)
    over = {k: v for k, v in (("popsize", args.popsize), ("max_evaluations", args.max_evaluations)) if v}
    cfg = RegistrationConfig(**{**asdict(cfg), **over})
    doc = run_separation(case, levels, metrics, args.trials, args.seed, cfg, args.patch_size, args.field_mm,
                         full_model=args.full_model)
    out = pathlib.Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1))
    plot_table(doc, out.with_suffix(".table.png"))
    plot_convergence(doc["convergence_examples"], out.with_suffix(".convergence.png"))
    print(json.dumps(doc["mean_rms_mm"], indent=1))
    print(f"wrote {out}, {out.with_suffix('.table.png')}, {out.with_suffix('.convergence.png')}")
    return 0
