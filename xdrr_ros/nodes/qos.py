# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""QoS profiles shared by the xdrr_ros nodes (one place, so publishers and subscribers always match).

- :func:`sensor_data_qos` for image / camera-info inputs: KEEP_LAST 5, BEST_EFFORT, VOLATILE (= rclpy's
  ``qos_profile_sensor_data``). A best-effort subscriber also accepts a reliable publisher.
- :func:`xray_qos` for the X-ray images and their camera infos (the translator's inputs): KEEP_LAST 2,
  RELIABLE, VOLATILE by default. An X-ray frame is large (a 1024x1024 float image is 4 MB, ~70 UDP fragments)
  and infrequent (one shot every few seconds, each a radiation dose): under BEST_EFFORT one lost fragment
  loses the sample and with it the whole biplanar pair, while retransmission costs little at this rate.
  A RELIABLE subscriber does not match a BEST_EFFORT publisher, so ``reliable=False`` (the translator's
  ``image_reliability`` parameter) accepts sensor-data publishers.
- :func:`result_qos` for results streamed per X-ray pair (patches, registrations, poses, markers, spine):
  KEEP_LAST 10, RELIABLE, VOLATILE.
- :func:`latched_qos` for state that late joiners must get (initial models, the last reconstruction):
  KEEP_LAST 1, RELIABLE, TRANSIENT_LOCAL. Subscribe with the same profile: a transient-local subscriber does
  not match a volatile publisher.
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

SENSOR_DATA_DEPTH = 5
XRAY_DEPTH = 2
RESULT_DEPTH = 10


def sensor_data_qos(depth: int = SENSOR_DATA_DEPTH) -> QoSProfile:
    """Sensor inputs (X-ray images, camera infos): KEEP_LAST depth, BEST_EFFORT, VOLATILE."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def xray_qos(reliable: bool = True, depth: int = XRAY_DEPTH) -> QoSProfile:
    """X-ray images and camera infos: KEEP_LAST depth, RELIABLE (or BEST_EFFORT), VOLATILE."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def result_qos(depth: int = RESULT_DEPTH) -> QoSProfile:
    """Results: KEEP_LAST depth, RELIABLE, VOLATILE."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def latched_qos(depth: int = 1) -> QoSProfile:
    """Latched state for late joiners: KEEP_LAST depth, RELIABLE, TRANSIENT_LOCAL."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def diagnostics_qos() -> QoSProfile:
    """``/diagnostics`` as ROS tools expect it: KEEP_LAST 10, RELIABLE, VOLATILE."""
    return result_qos(10)
