# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Per-variant spread of the pipeline's figures on the held-out seeds (2026-12-22): for each run given, the
landmark mean of the initial, registered and final solutions, the Cobb and AVR errors and the time per spine,
as mean over variants with a 95 % interval of that mean (t distribution over the variants: each variant is one
patient posture, its 14 vertebrae are not independent), then all runs pooled. `python
docs/results/seed4/summarise.py RUN.json ...` from the repository root (default: seeds 1, 2 and 4 as stored)."""
import json
import sys

import numpy as np
from scipy import stats

DEFAULT = ("docs/results/shipped/pipeline_seed1_variants6.json", "docs/results/shipped/pipeline_seed2.json",
           "docs/results/seed4/pipeline_seed4_variants10.json")


def per_variant(run):
    """{figure: [value per variant]} of one pipeline JSON."""
    out = {f"{stage} landmarks (mm)": [np.mean([np.mean(r[f"{stage}_landmark_mm"]) for r in v["rows"]])
                                       for v in run["variants"]] for stage in ("initial", "registered", "final")}
    out["Cobb error (deg)"] = [v["clinical"]["final"]["cobb"] for v in run["variants"]]
    out["AVR error (deg)"] = [v["clinical"]["final"]["avr"] for v in run["variants"]]
    out["s per spine"] = [v["seconds"]["total"] for v in run["variants"]]
    return out


def interval(values):
    """(mean, half-width of its 95 % interval) over the variants."""
    x = np.asarray(values, dtype=float)
    half = stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x)) if len(x) > 1 else float("nan")
    return float(x.mean()), float(half)


def main(paths):
    pooled = {}
    for path in paths:
        figures = per_variant(json.load(open(path)))
        n = len(next(iter(figures.values())))
        print(f"{path} ({n} variants)")
        for name, values in figures.items():
            pooled.setdefault(name, []).extend(values)
            mean, half = interval(values)
            print(f"  {name:26s} {mean:6.2f} ± {half:.2f}")
    print(f"pooled ({len(next(iter(pooled.values())))} variants)")
    for name, values in pooled.items():
        mean, half = interval(values)
        print(f"  {name:26s} {mean:6.2f} ± {half:.2f}")


if __name__ == "__main__":
    main(sys.argv[1:] or DEFAULT)
