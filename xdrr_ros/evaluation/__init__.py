# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The paper's experiments. No ROS.

``cases`` (ground-truth cases), ``errors`` (landmark RMS, seeded starts), one module per experiment
(``separation``: Table II) with its command-line module (``separation_cli``), ``plots``, ``synthetic``
(primitive vertebrae for tests and development).
"""
