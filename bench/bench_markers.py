#!/usr/bin/env python3
# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Same as ``xdrr bench markers [--json OUT] [--faces N] [--repeats N]``."""
import sys

from xdrr_ros.benchmarks import main_of
from xdrr_ros.nodes import marker_bench

if __name__ == "__main__":
    sys.exit(main_of(marker_bench))
