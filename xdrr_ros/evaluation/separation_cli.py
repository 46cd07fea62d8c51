# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr evaluate separation --trials N --seed S --json OUT``: paper Table II (:mod:`.separation`), its JSON
and the table and convergence PNGs next to it."""
from __future__ import annotations

import json
import pathlib
from dataclasses import replace

from .. import cli_args as check
from ..registration import RegistrationConfig
from ..similarity import METRICS
from .cases import phantom_case, synthetic_case
from .plots import plot_convergence, plot_table
from .separation import DEFAULT_LEVELS, run_separation


def add_arguments(parser):
    """Arguments of ``xdrr evaluate separation``."""
    parser.add_argument("--trials", type=check.integer(1, 100000), default=10,
                        help="random starts per level (default 10)")
    parser.add_argument("--seed", type=check.integer(0, 2 ** 32 - 1), default=0)
    parser.add_argument("--json", type=check.output_file, required=True,
                        help="output JSON path (PNGs are written next to it)")
    parser.add_argument("--levels", type=check.level_list, default=",".join(DEFAULT_LEVELS))
    parser.add_argument("--metrics", type=check.choice_list(METRICS, upper=True), default=",".join(METRICS))
    parser.add_argument("--patch-size", type=check.integer(16, 1024), default=128,
                        help="patch side in pixels (default 128)")
    parser.add_argument("--field-mm", type=check.real(1.0, 1000.0), default=100.0, help="patch field of view in mm")
    parser.add_argument("--popsize", type=check.integer(4, 200), default=None)
    parser.add_argument("--max-evaluations", type=check.integer(1, 10_000_000), default=None)
    parser.add_argument("--restarts", type=check.integer(0, 20), default=RegistrationConfig.restarts,
                        help="independent CMA-ES restarts while confidence is low (default: the registration's "
                             f"default, {RegistrationConfig.restarts}; 0 = one run per start as in the paper)")
    parser.add_argument("--full-model", action="store_true",
                        help="register the full ground-truth mesh instead of its decimated twin (slow)")
    parser.add_argument("--synthetic", action="store_true",
                        help="use synthetic stacked vertebrae instead of the real-CT phantom (development)")


def run(args):
    """Entry point of ``xdrr evaluate separation``."""
    levels = [x.strip() for x in args.levels.split(",") if x.strip()]
    metrics = [x.strip().upper() for x in args.metrics.split(",") if x.strip()]
    case = synthetic_case(levels) if args.synthetic else phantom_case()
    missing = [lv for lv in levels if lv not in case.vertebrae]
    if missing:
        print(f"levels not in the case (skipped): {missing}")
    # The restart rule keys on NCC to the target, which is low by construction in the superimposed
    # condition: there every start gets its restarts.
    over = {k: v for k, v in (("popsize", args.popsize), ("max_evaluations", args.max_evaluations)) if v}
    cfg = replace(RegistrationConfig(), restarts=args.restarts, **over)
    doc = run_separation(case, levels, metrics, args.trials, args.seed, cfg, args.patch_size, args.field_mm,
                         full_model=args.full_model)
    out = pathlib.Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1))
    plot_table(doc, out.with_suffix(".table.png"))
    plot_convergence(doc["convergence_examples"], out.with_suffix(".convergence.png"))
    print(json.dumps(doc["mean_rms_mm"], indent=1))
    print(f"wrote {out}, {out.with_suffix('.table.png')}, {out.with_suffix('.convergence.png')}")
    return 0
