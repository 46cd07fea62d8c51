# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Throw-away (2026-12-22): the pipeline's 14 registrations of validation variant 200 in one process, one
worker, with ``_cma_run`` before BoxBounds (commit 5ae8a4e, pycma holding the bounds) and now, alternating
3 times; prints the times, their medians' ratio and whether every pose is identical. `python ab_registrations.py`
from the repository root."""
import subprocess
import sys
import time

import numpy as np
import xdrr_ros.registration.optimiser as now
from xdrr_ros.evaluation.pipeline import build_setup, initial_spine, load_case, pipeline_config, registration_targets
from xdrr_ros.registration import XRAY_WEIGHT

before = type(sys)("xdrr_ros.registration.optimiser_before")
before.__package__ = "xdrr_ros.registration"
sys.modules[before.__name__] = before
exec(compile(subprocess.check_output(["git", "show", "5ae8a4e:xdrr_ros/registration/optimiser.py"], text=True),
             "optimiser_before", "exec"), before.__dict__)

if __name__ == "__main__":
    setup = build_setup(pipeline_config(auxiliary_weight=XRAY_WEIGHT), 10, 1, "translator")
    truth, views, displays = load_case(200, setup.templates, True)
    centres, initial = initial_spine(setup, truth, 200, 2.0)
    targets, aux = registration_targets(setup, truth, views, displays, initial)
    tasks = [(lv, targets[lv][0], targets[lv][1], initial[lv].pose) for lv in initial]
    runs = {"pycma bounds (before)": before._cma_run, "BoxBounds (now)": now._cma_run}
    times, poses = {k: [] for k in runs}, {}
    for _ in range(3):
        for k, fn in runs.items():
            now._cma_run = fn
            t = time.perf_counter()
            res = setup.registrar.register_all(tasks, auxiliary_targets=aux, seed=200)
            times[k].append(time.perf_counter() - t)
            poses[k] = [res[lv].pose for lv in initial]
    a, b = times.values()
    print({k: [round(x, 2) for x in v] for k, v in times.items()})
    same = all(np.array_equal(x, y) for x, y in zip(*poses.values()))
    print(f"median {np.median(a):.2f} s -> {np.median(b):.2f} s ({np.median(a) / np.median(b):.2f} x); "
          f"poses identical: {same}")
