# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Foxglove's JavaScript readers (npm ``@mcap/core`` + ``@foxglove/rosmsg2-serialization``, run with node)
decode every message of a recorded bag. Skipped when node / npm or the npm registry is not available."""
from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess

import pytest
from rclpy.serialization import serialize_message
from test_mcap import pose_array
from xdrr_msgs.msg import DrrPatchArray

from xdrr_ros.nodes.conversions import make_header
from xdrr_ros.nodes.mcap_bag import BagWriter
from xdrr_ros.nodes.qos import result_qos

JS = pathlib.Path(__file__).resolve().parent / "js"


@pytest.fixture(scope="module")
def js_reader():
    if not (shutil.which("node") and shutil.which("npm")):
        pytest.skip("node / npm not installed")
    from xdrr_ros import cache_dir

    d = pathlib.Path(cache_dir()) / "npm_mcap_check"
    d.mkdir(parents=True, exist_ok=True)
    for name in ("package.json", "read_mcap.mjs"):
        shutil.copy(JS / name, d / name)
    if not (d / "node_modules" / "@mcap" / "core").exists():
        res = subprocess.run(["npm", "install", "--no-audit", "--no-fund"], cwd=d, capture_output=True, text=True,
                             timeout=240, env=dict(os.environ))
        if res.returncode != 0:
            pytest.skip(f"npm install failed (offline?): {res.stderr[-500:]}")
    return d


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_foxglove_js_decodes_every_message(tmp_path, js_reader, compression):
    w = BagWriter(tmp_path / "b", compression=compression)
    w.add_topic("/xdrr/vertebra_poses", "geometry_msgs/msg/PoseArray", [result_qos()])
    w.add_topic("/xdrr/drr_patches", "xdrr_msgs/msg/DrrPatchArray", [result_qos()])
    for i in range(20):
        w.write("/xdrr/vertebra_poses", serialize_message(pose_array(i)), 10 ** 9 + i)
    w.write("/xdrr/drr_patches", serialize_message(DrrPatchArray(header=make_header("xray_world", 3.0))), 10 ** 9)
    w.close()
    res = subprocess.run(["node", str(js_reader / "read_mcap.mjs"), str(w.path)], cwd=js_reader,
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    got = json.loads(res.stdout.strip().splitlines()[-1])
    assert got["profile"] == "ros2" and not got["errors"]
    assert got["messages"] == got["decoded"] == 21
    assert got["first"]["/xdrr/vertebra_poses"] == {"frame_id": "xray_world", "stamp_sec": 0, "length": 1}
    assert got["first"]["/xdrr/drr_patches"]["stamp_sec"] == 3
