# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Pipeline landmark means by stage at held-out and training levels: python pipe_levels.py PIPELINE.json ..."""
import json
import sys

import numpy as np

HELD_OUT = {"T4", "T8", "L1"}


def main(paths):
    for path in paths:
        rows = [r for v in json.load(open(path))["variants"] for r in v["rows"]]
        for stage in ("initial", "registered", "final"):
            held = [np.mean(r[f"{stage}_landmark_mm"]) for r in rows if r["level"] in HELD_OUT]
            train = [np.mean(r[f"{stage}_landmark_mm"]) for r in rows if r["level"] not in HELD_OUT]
            print(f"{path.split('/')[-1]:22s} {stage:10s} held-out {np.mean(held):.2f} mm (n={len(held)})  "
                  f"training levels {np.mean(train):.2f} mm (n={len(train)})")


if __name__ == "__main__":
    main(sys.argv[1:])
