# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Throw-away (2026-12-22): the 32-variant translator against the shipped one on the validation variants 200-201:
Table III (NCC; translated and combined targets; per level mean error and share < 2 mm), the pipeline and Table I,
from the JSON of val.sh and the shipped weights' stored runs. `python docs/results/train_variants32/compare.py`
from the repository root."""
import json
import os

import numpy as np

RUNS = {"shipped": ("docs/results/prior_guided/table3_validation_prior_strict_combined.json",
                    "docs/results/gradient_loss/pipeline_validation_shipped_rerun.json",
                    "docs/results/prior_guided/table1_validation_prior_strict.json"),
        "32 variants": ("docs/results/train_variants32/table3_validation_v32.json",
                        "docs/results/train_variants32/pipeline_validation_v32.json",
                        "docs/results/train_variants32/table1_validation_v32.json")}
GROUPS = {"held-out": ("T4", "T8", "L1"), "training": ("T6", "T10", "T12")}


def table3(path, target):
    rows = {r["level"]: r for r in json.load(open(path))["rows"] if r["target"] == target}
    out = []
    for name, levels in GROUPS.items():
        mean = np.mean([rows[lv]["mean_mm"] for lv in levels])
        share = np.mean([rows[lv]["success_rate"] for lv in levels])
        per_level = " / ".join(f"{rows[lv]['mean_mm']:.2f}" for lv in levels)
        out.append(f"{name} {per_level} ({mean:.2f}, {100 * share:.0f} %)")
    return "; ".join(out)


if __name__ == "__main__":
    for name, (t3, pipe, t1) in RUNS.items():
        if not os.path.exists(t1):
            continue
        p = json.load(open(pipe))
        print(f"== {name}")
        for target in ("translated", "combined"):
            print(f"  Table III {target}: {table3(t3, target)}")
        split = p["by_translator_split"]
        print(f"  pipeline registered / final {p['registered']['landmark_mean_mm']:.2f} / "
              f"{p['final']['landmark_mean_mm']:.2f} mm; held-out levels "
              f"{split['held_out_levels']['registered']['landmark_mean_mm']:.2f} / "
              f"{split['held_out_levels']['final']['landmark_mean_mm']:.2f} mm; Cobb {p['cobb_error_deg']:.1f} deg")
        t = json.load(open(t1))
        print("  Table I held-out SSIM / NCC " + ", ".join(
            f"{v} {t[v]['heldout']['ssim_mean']:.3f} / {t[v]['heldout']['ncc_mean']:.3f}" for v in ("pa", "lat")))
