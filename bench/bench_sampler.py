#!/usr/bin/env python3
# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Same as ``xdrr bench sampler [--json OUT] ...``."""
import sys

from xdrr_ros.benchmarks import sampler, main_of

if __name__ == "__main__":
    sys.exit(main_of(sampler))
