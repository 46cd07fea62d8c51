# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Throw-away (2026-12-22): the X-ray target's weight per view, measured on the validation variants 200-201.
Prints Table III (combined target, NCC, 5 starts x 2 variants per level) per PA / lateral scale of the shipped
weight 2 (``t3_<pa>,<lat>.json``) and the two pipeline runs. The runs used ``per_view_weight.patch`` (the scale
from ``XDRR_AUX_VIEW_SCALE``), e.g. ``XDRR_AUX_VIEW_SCALE=0.5,1 xdrr evaluate target --validation --variants 2
--trials 5 --metrics NCC --targets combined --xray-weight 2 --levels T4,T8,L1,T6,T10,T12 --json t3_0.5,1.json``
and ``... xdrr evaluate pipeline --validation --variants 2 --json pipeline_validation_0.5,1.json``.
`python docs/results/xray_view_weights/summarise.py` from the repository root."""
import glob
import json
import os

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
HELD_OUT, TRAINING = ("T4", "T8", "L1"), ("T6", "T10", "T12")


def table3_row(path):
    rms = {r["level"]: r["rms_mm"] for r in json.load(open(path))["rows"] if r["target"] == "combined"}
    parts = [f"{np.mean([rms[lv] for lv in group]):.2f} ({' / '.join(f'{rms[lv]:.2f}' for lv in group)})"
             for group in (HELD_OUT, TRAINING)]
    return " | ".join(parts) + f" | {np.mean([rms[lv] for lv in HELD_OUT + TRAINING]):.2f}"


if __name__ == "__main__":
    print("| PA, lateral scale of the weight | held-out T4 / T8 / L1 | training T6 / T10 / T12 | all |")
    for path in sorted(glob.glob(os.path.join(HERE, "t3_*.json"))):
        print(f"| {os.path.basename(path)[3:-5]} | {table3_row(path)} |")
    for path in sorted(glob.glob(os.path.join(HERE, "pipeline_validation_*.json"))):
        d = json.load(open(path))
        print(f"pipeline {os.path.basename(path)[20:-5]}: registered {d['registered']['landmark_mean_mm']:.2f} mm, "
              f"final {d['final']['landmark_mean_mm']:.2f} mm, Cobb {d['cobb_error_deg']:.1f} deg, "
              f"AVR {d['avr_error_deg']:.1f} deg")
