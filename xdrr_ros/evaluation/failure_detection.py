# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Failure detection: good fits and injected faults, the confidence calibration and its detection rates.

Cases, per registration mode (a calibration holds for the fits it was fitted on):

- ``rigid`` (:func:`run_cases`): for every phantom variant (never a training variant), level and seeded start
  (U[-5, 5] mm, U[-10, 10] deg per axis, as Table III) the variant's ground-truth mesh is registered rigidly
  with NCC (the rigid experiment isolates the target, as Table III);
- ``nonrigid`` (:func:`run_pipeline_cases`): the pipeline's fits (Table IV set-up, :mod:`.pipeline`): per
  variant and trial (its own simulated body-centre detections) every level's mean shape from the initial
  spine, registered non-rigidly (pose, scale, shape modes) with NCC;

onto the target of a *condition* — ``translated`` (the translator's middle channel, the product path) or
``oracle`` (the ground-truth DRR of the crop: what a perfect translator would give) — as it is, or with one
of the :data:`FAULTS` injected:

- ``wrong_vertebra``: the patch pair of the cranial neighbour (caudal for the first level) delivered under
  this vertebra's label (its own crop geometry);
- ``shifted_10mm``: the first view's patch cropped about the model moved 10 mm cranially (the vertebra
  itself stays), delivered with the unshifted crop's geometry (one view's patch transform off by 10 mm; a
  shift of both views alike would be a consistent pose 10 mm away, which no image measure can tell);
- ``noise``: Gaussian noise with the SD of the target added (seeded);
- ``saturated``: the target clipped at 40 % of its maximum (a saturated detector);
- ``blank``: an all-zero target;
- ``wrong_view``: the two views' targets swapped.

Truth: a fit is *good* when its landmark RMS is below 2 mm (:data:`~.errors.SUCCESS_MM`), whatever was
injected. A fit is *flagged* when its status is not OK. Detection rate = flagged bad / bad; false-alarm rate =
flagged good / good. The calibration (:func:`xdrr_ros.registration.calibration.fit_calibration`) is fitted on
the calibration variants' cases and measured on the test variants' cases (disjoint seeds).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..registration.calibration import result_features
from .errors import SUCCESS_MM, landmark_rms, random_starts

CONDITIONS = ("translated", "oracle")
FAULTS = ("none", "wrong_vertebra", "shifted_10mm", "noise", "saturated", "blank", "wrong_view")
SHIFT_MM = 10.0


def _crop_targets(condition, translator, oracle, displays, views, model, truth):
    """(patch views, targets (2, S, S)) of ``condition`` for the translator's crop about ``model`` (the oracle
    DRR of ``truth`` rendered with ``oracle``)."""
    from .pipeline import oracle_targets, translated_targets

    one = {model.label: model}
    if condition == "translated":
        return translated_targets(translator, displays, views, one)[model.label]
    return oracle_targets({model.label: truth}, views, one, translator.size, translator.crop_transform,
                          oracle)[model.label]


def _neighbour(order, level):
    """The level whose patch the ``wrong_vertebra`` fault delivers: the cranial neighbour (caudal for the first)."""
    i = order.index(level)
    return order[i - 1] if i > 0 else order[i + 1]


class FaultInputs(NamedTuple):
    """What :func:`faulty_target` draws from: the patch views and targets of the true crop, the (views,
    targets) of the neighbour's crop and of the shifted crop (None unless their fault is asked for)."""

    pviews: list
    images: np.ndarray
    neighbour: tuple | None
    shifted: tuple | None

    def with_fault(self, fault, rng):
        """:func:`faulty_target` of these inputs."""
        return faulty_target(fault, self.pviews, self.images, rng, self.neighbour, self.shifted)


def _fault_inputs(crop, init, gt, near, other, faults):
    """:class:`FaultInputs` from ``crop(model, truth)`` about ``init`` (truth ``gt``), about ``near`` (the
    neighbour ``other``) and about ``init`` moved :data:`SHIFT_MM`, the last two only when their fault is
    asked for."""
    return FaultInputs(*crop(init, gt), crop(near, other) if "wrong_vertebra" in faults else None,
                       crop(_shifted(init, SHIFT_MM), gt) if "shifted_10mm" in faults else None)


def _shifted(model, mm):
    """The model moved ``mm`` along the world's cranial axis."""
    from dataclasses import replace

    pose = model.pose.copy()
    pose[2, 3] += mm
    return replace(model, pose=pose)


