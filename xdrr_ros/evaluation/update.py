# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr evaluate update --seed S --json OUT``: a fast intraoperative update.

A first biplanar pair of an evaluation variant goes through the whole pipeline (:mod:`.pipeline`). Then the
patient moves a little (:func:`moved_variant_data`, :func:`xdrr_ros.phantom.variants.patient_motion`): a
global rigid motion about the spine's centre (U(+-2 mm), U(+-1.5 deg) per axis) and each vertebra relative to
the others (U(+-1 mm), U(+-1 deg) about its body centre), seeded; the volume is re-warped and a new
pair simulated with the same C-arm. Every vertebra is re-registered warm-started from the last result: its
fitted shape (the shape model at the last coefficients, held fixed) at its last pose, rigid, with a smaller
search (:func:`xdrr_ros.spine.update.warm_search`, as the registration node's warm starts; the core call
:func:`xdrr_ros.spine.update.update_spine`, with the pipeline's registrar), on the translator's middle channel
of patches cropped about the
last result; then regularised, with the last result moved by the spine's global motion as a prediction of
every vertebra (:func:`xdrr_ros.spine.update.regularise_update`; no detections: they predate the motion).
With ``--detections`` a detector is assumed on every new pair too: simulated body-centre detections of the
moved spine (as the first pair's, N(0, 2 mm) per axis, seeded per update) move the last result first
(:func:`xdrr_ros.spine.update.detected_motion`: the spine's rigid motion from them, without the ill-determined
twist about its own axis), and enter the regularisation as in the pipeline.
Timed: translation + registration + regularisation of the update (the simulated radiographs are formed
before, as the C-arm would deliver them, as in :mod:`.pipeline`).
"""
from __future__ import annotations

import json
import pathlib
import time

import numpy as np

from .. import cli_args as check
from ..geometry.projection import VIEW_NAMES
from .pipeline_cli import add_run_arguments


def moved_variant_data(seed, motion_seed, global_mm=2.0, global_deg=1.5, relative_mm=1.0, relative_deg=1.0,
                       with_xray=True):
    """:class:`~xdrr_ros.translation.dataset.VariantData` of variant ``seed`` after the motion (module doc);
    ``with_xray=False``: ground truth and views only (no volume, empty images)."""
    from ..phantom.ct import load_ct
    from ..phantom.geometry import CArmGeometry, biplanar_views, default_isocentre
    from ..phantom.models import ct_vertebra_models
    from ..phantom.variants import deformity_transforms, patient_motion, vertebra_motions, warp_volume
    from ..translation.dataset import DETECTOR_SIZE, VariantData, soft_bone_integrals, variant_recipe

    kw = variant_recipe(seed)
    ct, base = load_ct(), ct_vertebra_models()
    transforms = deformity_transforms(base, kw["cobb_deg"], kw["apex"], kw["half_span"], kw["apex_rotation_deg"],
                                      kw["jitter_deg"], kw["jitter_mm"], np.random.default_rng(seed))
    moved_t = patient_motion(base, transforms, seed, motion_seed, global_mm, global_deg, relative_mm, relative_deg)
    motions, models = vertebra_motions(base, moved_t, kw["shape_variation"], seed)
    views = biplanar_views(default_isocentre(base), CArmGeometry().scaled(DETECTOR_SIZE),
                           rng=np.random.default_rng([seed, 1]))
    if not with_xray:
        return VariantData(seed, {n: views[n] for n in VIEW_NAMES}, {}, {}, models)
    hu, _ = warp_volume(ct, base, motions)
    soft, bone = soft_bone_integrals(hu, ct.affine, views)
    return VariantData(seed, {n: views[n] for n in VIEW_NAMES}, soft, bone, models)


def update_once(setup, last, data, displays, seed, centres=None):
    """Warm-started update on a new pair (``data``, its radiographs ``displays`` or None for oracle targets)
    with the pipeline's registrar -> (final models, results, regularisation, seconds per stage); with body-
    centre detections of the new pair ``centres``, ``last`` is first moved by their detected motion."""
    from ..spine.update import detected_motion, moved_models, update_spine
    from .pipeline import registration_targets

    t = time.perf_counter()
    if centres is not None:
        last = moved_models(last, detected_motion(last, centres))
    targets, aux = registration_targets(setup, data.models, data.views, displays, last)
    translation_s = time.perf_counter() - t
    models, results, reg, sec = update_spine(setup.stats, setup.registrar, last, targets, seed,
                                             auxiliary_targets=aux, centres=centres)
    sec = {"translation": translation_s, **sec}
    sec["total"] = sum(sec.values())
    return models, results, reg, sec


def add_arguments(parser):
    """Arguments of ``xdrr evaluate update``."""
    parser.add_argument("--seed", type=check.integer(0, 2 ** 32 - 1), default=0,
                        help="evaluation seed (variant 1000 + 100 seed)")
    parser.add_argument("--json", type=check.output_file, required=True)
    add_run_arguments(parser)
    parser.add_argument("--updates", type=check.integer(1, 100), default=1,
                        help="number of successive moved pairs (default 1)")
    parser.add_argument("--validation", action="store_true",
                        help="the translator's first validation variant (model selection: never trained or evaluated "
                             "on) instead of the evaluation variant of --seed")
    parser.add_argument("--detections", action="store_true",
                        help="body-centre detections of every new pair too (simulated as the first pair's): the last "
                             "result is moved by their detected motion before the crops and starts, and they are a "
                             "further observation in the regularisation (default: without; the registration node's "
                             "warm starts have none)")


def _errors(models, truth):
    return np.concatenate([np.linalg.norm(models[lv].landmarks_world() - truth[lv].landmarks_world(), axis=1)
                           for lv in models])


def run(args):
    """Entry point of ``xdrr evaluate update``."""
    from ..spine.initialisation import DEFAULT_DETECTION_SD_MM, simulate_centre_detections
    from ..spine.update import UPDATE_SEARCH
    from ..translation.dataset import case_seeds, standard_display
    from .pipeline import build_setup, landmark_stats, load_case, pipeline_config, run_pipeline_once

    seed = case_seeds(args.seed, 1, args.validation)[0]
    setup = build_setup(pipeline_config(auxiliary_weight=args.xray_weight), args.modes, args.workers, args.targets,
                        weights_dir=args.weights_dir)
    with_xray = args.targets == "translator"
    truth, views, displays = load_case(seed, setup.templates, with_xray)
    try:
        stages, _, _, sec0 = run_pipeline_once(setup, truth, views, displays, seed, DEFAULT_DETECTION_SD_MM)
        last, rows = stages["final"], []
        first = landmark_stats(_errors(last, truth))
        for k in range(args.updates):
            data = moved_variant_data(seed, k + 1, with_xray=with_xray)
            displays = {n: standard_display(data, n, seed=1) for n in VIEW_NAMES} if with_xray else None
            new_truth = {lv: data.models[lv] for lv in last}
            centres = (simulate_centre_detections(new_truth, DEFAULT_DETECTION_SD_MM, seed=1000 * seed + k + 1)
                       if args.detections else None)
            new, results, reg, sec = update_once(setup, last, data, displays, seed + k + 1, centres)
            rows.append({"update": k + 1, "before": landmark_stats(_errors(last, new_truth)),
                         "after": landmark_stats(_errors(new, new_truth)), "seconds": sec,
                         "statuses": {lv: r.status.name for lv, r in results.items()}, "corrected": reg.corrected})
            last = new
            print(f"update {k + 1}: landmarks {rows[-1]['before']['landmark_mean_mm']:.2f} (last result on the new "
                  f"pair) -> {rows[-1]['after']['landmark_mean_mm']:.2f} mm in {sec['total']:.2f} s")
    finally:
        setup.registrar.close()
    doc = {"seed": args.seed, "variant_seed": seed, "first_pipeline": {"landmarks": first, "seconds": sec0},
           "landmark_mean_mm": float(np.mean([r["after"]["landmark_mean_mm"] for r in rows])),
           "seconds_per_update": float(np.mean([r["seconds"]["total"] for r in rows])), "updates": rows,
           "search": UPDATE_SEARCH, "workers": args.workers, "targets": args.targets, "detections": args.detections,
           "xray_weight": args.xray_weight}
    out = pathlib.Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1, default=float))
    print(f"landmark mean {doc['landmark_mean_mm']:.2f} mm, {doc['seconds_per_update']:.2f} s per update; wrote {out}")
    return 0
