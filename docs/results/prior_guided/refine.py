"""Throw-away: pipeline on validation variants, then R refinement passes (re-translate about the last result,
warm-started update search on the same radiographs). Prints landmark mean per stage."""
import sys, types, numpy as np
from xdrr_ros.evaluation.pipeline import build_setup, pipeline_config, load_case, run_pipeline_once, clinical_errors
from xdrr_ros.evaluation.update import update_once
from xdrr_ros.spine import clinical_measures
def main():
    R = int(sys.argv[1]) if len(sys.argv) > 1 else 2
    setup = build_setup(pipeline_config(), workers=2)
    def err(models, truth):
        return np.mean([np.linalg.norm(models[lv].landmarks_world() - truth[lv].landmarks_world(), axis=1).mean() for lv in truth])
    allrows = []
    for seed in (200, 201):
        truth, views, displays = load_case(seed, setup.templates)
        stages, results, reg, sec = run_pipeline_once(setup, truth, views, displays, seed, 2.0)
        tm = clinical_measures({lv: m.pose for lv, m in truth.items()})
        row = [err(stages["initial"], truth), err(stages["registered"], truth), err(stages["final"], truth)]
        cl = [clinical_errors(stages["final"], tm)["cobb"]]
        last = stages["final"]
        data = types.SimpleNamespace(models=truth, views=views)
        for r in range(R):
            last, res, reg, sec2, _ = update_once(setup, last, data, displays, seed + 10 * r, 2)
            row.append(err(last, truth)); cl.append(clinical_errors(last, tm)["cobb"])
        print(seed, "landmark mean init/registered/final/refined...:", " ".join(f"{x:.2f}" for x in row), "cobb", " ".join(f"{x:.1f}" for x in cl), flush=True)
        allrows.append(row)
    print("mean", " ".join(f"{x:.2f}" for x in np.mean(allrows, 0)))

if __name__ == '__main__':
    main()