def faulty_target(fault, pviews, images, rng, neighbour=None, shifted=None):
    """(patch views, targets) with ``fault`` injected (see module doc); ``neighbour`` / ``shifted``: the
    (views, targets) of the neighbour's crop / of the shifted crop."""
    if fault == "none":
        return pviews, images
    if fault == "wrong_vertebra":
        return neighbour
    if fault == "shifted_10mm":
        return pviews, np.stack([shifted[1][0], *images[1:]])
    if fault == "noise":
        return pviews, images + rng.normal(0.0, 1.0, images.shape) * images.std(axis=(1, 2), keepdims=True)
    if fault == "saturated":
        return pviews, np.minimum(images, 0.4 * images.max(axis=(1, 2), keepdims=True))
    if fault == "blank":
        return pviews, np.zeros_like(images)
    if fault == "wrong_view":
        return pviews, images[::-1].copy()
    raise ValueError(f"unknown fault {fault!r}")


def _variant_cases(d, translator, oracle, registrar, levels, starts, conditions, faults, seed):
    """Rows of one variant: every level x start x condition x fault (see module doc)."""
    from ..anatomy.labels import sort_cranial_to_caudal
    from ..anatomy.vertebra import VertebraModel
    from ..geometry.pose import pose_vector_to_matrix
    from ..translation import dataset as ds

    displays = {n: ds.standard_display(d, n) for n in d.views}
    order = list(sort_cranial_to_caudal(d.models))
    rows = []
    for lv in [x for x in levels if x in d.models]:
        gt = d.models[lv]
        name = f"{d.seed}/{lv}"
        registrar.add_model(name, gt.mesh, gt.landmarks_local)
        other = d.models[_neighbour(order, lv)]
        for k, dv in enumerate(starts):
            init = VertebraModel(lv, gt.mesh, gt.landmarks_local, gt.pose @ pose_vector_to_matrix(dv))
            near = VertebraModel(lv, other.mesh, other.landmarks_local, other.pose @ pose_vector_to_matrix(dv))
            rng = np.random.default_rng([seed, d.seed, order.index(lv), k])
            for condition in conditions:
                crop = lambda m, t: _crop_targets(condition, translator, oracle, displays, d.views, m, t)  # noqa: E731
                inputs = _fault_inputs(crop, init, gt, near, other, faults)
                for fault in faults:
                    pv, tg = inputs.with_fault(fault, rng)
                    res = registrar.register(name, pv, np.asarray(tg, np.float32), init.pose, seed=seed * 1000 + k)
                    rows.append(_row(res, registrar.config, gt.landmarks_world(), d.seed, lv, k, condition, fault))
        registrar.remove_model(name)
    return rows


def _row(res, cfg, truth, variant, level, trial, condition, fault):
    """One case's record: truth, status, raw confidence and calibration features."""
    feats = result_features(res, cfg.translation_range_mm, cfg.rotation_range_deg)
    rms = landmark_rms(res.landmarks_world, truth) if res.landmarks_world is not None else float("inf")
    return {"variant": variant, "level": level, "trial": trial, "condition": condition, "fault": fault,
            "rms_mm": rms, "good": bool(rms < SUCCESS_MM), "status": res.status.name,
            "confidence": float(res.confidence), "features": feats.tolist()}


def _pipeline_variant_cases(d, setup, oracle, levels, trials, conditions, faults, seed):
    """Rows of one variant in the non-rigid set-up: every trial x condition x fault, all ``levels`` of a
    condition and fault registered in one batch (see module doc)."""
    from dataclasses import replace

    from ..anatomy.labels import sort_cranial_to_caudal
    from ..spine.initialisation import DEFAULT_DETECTION_SD_MM
    from ..translation import dataset as ds
    from .pipeline import initial_spine

    displays = {n: ds.standard_display(d, n) for n in d.views}
    order = list(sort_cranial_to_caudal(d.models))
    levels = [lv for lv in (levels or setup.templates) if lv in d.models and lv in setup.templates]
    cfg = setup.registrar.config
    rows = []
    for k in range(trials):
        trial_seed = d.seed + 7919 * k   # k = 0: the detections the pipeline itself draws for this variant
        _, initial = initial_spine(setup, {lv: d.models[lv] for lv in setup.templates}, trial_seed,
                                   DEFAULT_DETECTION_SD_MM)
        rng = np.random.default_rng([seed, d.seed, k])
        for condition in conditions:
            def crop(m, t, condition=condition):
                return _crop_targets(condition, setup.translator, oracle, displays, d.views, m, t)

            inputs = {}
            for lv in levels:
                other = _neighbour(order, lv)
                inputs[lv] = _fault_inputs(crop, initial[lv], d.models[lv], replace(initial[other], label=lv),
                                           d.models[other], faults)
            for fault in faults:
                tasks = []
                for lv in levels:
                    pv, tg = inputs[lv].with_fault(fault, rng)
                    tasks.append((lv, pv, np.asarray(tg, np.float32), initial[lv].pose))
                results = setup.registrar.register_all(tasks, seed=trial_seed)
                rows += [_row(results[lv], cfg, d.models[lv].landmarks_world(), d.seed, lv, k, condition, fault)
                         for lv in levels]
    return rows


