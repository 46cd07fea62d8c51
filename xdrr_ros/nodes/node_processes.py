# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Nodes as child processes of this interpreter (``xdrr session --processes``, ``xdrr bench load``).

Each child runs ``python -m xdrr_ros.nodes.<module> --ros-args -p name:=value ...`` with this interpreter,
the same ``xdrr_ros`` (its checkout first on ``PYTHONPATH``) and its own ros-wheels bootstrap (the marker
that the parent's bootstrap left is removed, see the platform notes); stdout and stderr go to a log file.
"""
from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys


def child_env() -> dict:
    """This environment for a child node: the bootstrap marker removed, this checkout first on PYTHONPATH."""
    env = dict(os.environ)
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)  # the child bootstraps its own library paths
    root = str(pathlib.Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH", "")) if p)
    return env


def start_node(module: str, params, log_path) -> subprocess.Popen:
    """Start ``xdrr_ros.nodes.<module>`` with ``params`` ("name:=value" strings), output to ``log_path``."""
    args = sum((["-p", p] for p in params), [])
    with open(log_path, "w") as log:
        return subprocess.Popen([sys.executable, "-m", f"xdrr_ros.nodes.{module}", "--ros-args", *args],
                                env=child_env(), stdout=log, stderr=subprocess.STDOUT)


def stop_nodes(procs, timeout: float = 15.0):
    """SIGINT every process (a clean shutdown), then wait; kill what is still running after ``timeout``."""
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in procs:
        try:
            p.wait(timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
