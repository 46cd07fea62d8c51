# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Summarise a validation run of val.sh: python sum.py DIR PREFIX (reads DIR/PREFIX_t3.json, DIR/PREFIX_t1.json)."""
import json
import sys

import numpy as np

HELD_OUT = {"T4", "T8", "L1"}


def main(folder, prefix):
    rows = json.load(open(f"{folder}/{prefix}_t3.json"))["rows"]
    for target in ("translated", "xray"):
        for metric in ("NCC", "NCC_GRAD"):
            sel = [r for r in rows if r["target"] == target and r["metric"] == metric]
            held = [r for r in sel if r["level"] in HELD_OUT]
            train = [r for r in sel if r["level"] not in HELD_OUT]
            print(f"{prefix} {target:10s} {metric:8s} held-out {np.mean([r['mean_mm'] for r in held]):.2f} mm "
                  f"({100 * np.mean([r['success_rate'] for r in held]):.0f}% <2mm)  "
                  f"train {np.mean([r['mean_mm'] for r in train]):.2f} mm")
    table1 = json.load(open(f"{folder}/{prefix}_t1.json"))
    for view in ("pa", "lat"):
        h, t = table1[view]["heldout"], table1[view]["train"]
        print(f"{prefix} {view} SSIM held/train {h['ssim_mean']:.3f}/{t['ssim_mean']:.3f} "
              f"NCC {h['ncc_mean']:.3f}/{t['ncc_mean']:.3f} gain {h['middle_position_gain']:.2f}")


if __name__ == "__main__":
    main(*sys.argv[1:3])
