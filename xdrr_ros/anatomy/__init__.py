# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Anatomy core: vertebra labels, meshes, landmarks, two-layer meshes, shape and spine models. No ROS."""
