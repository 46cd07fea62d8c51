# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""ROS 2 nodes of xdrr_ros: thin wrappers around the core; every message <-> core conversion lives in
:mod:`xdrr_ros.nodes.conversions`, shared QoS profiles in :mod:`xdrr_ros.nodes.qos`."""
