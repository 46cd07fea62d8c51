#!/usr/bin/env python3
# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Thin wrapper: same as ``xdrr bench phantom [--json OUT] ...``."""
import argparse
import sys

from xdrr_ros.benchmarks import phantom


def main(argv=None):
    parser = argparse.ArgumentParser(prog="bench_phantom.py", description=phantom.__doc__.splitlines()[0])
    phantom.add_arguments(parser)
    return phantom.run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
