# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Failure detection: good fits and injected faults, the confidence calibration and its detection rates.

Cases, per registration mode (a calibration holds for the fits it was fitted on):

- ``rigid`` (:func:`run_cases`): for every phantom variant (never a training variant), level and seeded start
  (U[-5, 5] mm, U[-10, 10] deg per axis, as Table III) the variant's ground-truth mesh is registered rigidly
  with NCC; the crop is about the trial's initial models as Table III's (the level's mean shape at the start,
  its neighbours' displaced, :func:`~.target_comparison.trial_initial_models`: a prior-guided translator's
  priors);
- ``nonrigid`` (:func:`run_pipeline_cases`): the pipeline's fits (Table IV set-up, :mod:`.pipeline`): per
  variant and trial (its own simulated body-centre detections) every level's mean shape from the initial
  spine, registered non-rigidly (pose, scale, shape modes) with NCC;

both with the X-ray patch as the second target per view when ``xray_weight`` > 0 (as the pipeline and the
registration node register), onto the target of a *condition* -- ``translated`` (the translator's middle
channel, the product path) or ``oracle`` (the ground-truth DRR of the crop: what a perfect translator would
give) -- as it is, or with one of the :data:`FAULTS` injected:

- ``wrong_vertebra``: the patch pair of the cranial neighbour (caudal for the first level), X-ray patches too,
  delivered under this vertebra's label (its own crop geometry);
- ``shifted_10mm``: the first view's patches cropped about the initial models moved 10 mm cranially (the
  vertebra itself stays), delivered with the unshifted crop's geometry (one view's patch transform off by
  10 mm; a shift of both views alike would be a consistent pose 10 mm away, which no image measure can tell);
- ``noise``: Gaussian noise with the SD of the target added (seeded);
- ``saturated``: the target clipped at 40 % of its maximum (a saturated detector);
- ``blank``: an all-zero target;
- ``wrong_view``: the two views' targets (and X-ray patches) swapped;
- ``initial_10mm``: the initial models (the vertebra's and its neighbours') 10 mm cranial of where the
  detections put them: the crops, a prior-guided translator's priors and the registration's start all about
  them (a detection half a vertebra off; the vertebra itself stays).

``noise``, ``saturated`` and ``blank`` are faults of the translated target: the X-ray patch beside it stays
as it is.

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
FAULTS = ("none", "wrong_vertebra", "shifted_10mm", "noise", "saturated", "blank", "wrong_view", "initial_10mm")
SHIFTED_FAULTS = {"shifted_10mm", "initial_10mm"}   # the faults drawn from the crops about the shifted models
SHIFT_MM = 10.0


def _crops(condition, translator, oracle, displays, views, models, truth, labels, xray):
    """{label: (patch views, targets (V, S, S), X-ray patches (V, S, S) or None)} of ``condition`` for the
    translator's crops about ``models`` (the ``labels``' initial models and their neighbours'); the oracle
    DRRs of ``truth`` ({label: ground truth}) rendered with ``oracle``; the X-ray patches when ``xray``."""
    from .pipeline import oracle_targets, translated_targets, xray_patches

    if condition == "translated":
        targets = translated_targets(translator, displays, views, models, list(labels))
    else:
        chosen = {lv: models[lv] for lv in labels}
        patches = xray_patches(translator, displays, views, chosen) if xray else {}
        targets = {lv: (*t, patches.get(lv)) for lv, t in
                   oracle_targets(truth, views, chosen, translator.size, translator.crop_transform, oracle).items()}
    return {lv: (*targets[lv][:2], targets[lv][2] if xray else None) for lv in labels}


def _neighbour(order, level):
    """The level whose patch the ``wrong_vertebra`` fault delivers: the cranial neighbour (caudal for the first)."""
    i = order.index(level)
    return order[i - 1] if i > 0 else order[i + 1]


class FaultInputs(NamedTuple):
    """What :func:`faulty_target` draws from, each (patch views, targets, X-ray patches or None): the true
    crop, the neighbour's crop and the crop about the shifted models (None unless their fault is asked for)."""

    crop: tuple
    neighbour: tuple | None
    shifted: tuple | None

    def with_fault(self, fault, rng):
        """:func:`faulty_target` of these inputs."""
        return faulty_target(fault, self.crop, rng, self.neighbour, self.shifted)


