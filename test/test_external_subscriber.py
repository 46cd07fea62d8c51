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

import numpy as np
import pytest
import rclpy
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


def test_registration_node_to_plain_results_subscriber(tmp_path, rclpy_context):
    """registration_node as its own process (python -m, this checkout), patches and models published from
    this process, the poses / registrations (/tf when tf2_msgs is installed) received by a third, plain
    process."""
    from node_case import small_case
    from rclpy.executors import SingleThreadedExecutor
    from test_registration_node import SIZE, patch_array_msg
    from xdrr_msgs.msg import DrrPatchArray, VertebraModelArray

    from xdrr_ros.nodes.conversions import make_header, vertebrae_to_array_msg
    from xdrr_ros.nodes.qos import latched_qos, result_qos
    from xdrr_ros.phantom.ground_truth import ground_truth_patches

    truth, initial, views = small_case()
    gt = ground_truth_patches({"T9": truth["T9"]}, views, size=SIZE)
    env = child_env()
    root = HERE.parent
    log_path = tmp_path / "reg.log"
    with open(log_path, "w") as log:
        reg = subprocess.Popen([sys.executable, "-m", "xdrr_ros.nodes.registration_node", "--ros-args",
                                "-p", "mesh_source:=phantom_ct", "-p", "restarts:=0"], cwd=root, env=env,
                               stdout=log, stderr=subprocess.STDOUT)
    listener = subprocess.Popen([sys.executable, str(HERE / "external_results_listener.py"), "60"], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    node = rclpy.create_node("external_test_source", context=rclpy_context)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    try:
        models = node.create_publisher(VertebraModelArray, "xdrr/initial_models", latched_qos())
        patches = node.create_publisher(DrrPatchArray, "xdrr/drr_patches", result_qos())
        models.publish(vertebrae_to_array_msg([initial["T9"]], make_header("xray_world")))
        deadline = time.monotonic() + 60.0
        k = 0
        while listener.poll() is None and time.monotonic() < deadline:
            if patches.get_subscription_count() and k * 3.0 < time.monotonic() - deadline + 60.0:
                patches.publish(patch_array_msg(gt, 1.0 + k, levels=("T9",)))
                k += 1
            ex.spin_once(timeout_sec=0.1)
        out, err = listener.communicate(timeout=5)
    finally:
        if listener.poll() is None:
            listener.kill()
        rc = _stop(reg)
        ex.shutdown()
        node.destroy_node()
    assert listener.returncode == 0, f"{out}\n{err}\n{log_path.read_text()}"
    got = json.loads(out.strip().splitlines()[-1])
    assert rc == 0, log_path.read_text()
    assert got["frame_id"] == "xray_world" and got["labels"] == ["T9"] and got["status"][0] in (0, 1)
    assert np.linalg.norm(np.array(got["positions"][0]) - truth["T9"].pose[:3, 3] / 1000.0) < 1e-3
    assert np.linalg.norm(got["orientations"][0]) == pytest.approx(1.0)
    if "tf_children" in got:
        assert got["tf_children"] == ["vertebra_T9"] and got["tf_parents"] == ["xray_world"]
