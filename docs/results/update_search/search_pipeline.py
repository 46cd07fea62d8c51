# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Throw-away (2026-12-22): the pipeline's non-rigid search variants on the validation variants 200-201
(docs/pipeline_experiments.md, end). `python search_pipeline.py translator|oracle base,tol2,...`."""
import json
import sys
import time

import numpy as np
from xdrr_ros.evaluation.pipeline import (build_setup, load_case, pipeline_config, registration_targets,
                                          initial_spine, _registered_models)
from xdrr_ros.spine import regularise
from xdrr_ros.spine.initialisation import DEFAULT_DETECTION_SD_MM
from xdrr_ros.translation.dataset import case_seeds
from xdrr_ros.registration import XRAY_WEIGHT

VARIANTS = {
    "base": {},
    "c2": dict(stages=(("coarse", 2),)),
    "c2_tol2": dict(stages=(("coarse", 2),), tol_translation_mm=0.1, tol_rotation_deg=0.2, tol_scale=0.002,
                    tol_shape_sd=0.1),
    "tol2": dict(tol_translation_mm=0.1, tol_rotation_deg=0.2, tol_scale=0.002, tol_shape_sd=0.1),
    "c2_tol4": dict(stages=(("coarse", 2),), tol_translation_mm=0.2, tol_rotation_deg=0.4, tol_scale=0.004,
                    tol_shape_sd=0.2),
}


def errors(models, truth):
    return np.concatenate([np.linalg.norm(models[lv].landmarks_world() - truth[lv].landmarks_world(), axis=1)
                           for lv in models])


if __name__ == "__main__":
    kind = sys.argv[1]
    names = sys.argv[2].split(",")
    setup = build_setup(pipeline_config(auxiliary_weight=XRAY_WEIGHT), 10, 2, kind)
    rows = []
    for seed in case_seeds(0, 2, True):
        truth, views, displays = load_case(seed, setup.templates, kind == "translator")
        centres, initial = initial_spine(setup, truth, seed, DEFAULT_DETECTION_SD_MM)
        targets, aux = registration_targets(setup, truth, views, displays, initial)
        per_task = None if aux is None else {lv: {"auxiliary_targets": x} for lv, x in aux.items()}
        tasks = [(lv, targets[lv][0], targets[lv][1], initial[lv].pose) for lv in initial]
        for name in names:
            t = time.perf_counter()
            results = setup.registrar.register_all(tasks, per_task, seed=seed, **VARIANTS[name])
            reg_s = time.perf_counter() - t
            registered, weights = _registered_models(setup, initial, results)
            reg = regularise(setup.stats, registered, weights, centres=centres, sigma_centre_mm=DEFAULT_DETECTION_SD_MM)
            rows.append(dict(seed=seed, name=name, registered_mm=float(errors(registered, truth).mean()),
                             final_mm=float(errors(reg.models, truth).mean()), reg_s=reg_s,
                             evals=sum(r.evaluations for r in results.values()),
                             ok=sum(r.status.name == "OK" for r in results.values()),
                             conf=float(np.mean([r.confidence for r in results.values()]))))
            print(json.dumps(rows[-1]), flush=True)
    setup.registrar.close()
    for n in names:
        rs = [r for r in rows if r["name"] == n]
        print(f"{n:>10}: registered {np.mean([r['registered_mm'] for r in rs]):.3f} final "
              f"{np.mean([r['final_mm'] for r in rs]):.3f} mm, {np.mean([r['reg_s'] for r in rs]):.2f} s, "
              f"evals {np.mean([r['evals'] for r in rs]):.0f}, OK {sum(r['ok'] for r in rs)}")
