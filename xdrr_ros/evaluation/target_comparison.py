# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Paper Table III: rigid registration onto the X-ray patch itself vs onto the translator's middle channel.

``xdrr evaluate target --trials N --seed S --json OUT [--variants K] [--levels T4,T8,L1] [--uncertainty K]``.
Cases: K phantom variants never used in training (:func:`xdrr_ros.translation.dataset.evaluation_seeds`),
their standard radiographs, the levels held out of the translator's training by default. Each trial
displaces the ground-truth model about its own frame (U[-5, 5] mm, U[-10, 10] deg per axis, seeded, the
same starts for every metric and target); the patch is cropped about the *displaced* model, as at run time:
the level's mean shape (the undeformed CT) at the start pose, its neighbours' mean shapes displaced as
:func:`~xdrr_ros.translation.prior.displaced_prior` draws them (what a prior-guided translator sees).
Targets: ``xray`` (the z-scored X-ray patch), ``translated`` (the translator's middle channel; with
``--uncertainty K`` the per-pixel weights 1 / (1 + (sd / median sd)^2) from K dropout passes) or
``combined`` (the translated target, plus ``--xray-weight`` x NCC_GRAD against the X-ray patch per view:
``RegistrationConfig.auxiliary_weight``: how the pipeline and the nodes register). The model
registered is the variant's ground-truth mesh (the paper's experiment isolates the target's effect; the
pipeline experiment never uses it). Statuses as the registration node decides them: NCC fits by the shipped
rigid calibration (``registration/calibration.json``), the other metrics by the raw rule. Error: RMS 3D
landmark distance; ``success_rate``: share < 2 mm; ``ok_above_2mm``: trials reported OK although their error
is >= 2 mm (must be 0).
"""
from __future__ import annotations

import json
import pathlib
import time

import numpy as np

from .. import cli_args as check
from ..registration.optimiser import XRAY_WEIGHT
from ..similarity import METRICS
from .errors import SUCCESS_MM, landmark_rms, random_starts

TARGETS = ("xray", "translated", "combined")
DEFAULT_TARGETS = TARGETS


def uncertainty_weights(sd):
    """Per-pixel weights from the translator's SD (V, H, W): 1 / (1 + (sd / median positive sd)^2)."""
    sd = np.asarray(sd, float)
    pos = sd[sd > 0]
    ref = float(np.median(pos)) if pos.size else 1.0
    return 1.0 / (1.0 + (sd / ref) ** 2)


def _targets(translator, displays, views, label, initial, uncertainty):
    """{target: (patch views, images (V, S, S), weights or None, auxiliary targets or None)} of ``label``
    from the initial models ``initial`` (it and its neighbours)."""
    size = translator.size
    pviews, xray, trans, sd = [], [], [], []
    for name, view in views.items():
        out = translator.translate(displays[name], name, view, initial, uncertainty_passes=uncertainty,
                                   labels=[label])[label]
        pviews.append(view.with_patch_transform(out.a, size, size))
        xray.append(out.xray)
        trans.append(out.image[1])
        sd.append(None if out.uncertainty is None else out.uncertainty[1])
    weights = uncertainty_weights(np.stack(sd)) if uncertainty else None
    xray, trans = np.stack(xray), np.stack(trans)
    return {"xray": (pviews, xray, None, None), "translated": (pviews, trans, weights, None),
            "combined": (pviews, trans, weights, xray)}


def trial_initial_models(level, start, truth, templates, rng):
    """{label: VertebraModel} a trial crops about (module doc): ``level``'s mean shape (``templates``) at the
    ``start`` pose, its neighbours' mean shapes at their ``truth`` poses displaced by
    :func:`~xdrr_ros.translation.prior.displaced_prior` (seeded by ``rng``)."""
    from ..anatomy.vertebra import VertebraModel
    from ..translation.prior import displaced_prior, trio

    initial = {x: displaced_prior(templates[x], truth[x].pose, rng)
               for x in trio(level, truth) if x not in (None, level)}
    initial[level] = VertebraModel(level, templates[level].mesh, templates[level].landmarks_local, start)
    return initial


