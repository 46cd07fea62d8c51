# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Throw-away (2026-12-22): per-axis landmark errors of the initial, registered and final models (world frame
and each vertebra's true frame) on the validation variants 200-201, N detection seeds each, and what
per-axis weights could gain over the regularisation's one weight per vertebra. `python error_axes.py 2`."""
import json
import sys

import numpy as np
from xdrr_ros.evaluation.pipeline import build_setup, load_case, pipeline_config, run_pipeline_once
from xdrr_ros.registration import XRAY_WEIGHT
from xdrr_ros.spine.initialisation import DEFAULT_DETECTION_SD_MM
from xdrr_ros.translation.dataset import case_seeds

STAGES = ("initial", "registered", "final")


def best_blend(sd_a, sd_b):
    """RMS (over axes) of the best single-weight blend of two independent estimates with per-axis SDs, and of
    the per-axis optimal blend."""
    a, b = np.asarray(sd_a) ** 2, np.asarray(sd_b) ** 2
    w = np.linspace(0.0, 1.0, 1001)[:, None]
    one = np.sqrt((w ** 2 * a + (1 - w) ** 2 * b).sum(axis=1).min())
    return float(one), float(np.sqrt((a * b / (a + b)).sum()))


if __name__ == "__main__":
    n_det = int(sys.argv[1])
    setup = build_setup(pipeline_config(auxiliary_weight=XRAY_WEIGHT), 10, 2, "translator")
    rows = []
    for seed in case_seeds(0, 2, True):
        truth, views, displays = load_case(seed, setup.templates, True)
        for ds in range(n_det):
            stages, _, _, _ = run_pipeline_once(setup, truth, views, displays, seed + 7919 * ds,
                                                DEFAULT_DETECTION_SD_MM)
            for lv in stages["initial"]:
                row = {"seed": seed, "det": ds, "level": lv, "R_truth": truth[lv].pose[:3, :3].tolist()}
                for k in STAGES:
                    row[k] = (stages[k][lv].landmarks_world() - truth[lv].landmarks_world()).tolist()
                rows.append(row)
    setup.registrar.close()
    out = {}
    for k in STAGES:
        d = np.concatenate([np.array(r[k]) for r in rows])
        local = np.concatenate([np.array(r[k]) @ np.array(r["R_truth"]) for r in rows])
        out[k] = {"world_rms_xyz_mm": np.sqrt((d ** 2).mean(0)).tolist(), "world_mean_xyz_mm": d.mean(0).tolist(),
                  "local_rms_xyz_mm": np.sqrt((local ** 2).mean(0)).tolist()}
        print(k, {m: np.round(v, 2).tolist() for m, v in out[k].items()})
    one, per_axis = best_blend(out["registered"]["world_rms_xyz_mm"], out["initial"]["world_rms_xyz_mm"])
    out["blend_registered_initial_mm"] = {"one_weight": one, "per_axis_weights": per_axis}
    print(f"registered + initial blended: one weight {one:.3f} mm, per-axis weights {per_axis:.3f} mm")
    json.dump(out, open("error_axes_validation.json", "w"), indent=1)
