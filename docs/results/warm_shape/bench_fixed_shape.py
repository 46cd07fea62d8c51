# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The update's registration at the last fitted shape, two ways, in one process (throw-away, 2026-12-22):
A = the pipeline's registrar (shape models) with the shape held fixed (``fixed_shape``, what ships now, as the
registration node does), B = a registrar of baked meshes (the shape model at the last coefficients, what the
core update did before). Oracle targets of the first moved pair of ``--seed 1``'s variant, in-process
(workers 1), ABAB over REPEATS optimiser seeds; prints per way the median seconds, the evaluations and the
landmark mean of the registrations (before the regularisation) over the seeds.

usage: tools/venv_exec.sh python docs/results/warm_shape/bench_fixed_shape.py [REPEATS]
"""
import sys
import time
from dataclasses import replace

import numpy as np


def main(repeats=3):
    from xdrr_ros.evaluation.pipeline import (build_setup, load_case, pipeline_config, registration_targets,
                                              run_pipeline_once)
    from xdrr_ros.evaluation.update import moved_variant_data
    from xdrr_ros.registration.spine_registrar import SpineRegistrar
    from xdrr_ros.spine.initialisation import DEFAULT_DETECTION_SD_MM
    from xdrr_ros.spine.update import UPDATE_SEARCH, warm_search
    from xdrr_ros.translation.dataset import case_seeds

    seed = case_seeds(1, 1, False)[0]
    setup = build_setup(pipeline_config(), 10, 1, "oracle")
    truth, views, _ = load_case(seed, setup.templates, False)
    stages, _, _, _ = run_pipeline_once(setup, truth, views, None, seed, DEFAULT_DETECTION_SD_MM)
    last = stages["final"]
    data = moved_variant_data(seed, 1, with_xray=False)
    targets, _ = registration_targets(setup, data.models, data.views, None, last)
    tasks = [(lv, targets[lv][0], targets[lv][1], last[lv].pose) for lv in last]
    baked = {lv: (setup.shape_models[lv].mesh(m.shape_coefficients), setup.shape_models[lv].landmarks(
        m.shape_coefficients), None) for lv, m in last.items()}
    ways = {"A fixed_shape": (setup.registrar, {lv: warm_search(m.shape_coefficients) for lv, m in last.items()}),
            "B baked mesh": (SpineRegistrar(replace(setup.registrar.config, **UPDATE_SEARCH), baked, 1), None)}
    rows = {k: [] for k in ways}
    for k in range(repeats):
        for name, (registrar, per_task) in ways.items():
            t = time.perf_counter()
            res = registrar.register_all(tasks, per_task, seed=seed + 1 + k)
            sec = time.perf_counter() - t
            err = np.mean([np.linalg.norm(r.landmarks_world - data.models[lv].landmarks_world(), axis=1).mean()
                           for lv, r in res.items()])
            rows[name].append((sec, sum(r.evaluations for r in res.values()), err))
    for name, r in rows.items():
        a = np.array(r)
        print(f"{name}: median {np.median(a[:, 0]):.3f} s, evaluations {np.mean(a[:, 1]):.0f}, landmark mean "
              f"{np.mean(a[:, 2]):.3f} mm (per seed {', '.join(f'{e:.3f}' for e in a[:, 2])}; seconds "
              f"{', '.join(f'{s:.2f}' for s in a[:, 0])})")
    ratio = np.median(np.array(rows['A fixed_shape'])[:, 0]) / np.median(np.array(rows['B baked mesh'])[:, 0])
    print(f"ratio A / B: {ratio:.3f}")
    for registrar, _ in ways.values():
        registrar.close()


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