def _fault_inputs(crop, faults, own, neighbour, shifted):
    """:class:`FaultInputs` of ``crop(models, label)`` for ``own``, and for ``neighbour`` / ``shifted`` only when
    a fault needs them; each a (models, label) pair."""
    return FaultInputs(crop(*own), crop(*neighbour) if "wrong_vertebra" in faults else None,
                       crop(*shifted) if SHIFTED_FAULTS & set(faults) else None)


def _shifted(model, mm):
    """The model moved ``mm`` along the world's cranial axis."""
    from dataclasses import replace

    pose = model.pose.copy()
    pose[2, 3] += mm
    return replace(model, pose=pose)


def faulty_target(fault, crop, rng, neighbour=None, shifted=None):
    """(patch views, targets, X-ray patches or None) of ``crop`` with ``fault`` injected (see module doc);
    ``neighbour`` / ``shifted``: the same of the neighbour's crop / of the crop about the shifted models."""
    pviews, images, xray = crop
    if fault == "none":
        return crop
    if fault == "wrong_vertebra":
        return neighbour
    if fault == "initial_10mm":
        return shifted
    if fault == "shifted_10mm":
        return pviews, _first_view_of(shifted[1], images), _first_view_of(shifted[2], xray)
    if fault == "wrong_view":
        return pviews, images[::-1].copy(), None if xray is None else xray[::-1].copy()
    if fault == "noise":
        images = images + rng.normal(0.0, 1.0, images.shape) * images.std(axis=(1, 2), keepdims=True)
    elif fault == "saturated":
        images = np.minimum(images, 0.4 * images.max(axis=(1, 2), keepdims=True))
    elif fault == "blank":
        images = np.zeros_like(images)
    else:
        raise ValueError(f"unknown fault {fault!r}")
    return pviews, images, xray


def _first_view_of(other, images):
    """``images`` (V, S, S) with the first view's replaced by ``other``'s (None stays None)."""
    return None if images is None else np.stack([other[0], *images[1:]])


def _start(fault, model, shifted):
    """The registration's start: the shifted model's pose for ``initial_10mm``, else the model's."""
    return shifted.pose if fault == "initial_10mm" else model.pose


