#!/usr/bin/env python3
# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Thin wrapper: same as ``xdrr bench register [--json OUT] ...``."""
import argparse
import sys

from xdrr_ros.benchmarks import register


def main(argv=None):
    parser = argparse.ArgumentParser(prog="bench_register.py", description=register.__doc__.splitlines()[0])
    register.add_arguments(parser)
    return register.run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
