# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Benchmarks behind `xdrr bench ...` (performance numbers come from here, never from tests)."""
import json
import pathlib
import statistics
import time


def median_seconds(fn, repeats):
    """(median wall seconds of ``fn()``, every time) over ``repeats`` calls."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def write_json(path, doc):
    """Write ``doc`` as JSON to ``path`` (its folder made) and say so."""
    out = pathlib.Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1))
    print(f"wrote {out}")


def main_of(module, argv=None):
    """Run a benchmark module (``add_arguments`` + ``run``) as a script: what each ``bench/*.py`` does."""
    from ..cli_args import Parser, run_command

    parser = Parser(prog=module.__name__.rsplit(".", 1)[-1], description=module.__doc__.strip().splitlines()[0])
    module.add_arguments(parser)
    return run_command(module, parser, parser.parse_args(argv))
