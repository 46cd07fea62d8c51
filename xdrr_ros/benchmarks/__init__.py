# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Benchmarks behind `xdrr bench ...` (performance numbers come from here, never from tests)."""
