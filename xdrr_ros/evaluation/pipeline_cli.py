# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr evaluate pipeline --variants K --seed S --json OUT``: paper Tables IV / V (:mod:`.pipeline`).

JSON: ``initial`` / ``registered`` (before regularisation) / ``final``, each with ``landmark_mean_mm``,
``landmark_sd_mm``, ``landmark_rms_mm``, ``share_below_1_5mm``; ``cobb_error_deg``, ``avr_error_deg``,
``kyphosis_error_deg`` (final, T1-T12); ``seconds_total``, ``seconds_per_vertebra`` (one spine: initialise +
translate + register + regularise, mean over variants); ``table_iv`` (region x level group per stage),
``table_v`` (clinical errors per stage), ``seconds_per_stage``, ``setup_seconds`` (models, shape models,
workers and translator loaded once), ``by_translator_split`` (the stages' landmark stats at the translator's
held-out levels and at its training levels: a new patient has only unseen levels, so the held-out ones speak
for one), ``variants`` (per variant and level). The Fig. 13 box plot is written next to the JSON
(``.fig13.png``).
"""
from __future__ import annotations

import json
import pathlib
import time

from .. import cli_args as check
from ..registration.optimiser import XRAY_WEIGHT
from ..similarity import METRICS
from .pipeline import default_workers


def add_arguments(parser):
    """Arguments of ``xdrr evaluate pipeline``."""
    parser.add_argument("--variants", type=check.integer(1, 100), default=2,
                        help="number of evaluation variants (default 2)")
    parser.add_argument("--seed", type=check.integer(0, 2 ** 32 - 1), default=0,
                        help="evaluation seed (variants 1000 + 100 seed + k)")
    parser.add_argument("--json", type=check.output_file, required=True,
                        help="output JSON path (the box plot is written next to it)")
    check.add_validation_flag(parser)
    add_run_arguments(parser)
    parser.add_argument("--detection-sd", type=check.real(0.0, 100.0), default=None,
                        help="SD (mm per axis) of the simulated body-centre detections (default: the spine "
                             "module's DEFAULT_DETECTION_SD_MM)")
    parser.add_argument("--metric", type=str.upper, choices=METRICS, default="NCC")
    parser.add_argument("--restarts", type=check.integer(0, 20), default=0,
                        help="CMA-ES restarts while confidence < 0.9 (default 0, one run per vertebra as the paper: "
                             "translated targets rarely reach 0.9 NCC, so restarts would triple the time)")


def add_run_arguments(parser):
    """The arguments ``xdrr evaluate pipeline`` and ``xdrr evaluate update`` share: workers, shape modes,
    targets, translator weights, the X-ray target's weight."""
    parser.add_argument("--workers", type=check.integer(1, 64), default=default_workers(),
                        help="registration worker processes (default: the CPUs, here %(default)s; on 2 cores "
                             "measured 9.2 s per spine against 13.7 s with one process whose renderer uses both)")
    parser.add_argument("--modes", type=check.integer(1, 100), default=10, help="shape modes per level (default 10)")
    parser.add_argument("--targets", choices=("translator", "oracle"), default="translator",
                        help="registration targets: the translator's middle channel (default) or the ground-"
                             "truth DRR of the varied mesh (diagnostic)")
    parser.add_argument("--weights-dir", type=check.input_path("dir"), default=None,
                        help="translator weights folder (default: the shipped ones)")
    parser.add_argument("--xray-weight", type=check.real(0.0, 100.0), default=XRAY_WEIGHT,
                        help="weight of NCC_GRAD against the X-ray patch itself, added to each view's score "
                             "(default %(default)s; 0: the translated target alone)")


def _print_summary(doc):
    for stage in ("initial", "registered", "final"):
        s = doc[stage]
        print(f"{stage:>10}: landmarks {s['landmark_mean_mm']:.2f} +- {s['landmark_sd_mm']:.2f} mm, RMS "
              f"{s['landmark_rms_mm']:.2f}, {100 * s['share_below_1_5mm']:.1f} % < 1.5 mm")
    split = doc["by_translator_split"]
    print(f"translator's held-out levels ({' '.join(split['held_out'])}) / training levels, landmark mean: "
          + ", ".join(f"{stage} {split['held_out_levels'][stage]['landmark_mean_mm']:.2f} / "
                      f"{split['training_levels'][stage]['landmark_mean_mm']:.2f} mm"
                      for stage in ("initial", "registered", "final")))
    for stage in ("initial", "final"):
        t = doc["table_v"][stage]
        print(f"{stage:>10}: " + ", ".join(f"{k} {v['mean_deg']:.2f} +- {v['sd_deg']:.2f} deg" for k, v in t.items()))
    sec = doc["seconds_per_stage"]
    print("seconds per spine: " + ", ".join(f"{k} {v:.2f}" for k, v in sec.items())
          + f"; {doc['seconds_per_vertebra']:.2f} s per vertebra; statuses {doc['status_counts']}")


def run(args):
    """Entry point of ``xdrr evaluate pipeline``."""
    check.check_validation_variants(args)
    from ..spine.initialisation import DEFAULT_DETECTION_SD_MM
    from ..translation.dataset import case_seeds
    from .pipeline import build_setup, evaluate_variant, pipeline_config, summarise
    from .plots import plot_pose_errors

    sd = DEFAULT_DETECTION_SD_MM if args.detection_sd is None else args.detection_sd
    cfg = pipeline_config(args.metric, args.restarts, auxiliary_weight=args.xray_weight)
    t0 = time.perf_counter()
    setup = build_setup(cfg, args.modes, args.workers, args.targets, weights_dir=args.weights_dir)
    setup_s = time.perf_counter() - t0
    print(f"setup {setup_s:.1f} s ({len(setup.templates)} levels, {args.modes} modes, {args.workers} worker(s), "
          f"targets {args.targets})")
    seeds, variants = case_seeds(args.seed, args.variants, args.validation), []
    try:
        for s in seeds:
            variants.append(evaluate_variant(setup, s, sd))
            v = variants[-1]
            print(f"variant {s}: {v['seconds']['total']:.1f} s, corrected {v['corrected']}")
    finally:
        setup.registrar.close()
    doc = {"seed": args.seed, "variant_seeds": list(seeds),
           "levels": list(setup.templates), "targets": args.targets, "detection_sd_mm": sd,
           "n_modes": args.modes, "workers": args.workers, "metric": args.metric, "restarts": args.restarts,
           "xray_weight": args.xray_weight,
           "setup_seconds": setup_s,
           "translator": None if setup.translator is None else setup.translator.metadata["pa"],
           "initial_shape": "the level's mean shape (undeformed CT template), shape coefficients 0"}
    held_out = None if setup.translator is None else setup.translator.metadata["pa"].get("held_out_levels")
    doc.update(summarise(variants, len(setup.templates), held_out))
    doc["variants"] = variants
    out = pathlib.Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1, default=float))
    plot_pose_errors(variants, list(setup.templates), out.with_suffix(".fig13.png"))
    _print_summary(doc)
    print(f"wrote {out}, {out.with_suffix('.fig13.png')}")
    return 0
