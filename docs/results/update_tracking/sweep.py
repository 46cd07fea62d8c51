# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The update with and without tracking at several prior SDs, each from the same first result (throw-away,
2026-12-22; needs ``git apply docs/results/update_tracking/tracking.patch``).

usage: tools/venv_exec.sh python docs/results/update_tracking/sweep.py SEED SPECS
SPECS: comma-separated SDs (mm) of the prior with tracking, "n" + SD without it (e.g. n1.5,1.5,1.0,0.75)
"""
import functools
import sys

import numpy as np

import xdrr_ros.evaluation.update as evaluation_update
import xdrr_ros.spine.update as spine_update
from xdrr_ros.geometry.projection import VIEW_NAMES
from xdrr_ros.translation.dataset import standard_display, variant_data

from diag import first_result


def main():
    seed, specs = int(sys.argv[1]), sys.argv[2].split(",")
    from xdrr_ros.evaluation.pipeline import build_setup, pipeline_config

    first = first_result(seed)
    setup = build_setup(pipeline_config(), 10, 2, "translator")
    setup.registrar.close()
    d0 = variant_data(seed)
    datas = [evaluation_update.moved_variant_data(seed, k + 1) for k in range(2)]
    displays = [{n: standard_display(d, n, seed=k + 1) for n in VIEW_NAMES} for k, d in enumerate(datas)]
    plain = spine_update.update_spine
    for spec in specs:
        spine_update.update_spine = functools.partial(plain, motion_prior_sd_mm=float(spec.lstrip("n")))
        last, rows = first, []
        before = None if spec.startswith("n") else ({n: standard_display(d0, n) for n in VIEW_NAMES}, d0.views)
        for k, (data, disp) in enumerate(zip(datas, displays)):
            new, _, _, sec, _, _ = evaluation_update.update_once(setup, last, data, disp, seed + k + 1, 2, before)
            truth = {lv: data.models[lv] for lv in last}
            rows.append((evaluation_update._errors(new, truth).mean(), sec["total"]))
            last = new
            before = None if before is None else (disp, data.views)
        print(spec, [f"{a:.2f} mm ({t:.2f} s)" for a, t in rows], f"mean {np.mean([r[0] for r in rows]):.3f}")


if __name__ == "__main__":
    main()
