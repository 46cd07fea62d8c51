#!/usr/bin/env python3
# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Same as ``xdrr bench hostile [--json OUT] [--gigabyte]``."""
import sys

from xdrr_ros.benchmarks import main_of
from xdrr_ros.nodes import hostile_bench

if __name__ == "__main__":
    sys.exit(main_of(hostile_bench))
