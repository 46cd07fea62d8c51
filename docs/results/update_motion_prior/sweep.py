# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The update with the motion prior at several SDs (None: without it), each from the same first pipeline.

usage: tools/venv_exec.sh python docs/results/update_motion_prior/sweep.py translator|oracle --validation|--seed=N
       None,1.5 [OUT_DIR]
"""
import argparse
import functools
import json
import os
import sys

import xdrr_ros.evaluation.update as evaluation_update
import xdrr_ros.spine.update as spine_update


def main():
    targets, case, sds = sys.argv[1], sys.argv[2], sys.argv[3]
    out_dir = sys.argv[4] if len(sys.argv) > 4 else os.environ.get("OUT", "/tmp/update_motion_prior")
    os.makedirs(out_dir, exist_ok=True)
    evaluation_update.moved_variant_data = functools.lru_cache(None)(evaluation_update.moved_variant_data)
    plain = spine_update.update_spine
    for sd in [None if x == "None" else float(x) for x in sds.split(",")]:
        spine_update.update_spine = functools.partial(plain, motion_prior_sd_mm=sd)
        path = os.path.join(out_dir, f"u_{targets}_{case}_{sd}.json")
        args = argparse.Namespace(seed=int(case.split("=")[1]) if case.startswith("--seed") else 0, json=path,
                                  modes=10, workers=2, targets=targets, weights_dir=None, updates=2,
                                  validation=case == "--validation")
        evaluation_update.run(args)
        doc = json.load(open(path))
        print("SD", sd, doc["landmark_mean_mm"], doc["seconds_per_update"], flush=True)


if __name__ == "__main__":
    main()