def _variant_cases(d, translator, oracle, registrar, levels, starts, conditions, faults, seed, templates):
    """Rows of one variant: every level x start x condition x fault (see module doc)."""
    from ..anatomy.labels import sort_cranial_to_caudal
    from ..geometry.pose import pose_vector_to_matrix
    from ..translation import dataset as ds
    from .target_comparison import trial_initial_models

    displays = {n: ds.standard_display(d, n) for n in d.views}
    order = list(sort_cranial_to_caudal(d.models))
    xray = registrar.config.auxiliary_weight > 0
    rows = []
    for lv in [x for x in levels if x in d.models]:
        gt = d.models[lv]
        name = f"{d.seed}/{lv}"
        registrar.add_model(name, gt.mesh, gt.landmarks_local)
        other = _neighbour(order, lv)
        for k, dv in enumerate(starts):
            prior_rng = np.random.default_rng([seed, d.seed, order.index(lv), k, 5])
            init = trial_initial_models(lv, gt.pose @ pose_vector_to_matrix(dv), d.models, templates, prior_rng)
            near = trial_initial_models(other, d.models[other].pose @ pose_vector_to_matrix(dv), d.models,
                                        templates, prior_rng)
            moved = {x: _shifted(m, SHIFT_MM) for x, m in init.items()}
            rng = np.random.default_rng([seed, d.seed, order.index(lv), k])
            for condition in conditions:
                def crop(models, label, condition=condition):
                    return _crops(condition, translator, oracle, displays, d.views, models, d.models, [label],
                                  xray)[label]

                inputs = _fault_inputs(crop, faults, (init, lv), (near, other), (moved, lv))
                for fault in faults:
                    pv, tg, aux = inputs.with_fault(fault, rng)
                    res = registrar.register(name, pv, np.asarray(tg, np.float32), _start(fault, init[lv], moved[lv]),
                                             seed=seed * 1000 + k, auxiliary_targets=aux)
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
    from ..anatomy.labels import sort_cranial_to_caudal
    from ..spine.initialisation import DEFAULT_DETECTION_SD_MM
    from ..translation import dataset as ds
    from .pipeline import initial_spine

    displays = {n: ds.standard_display(d, n) for n in d.views}
    order = list(sort_cranial_to_caudal(d.models))
    levels = [lv for lv in (levels or setup.templates) if lv in d.models and lv in setup.templates]
    cfg = setup.registrar.config
    xray = cfg.auxiliary_weight > 0
    rows = []
    for k in range(trials):
        trial_seed = d.seed + 7919 * k   # k = 0: the detections the pipeline itself draws for this variant
        _, initial = initial_spine(setup, {lv: d.models[lv] for lv in setup.templates}, trial_seed,
                                   DEFAULT_DETECTION_SD_MM)
        moved = {x: _shifted(m, SHIFT_MM) for x, m in initial.items()}
        cropped = list(dict.fromkeys([*levels, *(_neighbour(order, lv) for lv in levels)]))
        rng = np.random.default_rng([seed, d.seed, k])
        for condition in conditions:
            own = _crops(condition, setup.translator, oracle, displays, d.views, initial, d.models, cropped, xray)
            shifted = (_crops(condition, setup.translator, oracle, displays, d.views, moved, d.models, levels, xray)
                       if SHIFTED_FAULTS & set(faults) else {})
            inputs = {lv: FaultInputs(own[lv], own[_neighbour(order, lv)], shifted.get(lv)) for lv in levels}
            for fault in faults:
                tasks, xray_targets = [], {}
                for lv in levels:
                    pv, tg, aux = inputs[lv].with_fault(fault, rng)
                    tasks.append((lv, pv, np.asarray(tg, np.float32), _start(fault, initial[lv], moved[lv])))
                    if aux is not None:
                        xray_targets[lv] = aux
                results = setup.registrar.register_all(tasks, auxiliary_targets=xray_targets, seed=trial_seed)
                rows += [_row(results[lv], cfg, d.models[lv].landmarks_world(), d.seed, lv, k, condition, fault)
                         for lv in levels]
    return rows


def run_pipeline_cases(seeds, levels, trials, seed, translator, workers=1, conditions=CONDITIONS, faults=FAULTS,
                       progress=print, xray_weight=0.0):
    """Rows for every variant seed in the non-rigid set-up (see module doc) with ``translator`` (as
    :func:`run_cases`), ``levels`` None: every level of the spine; the pipeline's registration
    (:func:`~xdrr_ros.evaluation.pipeline.build_setup`, NCC, no restarts, no calibration: the raw rule) over
    ``workers`` processes."""
    from dataclasses import replace

    from ..drr.renderer import MeshDRRRenderer
    from ..translation import dataset as ds
    from .pipeline import build_setup, pipeline_config

    setup = replace(build_setup(pipeline_config(calibrated=False, seed=seed, auxiliary_weight=xray_weight),
                                workers=workers, targets="oracle"),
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


def run_cases(seeds, levels, trials, seed, translator, conditions=CONDITIONS, faults=FAULTS, progress=print,
              xray_weight=0.0):
    """Rows for every variant seed (see module doc) with ``translator`` (a loaded
    :class:`~xdrr_ros.translation.translator.Translator`); registration without calibration (the raw rule)."""
    from ..drr.renderer import MeshDRRRenderer
    from ..phantom.models import ct_vertebra_models
    from ..registration import RegistrationConfig, VertebraRegistrar
    from ..translation import dataset as ds

    oracle = MeshDRRRenderer()
    registrar = VertebraRegistrar(RegistrationConfig(seed=seed, auxiliary_weight=xray_weight))
    starts = random_starts(trials, seed)
    templates = ct_vertebra_models()
    rows = []
    for d in ds.load_variants(seeds):
        rows += _variant_cases(d, translator, oracle, registrar, levels, starts, conditions, faults, seed, templates)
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
