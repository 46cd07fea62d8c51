# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr evaluate failures``: calibrate the confidence on one set of variants, measure it on another.

``xdrr evaluate failures --seed S --calibration-seed C --variants K --trials N --json OUT
[--mode rigid|nonrigid] [--write-calibration PATH|package]``. Cases and rates:
:mod:`xdrr_ros.evaluation.failure_detection`. The JSON holds the calibration, the rates of the raw
(uncalibrated) rule and of the calibrated one on the test variants (overall, per condition, per fault) and
every case.
"""
from __future__ import annotations

import datetime
import json
import pathlib
import time

import numpy as np

from .. import cli_args as check
from ..registration.optimiser import XRAY_WEIGHT
from . import failure_detection as fd

DEFAULT_LEVELS = ("T4", "T8", "T11", "L1")
MODES = ("rigid", "nonrigid")
REGISTERED_MODEL = {"rigid": "the variant's ground-truth mesh, rigid NCC (Table III set-up)",
                    "nonrigid": "the level's mean shape from the pipeline's initial spine, non-rigid NCC (Table IV "
                                "set-up)"}


def add_arguments(parser):
    parser.add_argument("--seed", type=check.integer(0, 10 ** 6), default=0,
                        help="evaluation seed of the test variants (default 0)")
    parser.add_argument("--calibration-seed", type=check.integer(0, 10 ** 6), default=3,
                        help="evaluation seed of the calibration variants (default 3, not the report's --seed 1; "
                             "must differ from --seed)")
    parser.add_argument("--variants", type=check.integer(1, 99), default=2, help="variants per set (default 2)")
    parser.add_argument("--trials", type=check.integer(1, 1000), default=2,
                        help="random starts per level (default 2)")
    parser.add_argument("--levels", type=check.level_list, default=None,
                        help="comma-separated levels (default: " + ",".join(DEFAULT_LEVELS) + " rigid, every level of "
                             "the spine non-rigid)")
    parser.add_argument("--mode", choices=MODES, default="rigid",
                        help="rigid: the variant's own mesh from Table III starts (the registration node's fits); "
                             "nonrigid: the pipeline's fits of the mean shapes from its initial spine (one trial = "
                             "one draw of the body-centre detections)")
    parser.add_argument("--workers", type=check.integer(1, 64), default=None,
                        help="registration worker processes of --mode nonrigid (default: one per CPU)")
    parser.add_argument("--xray-weight", type=check.real(0.0, 100.0), default=XRAY_WEIGHT,
                        help="the X-ray patch as each fit's second target, with this weight (as the pipeline's "
                             "--xray-weight; default %(default)s; 0: none)")
    parser.add_argument("--max-false-ok", type=check.real(0.0, 0.5), default=0.0,
                        help="share of bad calibration fits allowed to be OK (default 0: none)")
    parser.add_argument("--json", type=check.output_file, required=True, help="output JSON path")
    parser.add_argument("--from-cases", type=check.input_path("file"),
                        help="refit on the cases of an earlier run's JSON (no registration; its mode and "
                             "provenance are kept, the options of new registrations are ignored)")
    parser.add_argument("--write-calibration", type=_calibration_target,
                        help="write the calibration to PATH ('package': the shipped file)")


def _calibration_target(text):
    return text if text == "package" else check.output_file(text)


def _check(args):
    if args.seed == args.calibration_seed:
        raise check.UsageError("--calibration-seed must differ from --seed (the test variants)")


def calibrate_and_measure(cal_rows, test_rows, max_false_ok, provenance, mode="rigid", xray_weight=0.0):
    """(calibration, document) from the calibration set's and the test set's rows (fits made with the X-ray
    target weighted ``xray_weight``)."""
    from ..registration.calibration import fit_calibration

    cal = fit_calibration(np.array([r["features"] for r in cal_rows]), np.array([r["good"] for r in cal_rows]),
                          max_false_ok=max_false_ok, mode=mode, provenance=provenance, auxiliary_weight=xray_weight)
    doc = {"experiment": "failure detection: calibrated confidence vs true landmark error (< 2 mm good)",
           "calibration": json.loads(cal.to_json()),
           "calibration_set": {"raw": fd.breakdown(cal_rows), "calibrated": fd.breakdown(cal_rows, cal)},
           "test_set": {"raw": fd.breakdown(test_rows), "calibrated": fd.breakdown(test_rows, cal)},
           "cases": {"calibration": cal_rows, "test": test_rows}}
    return cal, doc


def _run_cases(args):
    """(calibration rows, test rows, provenance) of new registrations."""
    from ..translation import dataset as ds
    from ..translation.translator import Translator
    from .pipeline import default_workers

    levels = [lv.strip() for lv in args.levels.split(",") if lv.strip()] if args.levels else None
    cal_seeds = ds.evaluation_seeds(args.calibration_seed, args.variants)
    test_seeds = ds.evaluation_seeds(args.seed, args.variants)
    translator = Translator()
    if args.mode == "rigid":
        levels = levels or list(DEFAULT_LEVELS)
        cal_rows = fd.run_cases(cal_seeds, levels, args.trials, args.calibration_seed, translator,
                                xray_weight=args.xray_weight)
        test_rows = fd.run_cases(test_seeds, levels, args.trials, args.seed, translator, xray_weight=args.xray_weight)
    else:
        workers = args.workers or default_workers()
        cal_rows = fd.run_pipeline_cases(cal_seeds, levels, args.trials, args.calibration_seed, translator, workers,
                                         xray_weight=args.xray_weight)
        test_rows = fd.run_pipeline_cases(test_seeds, levels, args.trials, args.seed, translator, workers,
                                          xray_weight=args.xray_weight)
    named = ("seed", "calibration_seed", "variants", "trials", "levels", "mode", "xray_weight", "max_false_ok")
    provenance = {"command": "xdrr evaluate failures " + " ".join(
        f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items() if v is not None and k in named),
        "calibration_variants": list(cal_seeds), "test_variants": list(test_seeds),
        "levels": list(dict.fromkeys(r["level"] for r in cal_rows)),
        "translator_weights_exported": {v: translator.metadata[v].get("exported") for v in translator.metadata},
        "date": datetime.date.today().isoformat(), "registered_model": REGISTERED_MODEL[args.mode],
        "translator_prior_input": any(
            translator.metadata[v].get("prior_input", False) for v in translator.metadata)}
    return cal_rows, test_rows, provenance


def _recorded_xray_weight(calibration):
    """The X-ray target weight the cases of a stored calibration were made with: its field, else the
    ``--xray-weight`` of its command (a run made before the field), else 0."""
    if "auxiliary_weight" in calibration:
        return float(calibration["auxiliary_weight"])
    words = calibration.get("provenance", {}).get("command", "").split()
    return float(words[words.index("--xray-weight") + 1]) if "--xray-weight" in words else 0.0


def run(args):
    from ..registration.calibration import SHIPPED_CALIBRATIONS

    _check(args)
    out = pathlib.Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if args.from_cases:   # a refit: the cases, their provenance, mode and wall time are the earlier run's
        earlier = json.loads(pathlib.Path(args.from_cases).read_text())
        cal_rows, test_rows = earlier["cases"]["calibration"], earlier["cases"]["test"]
        mode = earlier["calibration"]["mode"]
        xray_weight = _recorded_xray_weight(earlier["calibration"])
        provenance = {**earlier["calibration"]["provenance"], "refit_from_cases": str(args.from_cases),
                      "date": datetime.date.today().isoformat()}
    else:
        cal_rows, test_rows, provenance = _run_cases(args)
        mode, xray_weight = args.mode, args.xray_weight
    cal, doc = calibrate_and_measure(cal_rows, test_rows, args.max_false_ok, provenance, mode, xray_weight)
    seconds = time.perf_counter() - t0
    doc.update({"wall_seconds": earlier["wall_seconds"], "refit_wall_seconds": seconds} if args.from_cases
               else {"wall_seconds": seconds})
    out.write_text(json.dumps(doc, indent=1))
    if args.write_calibration:
        path = (SHIPPED_CALIBRATIONS[mode] if args.write_calibration == "package"
                else pathlib.Path(args.write_calibration))
        path.write_text(cal.to_json())
        print(f"calibration written to {path}")
    print(json.dumps({k: doc["test_set"][k]["all"] for k in ("raw", "calibrated")}, indent=1))
    return 0