def trial_config(seed):
    """The registration of every trial: the defaults, statuses as the registration node decides them (the
    shipped rigid calibration for NCC fits, the raw rule for the other metrics)."""
    from ..registration import RegistrationConfig
    from ..registration.calibration import load_calibration

    return RegistrationConfig(seed=seed, calibration=load_calibration())


def run_target_comparison(trials=10, seed=0, variants=2, levels=None, metrics=METRICS, uncertainty=0,
                          targets=DEFAULT_TARGETS, progress=print, validation=False, xray_weight=XRAY_WEIGHT):
    """The Table III document (see module doc)."""
    from ..geometry.pose import pose_vector_to_matrix
    from ..phantom.models import ct_vertebra_models
    from ..registration import VertebraRegistrar
    from ..translation import dataset as ds
    from ..translation.translator import Translator

    translator = Translator()
    levels = list(levels or ds.HELD_OUT_LEVELS)
    data = ds.load_variants(ds.case_seeds(seed, variants, validation))
    templates = ct_vertebra_models()
    starts = random_starts(trials, seed)
    registrar = VertebraRegistrar(trial_config(seed))
    per_trial = []
    t0 = time.perf_counter()
    for d in data:
        displays = {n: ds.standard_display(d, n) for n in d.views}
        for lv in [x for x in levels if x in d.models]:
            gt = d.models[lv]
            name = f"{d.seed}/{lv}"
            registrar.add_model(name, gt.mesh, gt.landmarks_local)
            truth = gt.landmarks_world()
            for k, dv in enumerate(starts):
                start = gt.pose @ pose_vector_to_matrix(dv)
                rng = np.random.default_rng([seed, d.seed, k, 5])
                initial = trial_initial_models(lv, start, d.models, templates, rng)
                cases = _targets(translator, displays, d.views, lv, initial, uncertainty)
                for target in targets:
                    pviews, images, weights, aux = cases[target]
                    for metric in metrics:
                        res = registrar.register(name, pviews, images, start, weights=weights, metric=metric,
                                                 seed=seed * 1000 + k, auxiliary_targets=aux,
                                                 auxiliary_weight=0.0 if aux is None else xray_weight)
                        per_trial.append({"variant": d.seed, "level": lv, "trial": k, "target": target,
                                          "metric": metric, "rms_mm": landmark_rms(res.landmarks_world, truth),
                                          "status": res.status.name, "confidence": res.confidence,
                                          "seconds": res.wall_time_s})
            first = metrics[0]
            done = [r for r in per_trial if r["level"] == lv and r["variant"] == d.seed and r["metric"] == first]
            progress(f"[{time.perf_counter() - t0:7.1f} s] variant {d.seed} {lv}: {first} " + "  ".join(
                f"{t} {np.mean([r['rms_mm'] for r in done if r['target'] == t]):.2f} mm" for t in targets
                if done))
    doc = _document(per_trial, levels, metrics, targets, trials, seed, [d.seed for d in data], uncertainty,
                    time.perf_counter() - t0)
    return {**doc, "xray_weight": xray_weight} if "combined" in targets else doc


