# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Throw-away analysis of stored pipeline JSON (2026-12-22): the registered and final landmark means by the
vertebra's initial landmark error, for the plain weights, the plain weights + X-ray target and the shipped
prior-guided weights + X-ray target, over `--seed 1` (6 variants) and `--seed 2` (2 variants).
`python docs/results/shipped/by_initial_error.py` from the repository root."""
import json

RUNS = {
    "plain": ["docs/results/combined_target/pipeline_seed1_v6_w0.json",
              "docs/results/combined_target/pipeline_seed2_w0.json"],
    "plain + X-ray": ["docs/results/combined_target/pipeline_seed1_v6_w2.json",
                      "docs/results/combined_target/pipeline_seed2_w2.json"],
    "shipped": ["docs/results/shipped/pipeline_seed1_variants6.json", "docs/results/shipped/pipeline_seed2.json"],
}
BINS = ((0, 2), (2, 3), (3, 4), (4, float("inf")))


def mean(x):
    return sum(x) / len(x)


if __name__ == "__main__":
    for name, files in RUNS.items():
        rows = [r for f in files for v in json.load(open(f))["variants"] for r in v["rows"]]
        cells = []
        for lo, hi in BINS:
            sel = [r for r in rows if lo <= mean(r["initial_landmark_mm"]) < hi]
            cells.append(f"[{lo}, {hi}) mm: n {len(sel)}, registered "
                         f"{mean([mean(r['registered_landmark_mm']) for r in sel]):.2f}, final "
                         f"{mean([mean(r['final_landmark_mm']) for r in sel]):.2f}")
        print(f"{name}: " + "; ".join(cells))
