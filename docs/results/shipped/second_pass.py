# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Throw-away (2026-12-22): a second pass on the validation variants 200-201, 4 detection seeds each: re-translate
about the regularised spine, rigid warm fits (the update's search), regularise again. `python second_pass.py 4`."""
import json
import sys

import numpy as np
from xdrr_ros.evaluation.pipeline import (build_setup, load_case, pipeline_config, registration_targets,
                                          initial_spine, _registered_models)
from xdrr_ros.anatomy.vertebra import VertebraModel
from xdrr_ros.spine import regularise, result_weight
from xdrr_ros.spine.initialisation import DEFAULT_DETECTION_SD_MM
from xdrr_ros.spine.update import warm_search
from xdrr_ros.translation.dataset import case_seeds
from xdrr_ros.registration import XRAY_WEIGHT

SD = DEFAULT_DETECTION_SD_MM


def err(models, truth):
    return {lv: float(np.linalg.norm(models[lv].landmarks_world() - truth[lv].landmarks_world(), axis=1).mean())
            for lv in models}


if __name__ == "__main__":
    n_det = int(sys.argv[1])
    setup = build_setup(pipeline_config(auxiliary_weight=XRAY_WEIGHT), 10, 2, "translator")
    rows = []
    for seed in case_seeds(0, 2, True):
        truth, views, displays = load_case(seed, setup.templates, True)
        for ds in range(n_det):
            dseed = seed + 7919 * ds
            centres, initial = initial_spine(setup, truth, dseed, SD)
            tg, aux = registration_targets(setup, truth, views, displays, initial)
            res = setup.registrar.register_all([(lv, tg[lv][0], tg[lv][1], initial[lv].pose) for lv in initial],
                                               auxiliary_targets=aux, seed=seed)
            registered, w = _registered_models(setup, initial, res)
            final = regularise(setup.stats, registered, w, centres=centres, sigma_centre_mm=SD).models
            tg2, aux2 = registration_targets(setup, truth, views, displays, final)
            res2 = setup.registrar.register_all([(lv, tg2[lv][0], tg2[lv][1], final[lv].pose) for lv in final],
                                                {lv: warm_search(final[lv].shape_coefficients) for lv in final},
                                                aux2, seed=seed + 1)
            reg2 = {lv: VertebraModel(lv, final[lv].mesh, final[lv].landmarks_local, res2[lv].pose,
                                      final[lv].shape_coefficients) for lv in res2}
            w2 = {lv: result_weight(r) for lv, r in res2.items()}
            final2 = regularise(setup.stats, reg2, w2, centres=centres, sigma_centre_mm=SD).models
            stages = {"initial": initial, "registered": registered, "final": final, "registered2": reg2,
                      "final2": final2}
            e = {k: err(m, truth) for k, m in stages.items()}
            for lv in initial:
                rows.append({"seed": seed, "det": ds, "level": lv, **{k: v[lv] for k, v in e.items()}})
            print(seed, ds, {k: round(np.mean(list(v.values())), 3) for k, v in e.items()}, flush=True)
    setup.registrar.close()
    json.dump(rows, open("second_pass_validation.json", "w"))
    names = ("registered", "final", "registered2", "final2")
    for lo, hi in ((0, 2), (2, 3), (3, 4), (4, 99)):
        sel = [r for r in rows if lo <= r["initial"] < hi]
        if sel:
            print(f"[{lo},{hi}) n={len(sel)} " + " ".join(f"{k} {np.mean([r[k] for r in sel]):.2f}" for k in names))
    print("all " + " ".join(f"{k} {np.mean([r[k] for r in rows]):.3f}" for k in ("initial",) + names))