def _document(per_trial, levels, metrics, targets, trials, seed, seeds, uncertainty, seconds):
    rows = []
    for target in targets:
        for metric in metrics:
            for lv in levels:
                sel = [r for r in per_trial if r["target"] == target and r["metric"] == metric and r["level"] == lv]
                if not sel:
                    continue
                e = np.array([r["rms_mm"] for r in sel])
                rows.append({"target": target, "metric": metric, "level": lv, "rms_mm": float(np.sqrt((e ** 2).mean())),
                             "mean_mm": float(e.mean()), "success_rate": float((e < SUCCESS_MM).mean()),
                             "trials": len(sel)})
    sel = lambda t, m: [r for r in per_trial if r["target"] == t and r["metric"] == m]  # noqa: E731
    return {
        "experiment": "paper Table III: X-ray vs translated DRR target (rigid, landmark RMS)",
        "variant_seeds": seeds, "levels": levels, "metrics": list(metrics), "trials": trials, "seed": seed,
        "uncertainty_passes": uncertainty, "success_threshold_mm": SUCCESS_MM, "rows": rows,
        "status_rule": "NCC: the shipped rigid calibration; other metrics: the raw rule",
        "targets": list(targets),
        "mean_rms_mm": {t: {m: float(np.mean([r["rms_mm"] for r in sel(t, m)])) for m in metrics} for t in targets},
        "success_rate": {t: {m: float(np.mean([r["rms_mm"] < SUCCESS_MM for r in sel(t, m)])) for m in metrics}
                         for t in targets},
        "ok_above_2mm": {t: {m: int(sum(r["status"] == "OK" and r["rms_mm"] >= SUCCESS_MM for r in sel(t, m)))
                             for m in metrics} for t in targets},
        "wall_seconds": seconds, "per_trial": per_trial,
    }


def box_plot(doc, path):
    """Box plot of the per-trial landmark RMS per metric, one panel per target."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    targets = doc["targets"]
    fig, axes = plt.subplots(1, len(targets), figsize=(5.5 * len(targets), 3.8), squeeze=False)
    for ax, target in zip(axes[0], targets):
        data = [[r["rms_mm"] for r in doc["per_trial"] if r["target"] == target and r["metric"] == m]
                for m in doc["metrics"]]
        ax.boxplot(data, tick_labels=doc["metrics"])
        ax.axhline(SUCCESS_MM, color="r", lw=0.8, ls="--")
        ax.set_yscale("log")
        ax.set_title(f"target: {target}")
        ax.set_ylabel("landmark RMS (mm)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def add_arguments(parser):
    parser.add_argument("--trials", type=check.integer(1, 100000), default=10,
                        help="random starts per level (default 10)")
    parser.add_argument("--seed", type=check.integer(0, 2 ** 32 - 1), default=0,
                        help="evaluation seed: variants and starts (default 0)")
    parser.add_argument("--variants", type=check.integer(1, 100), default=2,
                        help="held-out phantom variants (default 2)")
    parser.add_argument("--levels", type=check.level_list, default="",
                        help="comma-separated levels (default: the held-out levels)")
    parser.add_argument("--metrics", type=check.choice_list(METRICS, upper=True), default=",".join(METRICS),
                        help="comma-separated metrics")
    parser.add_argument("--targets", type=check.choice_list(TARGETS), default=",".join(DEFAULT_TARGETS),
                        help="comma-separated targets (xray, translated, combined: the product's; default all three)")
    parser.add_argument("--xray-weight", type=check.real(0.0, 100.0), default=XRAY_WEIGHT,
                        help="combined target: weight of NCC_GRAD against the X-ray patch (default %(default)s)")
    parser.add_argument("--uncertainty", type=check.integer(0, 64), default=0,
                        help="dropout passes for uncertainty weights on the translated target (default 0: none)")
    check.add_validation_flag(parser)
    parser.add_argument("--json", type=check.output_file, required=True,
                        help="output JSON path (a box plot is written beside it)")


def run(args):
    check.check_validation_variants(args)
    metrics = [m.strip().upper() for m in args.metrics.split(",") if m.strip()]
    targets = [t.strip() for t in args.targets.split(",") if t.strip()]
    levels = [lv.strip() for lv in args.levels.split(",") if lv.strip()] or None
    out = pathlib.Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    doc = run_target_comparison(args.trials, args.seed, args.variants, levels, metrics, args.uncertainty, targets,
                                validation=args.validation, xray_weight=args.xray_weight)
    out.write_text(json.dumps(doc, indent=1))
    box_plot(doc, out.with_suffix(".boxplot.png"))
    print(json.dumps({"mean_rms_mm": doc["mean_rms_mm"], "success_rate": doc["success_rate"],
                      "ok_above_2mm": doc["ok_above_2mm"]}, indent=1))
    return 0
