# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Geometry core: projection models, pose parametrisations, vertebra frames, units. No ROS imports."""