def run_pipeline_cases(seeds, levels, trials, seed, translator, workers=1, conditions=CONDITIONS, faults=FAULTS,
                       progress=print):
    """Rows for every variant seed in the non-rigid set-up (see module doc) with ``translator`` (as
    :func:`run_cases`), ``levels`` None: every level of the spine; the pipeline's registration
    (:func:`~xdrr_ros.evaluation.pipeline.build_setup`, NCC, no restarts, no calibration: the raw rule) over
    ``workers`` processes."""
    from dataclasses import replace

    from ..drr.renderer import MeshDRRRenderer
    from ..translation import dataset as ds
    from .pipeline import build_setup, pipeline_config

    setup = replace(build_setup(pipeline_config(calibrated=False, seed=seed), workers=workers, targets="oracle"),
                    translator=translator)
    oracle = MeshDRRRenderer()
    rows = []
    try:
        for d in ds.load_variants(seeds):
            rows += _pipeline_variant_cases(d, setup, oracle, levels, trials, conditions, faults, seed)
            progress(f"variant {d.seed}: {len(rows)} cases")
    finally:
        setup.registrar.close()
    return rows


def run_cases(seeds, levels, trials, seed, translator, conditions=CONDITIONS, faults=FAULTS, progress=print):
    """Rows for every variant seed (see module doc) with ``translator`` (a loaded
    :class:`~xdrr_ros.translation.translator.Translator`); registration without calibration (the raw rule)."""
    from ..drr.renderer import MeshDRRRenderer
    from ..registration import RegistrationConfig, VertebraRegistrar
    from ..translation import dataset as ds

    oracle = MeshDRRRenderer()
    registrar = VertebraRegistrar(RegistrationConfig(seed=seed))
    starts = random_starts(trials, seed)
    rows = []
    for d in ds.load_variants(seeds):
        rows += _variant_cases(d, translator, oracle, registrar, levels, starts, conditions, faults, seed)
        progress(f"variant {d.seed}: {len(rows)} cases")
    return rows


def _flagged_by(rows, calibration):
    """Per row: flagged (not OK) under ``calibration`` (None: the raw rule's recorded status)."""
    if calibration is None:
        return np.array([r["status"] != "OK" for r in rows])
    ok = calibration.ok(np.array([r["features"] for r in rows]))
    return np.array([r["status"] == "FAILED" or not o for r, o in zip(rows, ok)])


def rates(rows, calibration=None):
    """Detection and false-alarm rates (with counts) of ``rows`` under ``calibration`` (None: raw rule)."""
    if not rows:
        return {"n": 0}
    flagged = _flagged_by(rows, calibration)
    good = np.array([r["good"] for r in rows])
    bad = ~good
    return {"n": len(rows), "n_good": int(good.sum()), "n_bad": int(bad.sum()),
            "detected": int((flagged & bad).sum()), "false_alarms": int((flagged & good).sum()),
            "detection_rate": float((flagged & bad).sum() / bad.sum()) if bad.any() else None,
            "false_alarm_rate": float((flagged & good).sum() / good.sum()) if good.any() else None,
            "ok_above_2mm": int((~flagged & bad).sum())}


def breakdown(rows, calibration=None):
    """{'all', 'condition=<c>', 'fault=<f>'}: :func:`rates` of each subset."""
    out = {"all": rates(rows, calibration)}
    for key, values in (("condition", CONDITIONS), ("fault", FAULTS)):
        for v in values:
            sel = [r for r in rows if r[key] == v]
            if sel:
                out[f"{key}={v}"] = rates(sel, calibration)
    return out
