# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The ``xdrr`` command: ``xdrr simulate | evaluate ... | bench ... | demo | ...``.

Each subcommand lives in its own module exposing ``add_arguments(parser)`` and ``run(args) -> int``; this
file only maps command words to modules (imported lazily, so ``xdrr --help`` stays fast). Arguments are
checked as they are parsed (``xdrr_ros.cli_args``): a bad one ends the command with one line
``xdrr <cmd>: argument --x: why`` and status 2, before any work.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from .cli_args import Parser, run_command

# (command words) -> (module, one-line help)
COMMANDS = {
    ("simulate",): ("xdrr_ros.phantom.simulate_cli", "simulate a biplanar X-ray pair with ground truth"),
    ("bench", "render"): ("xdrr_ros.benchmarks.render", "benchmark the mesh DRR renderer + metric"),
    ("bench", "register"): ("xdrr_ros.benchmarks.register", "benchmark rigid / non-rigid registration"),
    ("bench", "sampler"): ("xdrr_ros.benchmarks.sampler", "CMA-ES ask/tell per population: pycma bounds vs BoxBounds"),
    ("bench", "replay"): ("xdrr_ros.nodes.replay_bench", "benchmark the MCAP replay's timing"),
    ("bench", "recorder-kill"): ("xdrr_ros.nodes.recorder_kill_bench", "what a recorder killed with SIGKILL loses"),
    ("bench", "two-hosts"): ("xdrr_ros.nodes.two_hosts", "benchmark the pipeline over two network namespaces"),
    ("bench", "load"): ("xdrr_ros.nodes.load_bench", "sustained X-ray pairs into the nodes: drops, latency, RSS"),
    ("bench", "phantom"): ("xdrr_ros.benchmarks.phantom", "benchmark X-ray simulation and mesh extraction"),
    ("bench", "translator"): ("xdrr_ros.benchmarks.translator", "benchmark the translator, high-pass on and off"),
    ("bench", "hostile"): ("xdrr_ros.nodes.hostile_bench", "peak memory while the nodes reject hostile input"),
    ("bench", "markers"): ("xdrr_ros.nodes.marker_bench", "building vertebra markers: decimated per frame vs once"),
    ("evaluate", "separation"): ("xdrr_ros.evaluation.separation_cli", "paper Table II: structure separation"),
    ("train", "translator"): ("xdrr_ros.translation.train_cli", "train one view's X-ray -> DRR translator"),
    ("evaluate", "translator"): ("xdrr_ros.evaluation.translator_quality", "paper Table I: translated vs GT DRR"),
    ("evaluate", "target"): ("xdrr_ros.evaluation.target_comparison", "paper Table III: X-ray vs translated target"),
    ("evaluate", "pipeline"): ("xdrr_ros.evaluation.pipeline_cli", "paper Tables IV-V: the full pipeline"),
    ("evaluate", "failures"): ("xdrr_ros.evaluation.failure_detection_cli",
                               "failure detection: calibrate the confidence, detection / false-alarm rates"),
    ("evaluate", "update"): ("xdrr_ros.evaluation.update", "intraoperative update: warm-started re-registration"),
    ("evaluate", "all"): ("xdrr_ros.evaluation.report", "every experiment, one Markdown report"),
    ("demo",): ("xdrr_ros.demo", "run the full pipeline on the bundled default case"),
    ("session",): ("xdrr_ros.nodes.session", "the main job through the ROS nodes: replay, translate, register, record"),
    ("record",): ("xdrr_ros.nodes.mcap_recorder", "record topics to a rosbag2-compatible MCAP bag"),
    ("bag", "phantom"): ("xdrr_ros.nodes.phantom_bag", "write a phantom session as a bag"),
    ("bag", "recover"): ("xdrr_ros.nodes.mcap_recover", "finalised bag from the intact chunks of a killed recording"),
    ("replay",): ("xdrr_ros.nodes.mcap_replay", "replay an MCAP bag with recorded QoS and timing, /clock"),
}


def _build_parser():
    parser = Parser(prog="xdrr", description=__doc__.splitlines()[0])
    groups = {(): parser.add_subparsers(dest="command", required=True)}
    for words, (module, help_text) in COMMANDS.items():
        for depth in range(1, len(words)):
            prefix = words[:depth]
            if prefix not in groups:
                sub = groups[prefix[:-1]].add_parser(prefix[-1], help=f"{prefix[-1]} subcommands")
                groups[prefix] = sub.add_subparsers(dest="_".join(prefix), required=True)
        leaf = groups[words[:-1]].add_parser(words[-1], help=help_text)
        leaf.set_defaults(_module=module)
    return parser


def main(argv=None):
    """Entry point of the ``xdrr`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = _build_parser()
    # Find the module for the words given, let it add its arguments, then parse for real.
    for words, (module, _) in sorted(COMMANDS.items(), key=lambda kv: -len(kv[0])):
        if tuple(argv[: len(words)]) == words:
            mod = importlib.import_module(module)
            leaf = parser
            for w in words:
                leaf = next(a for a in leaf._actions if isinstance(a, argparse._SubParsersAction)).choices[w]
            mod.add_arguments(leaf)
            args = parser.parse_args(argv)
            return run_command(mod, leaf, args)
    parser.parse_args(argv)  # prints usage / help and exits
    return 2


if __name__ == "__main__":
    sys.exit(main())
