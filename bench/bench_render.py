#!/usr/bin/env python3
# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Thin wrapper: same as ``xdrr bench render [--json OUT] ...``."""
import argparse
import sys

from xdrr_ros.benchmarks import render


def main(argv=None):
    parser = argparse.ArgumentParser(prog="bench_render.py", description=render.__doc__.splitlines()[0])
    render.add_arguments(parser)
    return render.run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
