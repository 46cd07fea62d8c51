# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The pipeline on the validation variants, then R refinement passes (re-translate about the last result, the
update's warm search on the same radiographs): python refine.py R. Prints the landmark mean per stage."""
import sys
import types

import numpy as np

from xdrr_ros.evaluation.pipeline import build_setup, clinical_errors, load_case, pipeline_config, run_pipeline_once
from xdrr_ros.evaluation.update import update_once
from xdrr_ros.spine import clinical_measures


def landmark_mean(models, truth):
    return np.mean([np.linalg.norm(models[lv].landmarks_world() - truth[lv].landmarks_world(), axis=1).mean()
                    for lv in truth])


def main(passes):
    setup = build_setup(pipeline_config(), workers=2)
    means = []
    for seed in (200, 201):
        truth, views, displays = load_case(seed, setup.templates)
        stages, _, _, _ = run_pipeline_once(setup, truth, views, displays, seed, 2.0)
        measures = clinical_measures({lv: m.pose for lv, m in truth.items()})
        row = [landmark_mean(stages[s], truth) for s in ("initial", "registered", "final")]
        cobb = [clinical_errors(stages["final"], measures)["cobb"]]
        last, data = stages["final"], types.SimpleNamespace(models=truth, views=views)
        for r in range(passes):
            last = update_once(setup, last, data, displays, seed + 10 * r, 2)[0]
            row.append(landmark_mean(last, truth))
            cobb.append(clinical_errors(last, measures)["cobb"])
        print(seed, "landmark mean initial / registered / final / refined:", " ".join(f"{x:.2f}" for x in row),
              "Cobb error", " ".join(f"{x:.1f}" for x in cobb), flush=True)
        means.append(row)
    print("mean", " ".join(f"{x:.2f}" for x in np.mean(means, 0)))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 2)
