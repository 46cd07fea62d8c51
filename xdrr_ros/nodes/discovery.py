# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Where the nodes look for peers unless the deployer says otherwise: this machine only.

ROS 2 Jazzy's default automatic discovery range is the subnet (multicast announcements leave the machine).
:func:`init` sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` before ``rclpy.init`` when the user has set
neither it nor the deprecated ``ROS_LOCALHOST_ONLY``, so a deployer widens it (``SUBNET``), narrows it
(``OFF``) or adds peers on other machines (``ROS_STATIC_PEERS``, which Jazzy honours with ``LOCALHOST``) through
the standard variables; no QoS, transport or discovery XML is imposed (a user's
``FASTRTPS_DEFAULT_PROFILES_FILE`` and SROS2 apply unchanged). See docs/security.md for what this protects.
"""
from __future__ import annotations

import os

RANGE_VARIABLE = "ROS_AUTOMATIC_DISCOVERY_RANGE"
DEPRECATED_VARIABLE = "ROS_LOCALHOST_ONLY"
DEFAULT_RANGE = "LOCALHOST"


def localhost_by_default(environ=None) -> str:
    """Set ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` in ``environ`` (default ``os.environ``) unless the user
    chose a range (that variable or ``ROS_LOCALHOST_ONLY`` is set, even empty). Returns the range now set
    ('' when only ``ROS_LOCALHOST_ONLY`` decides)."""
    env = os.environ if environ is None else environ
    if RANGE_VARIABLE not in env and DEPRECATED_VARIABLE not in env:
        env[RANGE_VARIABLE] = DEFAULT_RANGE
    return env.get(RANGE_VARIABLE, "")


def init(args=None, **kwargs):
    """``rclpy.init`` with discovery limited to this machine by default (:func:`localhost_by_default`)."""
    import rclpy

    localhost_by_default()
    return rclpy.init(args=args, **kwargs)
