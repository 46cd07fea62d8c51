# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Experiments of the paper (Table II: structure separation) and their synthetic helpers. No ROS."""
