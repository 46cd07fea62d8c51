# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Throw-away (2026-12-22): the update's search variants on the validation variants 200-201, timing and
landmarks (docs/pipeline_experiments.md, "A faster update"). `python search_update.py translator|oracle
[names]`; "base" is the module's UPDATE_SEARCH when run (the two-stage search until that day)."""
import collections
import json
import sys
import time

import numpy as np
from xdrr_ros.evaluation.pipeline import (build_setup, load_case, pipeline_config, run_pipeline_once,
                                          registration_targets)
from xdrr_ros.evaluation.update import moved_variant_data, _errors
from xdrr_ros.spine.initialisation import DEFAULT_DETECTION_SD_MM
from xdrr_ros.translation.dataset import case_seeds, standard_display
from xdrr_ros.geometry.projection import VIEW_NAMES
from xdrr_ros.registration import XRAY_WEIGHT
import xdrr_ros.spine.update as up

BASE = dict(up.UPDATE_SEARCH)
VARIANTS = {
    "base": {},
    "tol2": dict(tol_translation_mm=0.2, tol_rotation_deg=0.4),
    "pop6": dict(popsize=6),
    "coarse2only": dict(stages=(("coarse", 2),)),
    "tol2_pop6": dict(tol_translation_mm=0.2, tol_rotation_deg=0.4, popsize=6),
    "ctf2": dict(coarse_tol_factor=2.0),
    "tol15": dict(tol_translation_mm=0.15, tol_rotation_deg=0.3),
    "c2_tol15": dict(stages=(("coarse", 2),), tol_translation_mm=0.15, tol_rotation_deg=0.3),
    "c2_tol2_pop6": dict(stages=(("coarse", 2),), tol_translation_mm=0.2, tol_rotation_deg=0.4, popsize=6),
    "c2_tol25": dict(stages=(("coarse", 2),), tol_translation_mm=0.25, tol_rotation_deg=0.5),
    "c2_tol3": dict(stages=(("coarse", 2),), tol_translation_mm=0.3, tol_rotation_deg=0.6),
    "c4_tol2": dict(stages=(("coarse", 4),), tol_translation_mm=0.2, tol_rotation_deg=0.4),
    "c2_tol2": dict(stages=(("coarse", 2),), tol_translation_mm=0.2, tol_rotation_deg=0.4),
}

if __name__ == "__main__":
    targets_kind = sys.argv[1]
    names = sys.argv[2].split(",") if len(sys.argv) > 2 else list(VARIANTS)
    setup = build_setup(pipeline_config(auxiliary_weight=XRAY_WEIGHT), 10, 2, targets_kind)
    rows = []
    for seed in case_seeds(0, 2, True):
        truth, views, displays = load_case(seed, setup.templates, targets_kind == "translator")
        stages, _, _, sec0 = run_pipeline_once(setup, truth, views, displays, seed, DEFAULT_DETECTION_SD_MM)
        last = stages["final"]
        data = moved_variant_data(seed, 1, with_xray=targets_kind == "translator")
        disp = {n: standard_display(data, n, seed=1) for n in VIEW_NAMES} if targets_kind == "translator" else None
        t = time.perf_counter()
        tg, aux = registration_targets(setup, data.models, data.views, disp, last)
        tr_s = time.perf_counter() - t
        new_truth = {lv: data.models[lv] for lv in last}
        for rep in range(3):
            for name in names:
                up.UPDATE_SEARCH = {**BASE, **VARIANTS[name]}
                new, results, reg, sec = up.update_spine(setup.stats, setup.registrar, last, tg, seed + 1 + 1000 * rep,
                                                         auxiliary_targets=aux)
                e = _errors(new, new_truth)
                ev = sum(r.evaluations for r in results.values())
                rows.append(dict(seed=seed, name=name, rep=rep, mm=float(e.mean()), reg_s=sec["registration"],
                                 regul_s=sec["regularisation"], tr_s=tr_s, evals=ev))
                print(json.dumps(rows[-1]), flush=True)
    setup.registrar.close()
    agg = collections.defaultdict(list)
    for r in rows:
        agg[r["name"]].append(r)
    for n, rs in agg.items():
        mm = [r["mm"] for r in rs]
        sd = np.mean([np.std([r["mm"] for r in rs if r["seed"] == s]) for s in {r["seed"] for r in rs}])
        print(f"{n:>12}: mm {np.mean(mm):.3f} sd over seeds {sd:.3f}  "
              f"reg_s median {np.median([r['reg_s'] for r in rs]):.3f}  evals {np.mean([r['evals'] for r in rs]):.0f}")
