# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr evaluate all --seed S --out DIR [--full]``: every experiment, one Markdown report.

Runs Table I (translator quality), II (structure separation), III (target comparison), IV / V (the
pipeline) and the intraoperative update through their own commands (reduced trial counts by default, the
full counts with ``--full``), keeps each JSON and picture under ``DIR`` and writes ``DIR/report.md``: per
experiment the exact command (``OUT`` = that folder), its headline figures next to the paper's, links to the
pictures; at the top the command, its UTC start and end and the machine's CPU count.
"""
from __future__ import annotations

import datetime
import json
import os
import pathlib
import time

from .. import cli_args as check

# name -> (command words, reduced arguments, full arguments, headline JSON keys, the paper's figures)
EXPERIMENTS = {
    "table1": (("evaluate", "translator"), ["--variants", "1"], ["--variants", "3"],
               ("pa.heldout.ssim_mean", "pa.heldout.ncc_mean", "lat.heldout.ssim_mean", "lat.heldout.ncc_mean",
                "pa.heldout.middle_position_gain_v", "pa.train.middle_position_gain_v",
                "lat.heldout.middle_position_gain_v", "ms_per_patch",
                "ms_per_patch_batched"), "Table I: NCC 0.88-0.97, SSIM 0.70-0.93 per segment"),
    "table2": (("evaluate", "separation"), ["--trials", "3"], ["--trials", "20"],
               ("mean_rms_mm.isolated", "mean_rms_mm.superimposed", "mean_success_rate.superimposed"),
               "Table II: isolated 0.0-0.3 mm; superimposed NCC 1.5-5.3 mm"),
    "table3": (("evaluate", "target"), ["--trials", "3", "--variants", "1"], ["--trials", "10", "--variants", "2"],
               ("mean_rms_mm.xray", "mean_rms_mm.translated", "mean_rms_mm.combined", "success_rate.translated",
                "success_rate.combined", "ok_above_2mm.translated", "ok_above_2mm.combined"),
               "Table III, C7 / T8 / T12 / L4: real X-ray target SSD 9.5-10.4, NCC 9.3-10.5, NGI 3.5-9.6, "
               "NCC_GRAD 2.2-6.9, NMI 10.3-12.5 mm (a realism check of the phantom's radiograph); GAN DRR target "
               "NCC 0.8-1.4 (mean 1.1) mm"),
    "table4_5": (("evaluate", "pipeline"), ["--variants", "1"], ["--variants", "5"],
                 ("initial", "final", "cobb_error_deg", "avr_error_deg", "kyphosis_error_deg", "seconds_total",
                  "seconds_per_vertebra"),
                 "Table IV: 2.6 +- 2.2 -> 1.2 +- 0.9 mm, 74.7 % < 1.5 mm; Table V: Cobb 2.3, AVR 1.7, "
                 "kyphosis T1-T12 1.9 deg; ~3 s per vertebra (GPU)"),
    "update": (("evaluate", "update"), ["--updates", "1"], ["--updates", "3"],
               ("landmark_mean_mm", "seconds_per_update"), "(not in the paper)"),
}


def _fmt(value):
    """Short text of a JSON value (numbers to 3 significant digits, dicts one level deep)."""
    if isinstance(value, float):
        return f"{value:.3g}"
    if isinstance(value, dict):
        return ", ".join(f"{k} {_fmt(v)}" for k, v in value.items() if not isinstance(v, (dict, list)))
    return str(value)


def lookup(doc, key):
    """The value at a dotted ``key`` ("pa.heldout.ssim_mean") of a JSON document, None where missing."""
    for part in key.split("."):
        if not isinstance(doc, dict) or part not in doc:
            return None
        doc = doc[part]
    return doc


def section(name, command, doc, paper, pictures):
    """Markdown of one experiment."""
    _, _, _, keys, _ = EXPERIMENTS[name]
    lines = [f"## {name}", "", f"`{command}`", "", "| figure | ours | paper |", "|---|---|---|"]
    for i, k in enumerate(keys):
        lines.append(f"| {k} | {_fmt(lookup(doc, k)) if doc else 'failed'} | {paper if i == 0 else ''} |")
    lines += [""] + [f"![{p.name}]({p.name})" for p in pictures] + [""]
    return "\n".join(lines)


def add_arguments(parser):
    """Arguments of ``xdrr evaluate all``."""
    parser.add_argument("--seed", type=check.integer(0, 2 ** 32 - 1), default=0)
    parser.add_argument("--out", type=check.output_dir, required=True,
                        help="output directory (JSON, pictures, report.md)")
    parser.add_argument("--full", action="store_true", help="the full trial counts (slow)")
    parser.add_argument("--only", type=check.choice_list(tuple(EXPERIMENTS)), default="",
                        help="comma-separated experiments (default all: " + ",".join(EXPERIMENTS) + ")")


def run(args, runner=None):
    """Entry point of ``xdrr evaluate all`` (``runner(argv) -> int``: the ``xdrr`` main, replaceable in tests)."""
    from ..cli import main as runner_default

    runner = runner or runner_default
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    names = [n for n in (args.only.split(",") if args.only else EXPERIMENTS) if n]
    started = datetime.datetime.now(datetime.timezone.utc)
    parts = []
    for name in names:
        words, reduced, full, _, paper = EXPERIMENTS[name]
        path = out / f"{name}.json"
        argv = list(words) + (full if args.full else reduced) + ["--seed", str(args.seed), "--json", str(path)]
        t0 = time.perf_counter()
        rc = runner(argv)
        doc = json.loads(path.read_text()) if rc == 0 and path.exists() else None
        pictures = sorted(out.glob(f"{name}.*.png"))
        shown = [f"OUT/{path.name}" if a == str(path) else a for a in argv]
        parts.append(section(name, "xdrr " + " ".join(shown), doc, paper, pictures))
        parts.append(f"({time.perf_counter() - t0:.0f} s, exit status {rc})\n")
    command = f"xdrr evaluate all --seed {args.seed} --out OUT" + (" --full" if args.full else "") + (
        f" --only {args.only}" if args.only else "")
    finished = datetime.datetime.now(datetime.timezone.utc)
    head = [f"# xdrr_ros evaluation report (seed {args.seed}, {'full' if args.full else 'reduced'} counts)", "",
            f"Made by `{command}` from {started:%Y-%m-%d %H:%M} to {finished:%H:%M} UTC on a {os.cpu_count()}-CPU "
            "machine; OUT = this folder.", ""]
    (out / "report.md").write_text("\n".join(head + parts))
    print(f"wrote {out / 'report.md'}")
    return 0
