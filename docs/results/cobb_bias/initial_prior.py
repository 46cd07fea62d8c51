# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The pipeline's frontal tilts and Cobb angle with the initial solution's spine fit under another prior
(throw-away, 2026-12-22). Each setting is keyword arguments of ``fit_spine`` in ``initial_poses``.

usage: tools/venv_exec.sh python docs/results/cobb_bias/initial_prior.py 200,201,1300,1301,1302,1303 \
       "[{}, dict(prior='difference')]"
"""
import functools
import sys

import numpy as np

import xdrr_ros.spine.initialisation as initialisation
from xdrr_ros.evaluation.pipeline import build_setup, clinical_errors, load_case, pipeline_config, run_pipeline_once
from xdrr_ros.spine import clinical_measures
from xdrr_ros.spine.fit import fit_spine


def tilt_gain(models, truth):
    """Slope of the models' frontal tilts against the truth's (1: unbiased; below 1: curves drawn too flat)."""
    m = clinical_measures({lv: x.pose for lv, x in models.items()}).frontal_tilt
    t = clinical_measures({lv: x.pose for lv, x in truth.items()}).frontal_tilt
    return float(np.polyfit([t[lv] for lv in m], [m[lv] for lv in m], 1)[0])


def main():
    seeds = [int(s) for s in sys.argv[1].split(",")]
    setup = build_setup(pipeline_config(), 10, 2, "translator")
    cases = {s: load_case(s, setup.templates, True) for s in seeds}
    try:
        for kw in eval(sys.argv[2]):
            initialisation.fit_spine = functools.partial(fit_spine, **kw)
            rows = []
            for s, (truth, views, displays) in cases.items():
                stages = run_pipeline_once(setup, truth, views, displays, s, 2.0)[0]
                tm = clinical_measures({lv: m.pose for lv, m in truth.items()})
                row = []
                for st in ("initial", "final"):
                    m = stages[st]
                    d = np.concatenate([np.linalg.norm(m[lv].landmarks_world() - truth[lv].landmarks_world(), axis=1)
                                        for lv in m])
                    signed = clinical_measures({lv: x.pose for lv, x in m.items()}).main_cobb_deg - tm.main_cobb_deg
                    row += [d.mean(), clinical_errors(m, tm)["cobb"], signed, tilt_gain(m, truth)]
                rows.append(row)
            a = np.array(rows).mean(0)
            print(kw, "initial: landmarks %.3f mm, Cobb error %.2f (signed %+.2f) deg, tilt gain %.2f | final: "
                  "landmarks %.3f mm, Cobb error %.2f (signed %+.2f) deg, tilt gain %.2f" % tuple(a), flush=True)
    finally:
        setup.registrar.close()


if __name__ == "__main__":
    main()
