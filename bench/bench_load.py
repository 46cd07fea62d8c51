#!/usr/bin/env python3
# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Same as ``xdrr bench load [--rate 5] [--seconds 60] [--json OUT] ...``."""
import sys

from xdrr_ros.benchmarks import main_of
from xdrr_ros.nodes import load_bench

if __name__ == "__main__":
    sys.exit(main_of(load_bench))
