# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""DRR rendering: the EGL two-layer mesh renderer (paper Eq. 2) and its float64 reference. No ROS."""
