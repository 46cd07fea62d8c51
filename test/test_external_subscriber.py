# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Across processes: the INSTALLED initial_models_node executable publishes, and a separate plain Python
process (test/external_listener.py: rclpy + xdrr_msgs only) receives the models."""
from __future__ import annotations

import json
import math
import pathlib
import shutil
import signal
import subprocess
import sys
import time

import pytest
from conftest import child_env

HERE = pathlib.Path(__file__).resolve().parent
S45 = math.sqrt(0.5)


def _node_executable():
    """The installed executable: lib/xdrr_ros/ of the package prefix (colcon, and the venv's links), else the
    venv's bin/, else PATH."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    candidates = []
    try:
        candidates.append(pathlib.Path(get_package_prefix("xdrr_ros")) / "lib" / "xdrr_ros" / "initial_models_node")
    except PackageNotFoundError:
        pass
    candidates.append(pathlib.Path(sys.prefix) / "bin" / "initial_models_node")
    for exe in candidates:
        if exe.exists():
            return str(exe)
    found = shutil.which("initial_models_node")
    if not found:
        pytest.fail("initial_models_node is not installed: run tools/setup_env.sh (or colcon build)")
    return found


def _stop(proc, timeout=10.0):
    """SIGINT (the node's clean shutdown path), then kill; returns the exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    return proc.returncode


def test_installed_node_to_plain_subscriber(vertebra_json, tmp_path):
    env = child_env()
    node_log = open(tmp_path / "node.log", "w+")
    node = subprocess.Popen([_node_executable(), "--ros-args", "-p", f"vertebra_file:={vertebra_json}"],
                            env=env, stdout=node_log, stderr=subprocess.STDOUT)
    listener = None
    try:
        listener = subprocess.run([sys.executable, str(HERE / "external_listener.py"), "30"], env=env,
                                  capture_output=True, text=True, timeout=60)
        assert listener.returncode == 0, f"listener failed:\n{listener.stdout}\n{listener.stderr}"
        got = json.loads(listener.stdout.strip().splitlines()[-1])
    finally:
        rc = _stop(node)
        node_log.seek(0)
        log = node_log.read()
        node_log.close()
    assert rc == 0, f"node exited with {rc} after SIGINT:\n{log}"
    assert "published 2 initial vertebra models" in log
    assert got["frame_id"] == "xray_world"
    assert got["labels"] == ["T8", "T9"]
    assert got["positions"][0] == pytest.approx([0.012, -0.018, 0.33])
    assert got["positions"][1] == pytest.approx([0.01, -0.02, 0.3])
    assert got["orientations"][1] == pytest.approx([0.0, 0.0, S45, S45])
    assert got["scales"] == pytest.approx([1.0, 1.1])
    assert got["landmarks"][1][0] == pytest.approx([-0.0032, -0.042, 0.3])


def test_node_survives_missing_file(tmp_path):
    """A missing file is an ERROR log, not a crash: the node keeps running until interrupted."""
    log_path = tmp_path / "node.log"
    with open(log_path, "w") as log:
        node = subprocess.Popen([_node_executable(), "--ros-args", "-p",
                                 f"vertebra_file:={tmp_path / 'no.json'}"],
                                env=child_env(), stdout=log, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and "not found" not in log_path.read_text() and node.poll() is None:
            time.sleep(0.1)
        assert "vertebra file not found" in log_path.read_text()
        time.sleep(0.5)
        assert node.poll() is None, "node exited on a missing file"
    finally:
        rc = _stop(node)
    assert rc == 0, log_path.read_text()
