# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Paper Tables IV / V: the full pipeline on phantom variants never used to train the translator.

Per variant (:func:`xdrr_ros.translation.dataset.evaluation_seeds`: seeds disjoint from the training and
validation seeds; its standard radiographs, :func:`~xdrr_ros.translation.dataset.standard_display`):

1. body centres: the true VBCs + N(0, sigma^2) per axis (:func:`xdrr_ros.spine.simulate_centre_detections`);
2. initial spine: :func:`xdrr_ros.spine.initial_models` (pose, scale, the level's MEAN shape = the undeformed
   CT template, not the variant's own varied mesh);
3. translation of every vertebra's patch in both views (shipped weights), middle channel = target
   (``targets='oracle'``: the ground-truth DRR of the varied mesh instead, a diagnostic upper bound);
4. non-rigid registration (t, r, s, shape modes of the level's MLS + PCA model built on the template) of
   every vertebra, NCC, both views (:class:`~xdrr_ros.registration.spine_registrar.SpineRegistrar`); with
   ``auxiliary_weight`` > 0 plus that weight x NCC_GRAD against the X-ray patch itself (the translator's crop);
5. regularisation: the spine model fitted to the registered landmarks weighted by confidence, with the
   step-1 detections as a second observation of each body centre (SD sigma).

Errors against the variant's ground truth (its varied landmarks): landmark distances by region (pedicle
centres LP/RP, endplate centres SEP/IEP) and level group; clinical measures (:mod:`xdrr_ros.spine.clinical`,
the same definitions on the truth); pose errors per level (frames from the landmarks, paper Fig. 13).
Wall time per stage (the X-ray display image is the input and is not timed).
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np

from ..geometry.pose import matrix_to_euler
from ..geometry.projection import VIEW_NAMES
from ..geometry.vertebra_frame import vertebra_frame

LEVEL_GROUPS = {"T1-T6": [f"T{i}" for i in range(1, 7)], "T7-T12": [f"T{i}" for i in range(7, 13)],
                "L1-L2": ["L1", "L2"]}
REGIONS = {"pedicle_centres": (0, 1), "endplate_centres": (2, 3), "global": (0, 1, 2, 3)}


@dataclass
class PipelineSetup:
    """What is built once: template models, spine statistics, shape models, registrar, translator."""

    templates: dict
    stats: object
    shape_models: dict
    registrar: object
    translator: object = None
    options: dict = field(default_factory=dict)


def default_workers():
    """Registration worker processes by default: one per CPU (1 to 64)."""
    return max(1, min(64, os.cpu_count() or 1))


# Shape coefficients searched within +-1 SD of the shape model (RegistrationConfig's default: 3). Chosen on the
# validation variants 200-201 (`xdrr evaluate pipeline --validation --variants 2`, 2026-12-15): with translated
# targets the final landmarks were 2.72 mm at 3 SD, 2.29 at 1.5, 2.09 at 1.0, 2.08 at 0.5 (10 modes; 4 modes at
# 3 SD: 2.13): on a blurred target the shape modes fit the blur; with oracle targets 0.79 mm at 3 SD, 0.85 at 1.
PIPELINE_SHAPE_BOUND_SD = 1.0


def pipeline_config(metric="NCC", restarts=0, calibrated=True, **kw):
    """The pipeline's :class:`~xdrr_ros.registration.RegistrationConfig`: non-rigid, shape within
    :data:`PIPELINE_SHAPE_BOUND_SD`, the X-ray patch beside the translated one weighted
    :data:`~xdrr_ros.registration.XRAY_WEIGHT` (unless ``auxiliary_weight`` is given), and with ``calibrated``
    (NCC only) the shipped non-rigid calibration (``xdrr evaluate failures --mode nonrigid``) deciding OK."""
    from ..registration import XRAY_WEIGHT, RegistrationConfig
    from ..registration.calibration import load_calibration

    cal = load_calibration(mode="nonrigid") if calibrated and metric.upper() == "NCC" else None
    kw.setdefault("shape_bound_sd", PIPELINE_SHAPE_BOUND_SD)
    kw.setdefault("auxiliary_weight", XRAY_WEIGHT)
    return RegistrationConfig(mode="nonrigid", metric=metric, restarts=restarts, calibration=cal, **kw)


def build_setup(registration_config, n_modes=10, workers=1, targets="translator", levels=None, weights_dir=None):
    """:class:`PipelineSetup` (templates = the undeformed CT's models; one shape model per level;
    ``weights_dir``: translator weights other than the shipped ones)."""
    from ..anatomy.shape_model import level_shape_model
    from ..phantom.models import ct_vertebra_models
    from ..registration.spine_registrar import SpineRegistrar
    from ..spine import spine_statistics

    templates = ct_vertebra_models(levels)
    stats = spine_statistics(templates)
    shape_models = {lv: level_shape_model(lv, m.mesh, m.landmarks_local, n_modes)
                    for lv, m in templates.items()}
    registrar = SpineRegistrar(registration_config,
                               {lv: (m.mesh, m.landmarks_local, shape_models[lv]) for lv, m in templates.items()},
                               workers)
    translator = None
    if targets == "translator":
        from ..translation.translator import Translator

        translator = Translator(weights_dir=weights_dir)
    return PipelineSetup(templates, stats, shape_models, registrar, translator,
                         {"n_modes": n_modes, "workers": workers, "targets": targets})


def oracle_targets(truth, views, initial, size, crop_transform=None, renderer=None):
    """{level: (patch views, targets)} of ground-truth DRRs (the varied meshes) in crops about the initial
    models: ``crop_transform(view, model)`` -> 3x3 full image -> patch (default: image-aligned vertebra crops, as
    a registration target needs no particular crop orientation); ``renderer``: one to reuse."""
    from ..drr.renderer import MeshDRRRenderer
    from ..geometry.patch import vertebra_patch_transform

    crop_transform = crop_transform or (lambda view, m: vertebra_patch_transform(view, m, size)[0])
    r = renderer or MeshDRRRenderer()
    out = {}
    for lv, m in initial.items():
        pviews = [views[n].with_patch_transform(crop_transform(views[n], m), size, size) for n in VIEW_NAMES]
        r.add_object(lv, truth[lv].mesh)
        r.set_views(pviews)
        out[lv] = (pviews, r.render(lv, truth[lv].pose[None])[0])
        r.remove_object(lv)
    return out


def translated_targets(translator, displays, views, initial, labels=None):
    """{level: (patch views, middle channels (V, S, S), X-ray patches (V, S, S))} from the translator, of
    ``labels`` (default: every level of ``initial``; the others are then only a prior-guided translator's
    neighbours); the X-ray patches are the same crops (``TranslatedPatch.xray``)."""
    size = translator.size
    tr = {n: translator.translate(displays[n], n, views[n], initial, labels=labels) for n in VIEW_NAMES}
    return {lv: ([views[n].with_patch_transform(tr[n][lv].a, size, size) for n in VIEW_NAMES],
                 np.stack([tr[n][lv].image[1] for n in VIEW_NAMES]),
                 np.stack([tr[n][lv].xray for n in VIEW_NAMES])) for lv in (labels or initial)}


def xray_patches(translator, displays, views, models):
    """{level: X-ray patches (V, S, S)}: each view's radiograph cropped as the translator crops it
    (``Translator.xray_patch``), for targets the translator did not make (oracle DRRs in its crops)."""
    return {lv: np.stack([translator.xray_patch(displays[n], translator.crop_transform(views[n], m))
                          for n in VIEW_NAMES]) for lv, m in models.items()}


def registration_targets(setup, truth, views, displays, models):
    """({level: (patch views, targets)}, auxiliary targets) about ``models``: the translator's middle channels
    of ``displays`` and, when the setup's registrar weighs them (``auxiliary_weight`` > 0), the X-ray patches
    of the same crops {level: (V, S, S)}, else None; without a translator the ground-truth DRRs of ``truth``
    (oracle targets) and None."""
    if setup.translator is None:
        return oracle_targets(truth, views, models, 128), None
    translated = translated_targets(setup.translator, displays, views, models)
    aux = ({lv: t[2] for lv, t in translated.items()} if setup.registrar.config.auxiliary_weight > 0 else None)
    return {lv: t[:2] for lv, t in translated.items()}, aux


def _registered_models(setup, initial, results):
    """{level: VertebraModel} of the registration (shape model landmarks at the fitted u, fitted pose) and
    the confidence weights."""
    from ..anatomy.vertebra import VertebraModel
    from ..spine import result_weight

    models, weights = {}, {}
    for lv, res in results.items():
        sm = setup.shape_models[lv]
        lm = sm.landmarks(res.shape_coefficients if len(res.shape_coefficients) else None)
        models[lv] = VertebraModel(lv, initial[lv].mesh, lm, res.pose, res.shape_coefficients)
        weights[lv] = result_weight(res)
    return models, weights


def initial_spine(setup, truth, seed, detection_sd_mm):
    """Steps 1-2: (simulated body-centre detections {level: (3,)}, initial models {level: VertebraModel})."""
    from ..spine import initial_models, simulate_centre_detections

    centres = simulate_centre_detections(truth, detection_sd_mm, seed=seed)
    return centres, initial_models({lv: centres[lv] for lv in setup.templates}, setup.stats, setup.templates,
                                   sigma_mm=detection_sd_mm)


def run_pipeline_once(setup, truth, views, displays, seed, detection_sd_mm):
    """One variant through the pipeline -> (stage outputs {initial, registered, final models}, results,
    regularisation, seconds per stage)."""
    from ..spine import regularise

    sec = {}
    t = time.perf_counter()
    centres, initial = initial_spine(setup, truth, seed, detection_sd_mm)
    sec["initialisation"] = time.perf_counter() - t
    t = time.perf_counter()
    targets, aux = registration_targets(setup, truth, views, displays, initial)
    sec["translation"] = time.perf_counter() - t
    t = time.perf_counter()
    tasks = [(lv, targets[lv][0], targets[lv][1], initial[lv].pose) for lv in initial]
    results = setup.registrar.register_all(tasks, auxiliary_targets=aux, seed=seed)
    sec["registration"] = time.perf_counter() - t
    t = time.perf_counter()
    registered, weights = _registered_models(setup, initial, results)
    reg = regularise(setup.stats, registered, weights, centres=centres, sigma_centre_mm=detection_sd_mm)
    sec["regularisation"] = time.perf_counter() - t
    sec["total"] = sum(sec.values())
    return {"initial": initial, "registered": registered, "final": reg.models}, results, reg, sec


def pose_errors(model, truth):
    """(translation error (3,) mm in the true vertebra frame, rotation error (3,) deg Euler of R_true^T R)
    with both frames derived from the landmarks (Eq. 6-8)."""
    f, g = vertebra_frame(model.landmarks_world()), vertebra_frame(truth.landmarks_world())
    return g[:3, :3].T @ (f[:3, 3] - g[:3, 3]), matrix_to_euler(g[:3, :3].T @ f[:3, :3])


def landmark_stats(d):
    """mean, SD, RMS and share below 1.5 mm of distances d (mm)."""
    d = np.asarray(d, float).ravel()
    if d.size == 0:
        return {"landmark_mean_mm": None, "landmark_sd_mm": None, "landmark_rms_mm": None,
                "share_below_1_5mm": None, "n": 0}
    return {"landmark_mean_mm": float(d.mean()), "landmark_sd_mm": float(d.std()),
            "landmark_rms_mm": float(np.sqrt((d ** 2).mean())), "share_below_1_5mm": float((d < 1.5).mean()),
            "n": int(d.size)}


def clinical_errors(models, truth_measures):
    """Absolute errors (deg) of the clinical measures of ``models`` against the truth's."""
    from ..spine import clinical_measures

    m = clinical_measures({lv: x.pose for lv, x in models.items()})
    avr = [abs(m.axial_rotation[lv] - truth_measures.axial_rotation[lv]) for lv in m.axial_rotation]
    return {"cobb": abs(m.main_cobb_deg - truth_measures.main_cobb_deg), "avr": float(np.mean(avr)),
            "avr_per_level": dict(zip(m.axial_rotation, avr)),
            "kyphosis_t1_t12": abs(m.kyphosis_t1_t12 - truth_measures.kyphosis_t1_t12),
            "kyphosis_t4_t12": abs(m.kyphosis_t4_t12 - truth_measures.kyphosis_t4_t12),
            "lordosis_l1_l2": abs(m.lordosis - truth_measures.lordosis), "measures": m.to_dict()}


def load_case(seed, levels, with_xray=True):
    """(truth models of ``levels``, views, displays or None) of evaluation variant ``seed`` (cached line
    integrals and the standard radiographs; ``with_xray=False``: ground truth only, no volume, for oracle
    targets)."""
    from ..translation.dataset import DETECTOR_SIZE, standard_display, variant_data, variant_recipe

    if with_xray:
        data = variant_data(seed)
        models, views, displays = data.models, data.views, {n: standard_display(data, n) for n in VIEW_NAMES}
    else:
        from ..phantom.geometry import CArmGeometry
        from ..phantom.variants import make_variant

        v = make_variant(geometry=CArmGeometry().scaled(DETECTOR_SIZE), warp=False, **variant_recipe(seed))
        models, views, displays = v.models, v.views, None
    return {lv: models[lv] for lv in levels}, views, displays


def evaluate_variant(setup, seed, detection_sd_mm):
    """One variant: pipeline + errors -> dict (per level rows, clinical errors, seconds)."""
    from ..spine import clinical_measures

    truth, views, displays = load_case(seed, setup.templates, setup.translator is not None)
    stages, results, reg, sec = run_pipeline_once(setup, truth, views, displays, seed, detection_sd_mm)
    truth_measures = clinical_measures({lv: m.pose for lv, m in truth.items()})
    rows = []
    for lv in setup.templates:
        gt = truth[lv].landmarks_world()
        row = {"level": lv, "status": results[lv].status.name, "confidence": float(results[lv].confidence),
               "seconds": float(results[lv].wall_time_s), "evaluations": int(results[lv].evaluations),
               "correction_mm": reg.correction_mm.get(lv, 0.0), "weight": reg.weights.get(lv, 0.0)}
        for stage, models in stages.items():
            row[f"{stage}_landmark_mm"] = np.linalg.norm(models[lv].landmarks_world() - gt, axis=1).tolist()
        dt, dr = pose_errors(stages["final"][lv], truth[lv])
        row["final_translation_error_mm"], row["final_rotation_error_deg"] = dt.tolist(), dr.tolist()
        rows.append(row)
    clinical = {stage: clinical_errors(models, truth_measures) for stage, models in stages.items()}
    return {"seed": int(seed), "rows": rows, "clinical": clinical, "seconds": sec,
            "truth_measures": truth_measures.to_dict(), "corrected": reg.corrected}


def _table(variants, stage):
    """Table IV block of one stage: {region: {group or 'all': landmark stats}}."""
    out = {}
    for region, idx in REGIONS.items():
        block = {}
        for group, levels in list(LEVEL_GROUPS.items()) + [("all", None)]:
            d = [np.asarray(r[f"{stage}_landmark_mm"])[list(idx)] for v in variants for r in v["rows"]
                 if levels is None or r["level"] in levels]
            block[group] = landmark_stats(np.concatenate(d) if d else [])
        out[region] = block
    return out


def _clinical_summary(variants, stage):
    keys = ("cobb", "avr", "kyphosis_t1_t12", "kyphosis_t4_t12", "lordosis_l1_l2")
    out = {}
    for k in keys:
        vals = [v["clinical"][stage][k] for v in variants]
        if k == "avr":  # per vertebra, as the paper's AVR row
            vals = [e for v in variants for e in v["clinical"][stage]["avr_per_level"].values()]
        out[k] = {"mean_deg": float(np.mean(vals)), "sd_deg": float(np.std(vals)), "n": len(vals)}
    return out


def _split_stats(variants, held_out_levels):
    """Landmark stats per stage at the translator's held-out levels and at its training levels: a new patient
    has only unseen levels, so the held-out ones are the figure that speaks for one."""
    out = {"held_out": sorted(held_out_levels)}
    for name, inside in (("held_out_levels", True), ("training_levels", False)):
        out[name] = {stage: landmark_stats([e for v in variants for r in v["rows"]
                                            if (r["level"] in held_out_levels) == inside
                                            for e in r[f"{stage}_landmark_mm"]])
                     for stage in ("initial", "registered", "final")}
    return out


def summarise(variants, n_levels, held_out_levels=None):
    """The experiment's JSON summary fields (see :mod:`xdrr_ros.evaluation.pipeline_cli`); ``held_out_levels``:
    the translator's (default the shipped split's), for the ``by_translator_split`` block."""
    from ..translation.dataset import HELD_OUT_LEVELS

    doc = {}
    for stage in ("initial", "registered", "final"):
        d = np.concatenate([r[f"{stage}_landmark_mm"] for v in variants for r in v["rows"]])
        doc[stage] = landmark_stats(d)
    doc["by_translator_split"] = _split_stats(variants, set(held_out_levels or HELD_OUT_LEVELS))
    doc["table_iv"] = {stage: _table(variants, stage) for stage in ("initial", "registered", "final")}
    doc["table_v"] = {stage: _clinical_summary(variants, stage) for stage in ("initial", "registered", "final")}
    final = doc["table_v"]["final"]
    doc["cobb_error_deg"] = final["cobb"]["mean_deg"]
    doc["avr_error_deg"] = final["avr"]["mean_deg"]
    doc["kyphosis_error_deg"] = final["kyphosis_t1_t12"]["mean_deg"]
    secs = {k: float(np.mean([v["seconds"][k] for v in variants])) for k in variants[0]["seconds"]}
    doc["seconds_per_stage"] = secs
    doc["seconds_total"] = secs["total"]
    doc["seconds_per_vertebra"] = secs["total"] / n_levels
    doc["status_counts"] = {}
    for v in variants:
        for r in v["rows"]:
            doc["status_counts"][r["status"]] = doc["status_counts"].get(r["status"], 0) + 1
    doc["corrected_by_regularisation"] = {str(v["seed"]): v["corrected"] for v in variants}
    return doc
