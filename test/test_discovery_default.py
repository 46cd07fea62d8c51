# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The nodes' discovery default: LOCALHOST unless the user chose (xdrr_ros.nodes.discovery), and every ROS
entry point of the package initialises through it. Across namespaces: test/test_network_exposure.py."""
from __future__ import annotations

import pathlib
import re

from xdrr_ros.nodes.discovery import localhost_by_default

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_unset_becomes_localhost():
    env = {"ROS_STATIC_PEERS": "10.0.0.2"}
    assert localhost_by_default(env) == "LOCALHOST"
    assert env == {"ROS_STATIC_PEERS": "10.0.0.2", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


def test_the_users_choice_is_kept():
    for chosen in ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}, {"ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF"},
                   {"ROS_AUTOMATIC_DISCOVERY_RANGE": ""}):
        env = dict(chosen)
        localhost_by_default(env)
        assert env == chosen
    env = {"ROS_LOCALHOST_ONLY": "0"}  # the deprecated variable is a choice too (=1 overrides the range in rcl)
    assert localhost_by_default(env) == "" and env == {"ROS_LOCALHOST_ONLY": "0"}


def test_every_entry_point_initialises_through_the_default():
    bypass = [str(p.relative_to(ROOT)) for p in (ROOT / "xdrr_ros").rglob("*.py")
              if p.name != "discovery.py" and re.search(r"\brclpy\.init\(", p.read_text())]
    assert not bypass, f"rclpy.init without the localhost default: {bypass}"
