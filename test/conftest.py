# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Shared test set-up.

DDS isolation: before anything imports rclpy, discovery is limited to this host and the run gets its own
ROS_DOMAIN_ID derived from the pid, so parallel test runs (and a live ROS system) do not cross-talk.
"""
from __future__ import annotations

import os
import sys

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)
os.environ.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; conflicts with the range above
# Domain ids 1..100 are valid for every RMW's port mapping; 0 (the default) is left to live systems.
os.environ["ROS_DOMAIN_ID"] = str(1 + os.getpid() % 100)
# get_package_share_directory() of the wheels / our package needs the venv prefix on AMENT_PREFIX_PATH.
if os.path.isdir(os.path.join(sys.prefix, "share", "ament_index")) and \
        sys.prefix not in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
    os.environ["AMENT_PREFIX_PATH"] = os.pathsep.join(
        p for p in (sys.prefix, os.environ.get("AMENT_PREFIX_PATH", "")) if p)

import numpy as np  # noqa: E402
import pytest  # noqa: E402


def child_env(extra=None):
    """Environment for a child Python of this venv: drop the ros-wheels bootstrap marker and the library
    paths it added, so the child's own interpreter bootstraps itself (see platform notes)."""
    env = dict(os.environ)
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    kept = [p for p in env.get("LD_LIBRARY_PATH", "").split(os.pathsep)
            if p and p != os.path.join(sys.prefix, "lib")
            and not (os.path.basename(p).startswith("ros_") and p.endswith(".libs"))]
    if kept:
        env["LD_LIBRARY_PATH"] = os.pathsep.join(kept)
    else:
        env.pop("LD_LIBRARY_PATH", None)
    env["PATH"] = os.pathsep.join([os.path.join(sys.prefix, "bin"), env.get("PATH", "")])
    env["PYTHONUNBUFFERED"] = "1"
    env.update(extra or {})
    return env


# Landmarks in the vertebra's local frame (mm): X anterior, Y left, Z cranial; order LP, RP, SEP, IEP.
LANDMARKS_LOCAL_MM = np.array([[-20.0, 12.0, 0.0], [-20.0, -12.0, 0.0], [0.0, 0.0, 10.0], [0.0, 0.0, -10.0]])


def rz_pose_mm(translation_mm, rz_deg, scale=1.0):
    """4x4 pose: rotation about z by rz_deg, uniform scale, translation in mm."""
    c, s = np.cos(np.deg2rad(rz_deg)), np.sin(np.deg2rad(rz_deg))
    t = np.eye(4)
    t[:3, :3] = scale * np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    t[:3, 3] = translation_mm
    return t


# Two vertebrae with known answers (listed caudal first on purpose: writers and readers sort cranial -> caudal).
KNOWN_VERTEBRAE = {
    # T9: 90 deg about z, scale 1.1, at (10, -20, 300) mm
    "T9": dict(pose=rz_pose_mm([10.0, -20.0, 300.0], 90.0, 1.1), coeffs=[0.5, -0.25]),
    # T8: identity rotation at (12, -18, 330) mm
    "T8": dict(pose=rz_pose_mm([12.0, -18.0, 330.0], 0.0), coeffs=[]),
}


@pytest.fixture
def vertebra_json(tmp_path):
    """A small vertebra JSON file (T9, T8 in frame xray_world) -> its path."""
    from xdrr_ros.anatomy.vertebra_io import dump_vertebrae, vertebra_record

    records = [vertebra_record(label, v["pose"], LANDMARKS_LOCAL_MM, v["coeffs"])
               for label, v in KNOWN_VERTEBRAE.items()]
    path = tmp_path / "initial.json"
    dump_vertebrae(records, path, frame_id="xray_world")
    return path


@pytest.fixture
def rclpy_context():
    """A fresh rclpy context, shut down after the test."""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx)
    try:
        yield ctx
    finally:
        ctx.try_shutdown()
