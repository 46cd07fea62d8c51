# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""MCAP recording and replay: bags written by the recorder are read back by independent readers (rosbags
AnyReader, which recomputes and checks the type hashes, and mcap + the rosbag2 metadata); a recorder
stopped by SIGINT or SIGTERM mid-run leaves a finalised bag holding exactly the messages it received
(counted, a contiguous prefix of what was published); replay keeps the recorded QoS, timing (rate, start
offset) and publishes /clock."""
from __future__ import annotations

import pathlib
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from conftest import child_env
from geometry_msgs.msg import Pose, PoseArray
from node_case import spin_until
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from xdrr_msgs.msg import VertebraModelArray

from xdrr_ros.nodes.mcap_bag import BagWriter, full_definition
from xdrr_ros.nodes.mcap_intact import BagError
from xdrr_ros.nodes.mcap_replay import McapReplay
from xdrr_ros.nodes.qos import latched_qos, result_qos

ROOT = pathlib.Path(__file__).resolve().parents[1]
rosbags = pytest.importorskip("rosbags")


def read_with_rosbags(folder):
    """[(topic, msgtype, log time ns, message)] through rosbags' AnyReader (checks type hashes)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out = []
    with AnyReader([pathlib.Path(folder)], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        for c, t, raw in r.messages():
            out.append((c.topic, c.msgtype, t, r.deserialize(raw, c.msgtype)))
    return out


def pose_array(i):
    msg = PoseArray()
    msg.header.stamp.sec = i
    msg.header.frame_id = "xray_world"
    msg.poses = [Pose()]
    msg.poses[0].position.x = float(i)
    return msg


def test_schema_has_every_dependency_once():
    text = full_definition("xdrr_msgs/msg/VertebraRegistrationArray")
    deps = re.findall(r"^MSG: (\S+)$", text, flags=re.M)
    assert len(deps) == len(set(deps))
    for d in ("xdrr_msgs/VertebraRegistration", "xdrr_msgs/VertebraModel", "std_msgs/Header",
              "builtin_interfaces/Time", "geometry_msgs/Pose", "shape_msgs/Mesh", "shape_msgs/MeshTriangle"):
        assert d in deps, d
    assert all(line == "=" * 80 for line in re.findall(r"^=+$", text, flags=re.M))


def test_bag_reads_back_with_rosbags_and_mcap(tmp_path):
    from mcap.reader import make_reader

    w = BagWriter(tmp_path / "b")
    w.add_topic("/xdrr/vertebra_poses", "geometry_msgs/msg/PoseArray", [result_qos()])
    w.add_topic("/xdrr/initial_models", "xdrr_msgs/msg/VertebraModelArray", [latched_qos()])
    for i in range(5):
        w.write("/xdrr/vertebra_poses", serialize_message(pose_array(i)), 1_000_000_000 + i * 100_000_000)
    w.write("/xdrr/initial_models", serialize_message(VertebraModelArray()), 1_000_000_000)
    w.close()
    got = read_with_rosbags(tmp_path / "b")
    assert [m.header.stamp.sec for t, _, _, m in got if t == "/xdrr/vertebra_poses"] == list(range(5))
    with open(w.path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
    assert summary.statistics.message_count == 6
    ch = {c.topic: c for c in summary.channels.values()}
    assert ch["/xdrr/initial_models"].message_encoding == "cdr"
    assert ch["/xdrr/initial_models"].metadata["topic_type_hash"].startswith("RIHS01_")
    assert yaml.safe_load(ch["/xdrr/initial_models"].metadata["offered_qos_profiles"])[0]["durability"] == \
        "transient_local"
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    meta = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap" and meta["message_count"] == 6
    assert meta["duration"]["nanoseconds"] == 400_000_000


def start_recorder(out, topic, *params):
    """``mcap_recorder`` as its own process recording ``topic`` into the bag folder ``out``."""
    args = sum((["-p", p] for p in [f"output:={out}", f"topics:=[{topic}]", "discovery_period:=0.1", *params]), [])
    return subprocess.Popen([sys.executable, "-m", "xdrr_ros.nodes.mcap_recorder", "--ros-args", *args], cwd=ROOT,
                            env=child_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def wait_subscribed(pub, timeout=20.0):
    """Until the recorder's subscription matches ``pub``."""
    deadline = time.monotonic() + timeout
    while not pub.get_subscription_count() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert pub.get_subscription_count(), "the recorder never subscribed"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_recorder_signal_leaves_every_received_message(tmp_path, rclpy_context, sig):
    out = tmp_path / "rec"
    proc = start_recorder(out, "/sig_test")
    import rclpy

    node = rclpy.create_node("sig_source", context=rclpy_context)
    pub = node.create_publisher(PoseArray, "/sig_test", result_qos())
    try:
        wait_subscribed(pub)
        sent = 0
        for i in range(60):                        # 30 before the signal, 30 after (mid-run)
            pub.publish(pose_array(i))
            sent += 1
            time.sleep(0.01)
            if i == 29:
                assert pub.wait_for_all_acked(Duration(seconds=5))   # the recorder's reader holds all 30
                proc.send_signal(sig)
        stdout, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_node()
    assert proc.returncode == 0, stdout
    n = int(re.search(r"recorded (\d+) messages", stdout).group(1))
    got = read_with_rosbags(out)
    stamps = [m.header.stamp.sec for _, _, _, m in got]
    assert len(got) == n and stamps == list(range(n))   # every received message, in order, nothing lost
    assert n >= 30, f"only {n} of the 30 messages published before the signal"
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    with open(out / "rec_0.mcap", "rb") as f:
        from mcap.reader import make_reader

        statistics = make_reader(f).get_summary().statistics
    assert meta["message_count"] == statistics.message_count == n   # counted the same everywhere


@pytest.fixture
def timed_bag(tmp_path):
    """10 PoseArrays 100 ms apart (reliable) + one latched model array at the start."""
    w = BagWriter(tmp_path / "timed", compression="none")
    w.add_topic("/replay/poses", "geometry_msgs/msg/PoseArray", [result_qos()])
    w.add_topic("/replay/models", "xdrr_msgs/msg/VertebraModelArray", [latched_qos()])
    t0 = 5_000_000_000
    w.write("/replay/models", serialize_message(VertebraModelArray()), t0)
    for i in range(10):
        w.write("/replay/poses", serialize_message(pose_array(i)), t0 + i * 100_000_000)
    w.close()
    return tmp_path / "timed"


@pytest.mark.parametrize("rate,offset,expected", [(1.0, 0.0, 10), (2.0, 0.45, 5)])
def test_replay_timing_qos_and_clock(rclpy_context, timed_bag, rate, offset, expected):
    import rclpy

    sink = rclpy.create_node("replay_sink", context=rclpy_context)
    arrivals, clocks, models = [], [], []
    sink.create_subscription(PoseArray, "/replay/poses", lambda m: arrivals.append((time.monotonic(), m)),
                             result_qos())
    sink.create_subscription(Clock, "/clock", lambda m: clocks.append(m.clock.sec + m.clock.nanosec * 1e-9), 10)
    replay = McapReplay(context=rclpy_context, parameter_overrides=[
        Parameter("bag", value=str(timed_bag)), Parameter("rate", value=rate),
        Parameter("start_offset", value=offset), Parameter("delay", value=1.0)])
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(sink)
    ex.add_node(replay)
    try:
        assert spin_until(ex, lambda: replay.finished.is_set() and len(arrivals) >= expected, 20.0)
        spin_until(ex, lambda: False, 0.2)
        if offset == 0.0:  # (with an offset the model array, at the bag's start, is skipped)
            # a late, latched subscriber still gets the model array: its recorded transient-local QoS was kept
            sink.create_subscription(VertebraModelArray, "/replay/models", models.append, latched_qos())
            assert spin_until(ex, lambda: models, 5.0)
    finally:
        replay.close()
        ex.shutdown()
        replay.destroy_node()
        sink.destroy_node()
    assert [m.header.stamp.sec for _, m in arrivals] == list(range(10 - expected, 10))
    gaps = np.diff([t for t, _ in arrivals])
    assert abs(np.median(gaps) - 0.1 / rate) < 0.3 * 0.1 / rate, gaps
    assert clocks and 5.0 <= min(clocks) and max(clocks) <= 5.9 + 1e-6
    # the replay's publication times (log time -> steady time), each before the message's arrival
    sent = [replay.sent_at[("/replay/poses", 5_000_000_000 + i * 100_000_000)] for i in range(10 - expected, 10)]
    assert all(s <= t for s, (t, _) in zip(sent, arrivals)) and abs(np.median(np.diff(sent)) - 0.1 / rate) < 0.03


def play_to_end(context, sink, replay, done, timeout=20.0):
    """Spin ``sink`` and ``replay`` until the replay has finished and ``done()`` (asserted within ``timeout``
    s), then 0.3 s more for the last deliveries; both nodes are destroyed after."""
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(sink)
    ex.add_node(replay)
    try:
        assert spin_until(ex, lambda: replay.finished.is_set() and done(), timeout)
        spin_until(ex, lambda: False, 0.3)
    finally:
        replay.close()
        ex.shutdown()
        replay.destroy_node()
        sink.destroy_node()


def _old_definition(type_name, dropped_field):
    """``type_name``'s schema as an older release would have recorded it: one field line fewer, no comments."""
    lines = [line.split("#", 1)[0].rstrip() for line in full_definition(type_name).splitlines()]
    assert any(line.split()[1:2] == [dropped_field] for line in lines if line.strip())
    return "\n".join(line for line in lines if line.split()[1:2] != [dropped_field]).encode()


def test_replay_skips_topics_it_cannot_decode(rclpy_context, tmp_path):
    """A recording made with an older DrrPatch (before its ``xray_patch`` field) or with a type not installed
    here: those topics are skipped with their reason (type hash, or the schema where no hash was recorded),
    nothing is published on them, and the rest plays; same fields with other comments still play."""
    import rclpy
    from xdrr_msgs.msg import DrrPatchArray

    patches, models = "xdrr_msgs/msg/DrrPatchArray", "xdrr_msgs/msg/VertebraModelArray"
    w = BagWriter(tmp_path / "old", compression="none")
    w.add_topic("/replay/poses", "geometry_msgs/msg/PoseArray", [result_qos()])
    w.add_recorded_topic("/old/patches", patches, _old_definition(patches, "xray_patch"),
                         {"topic_type_hash": "RIHS01_" + "0" * 64})
    w.add_recorded_topic("/old/patches_no_hash", patches, _old_definition(patches, "xray_patch"), {})
    bare = "\n".join(line.split("#", 1)[0] for line in full_definition(models).splitlines())
    w.add_recorded_topic("/models_no_hash", models, bare.encode(), {})
    w.add_recorded_topic("/unknown", "nonexistent_msgs/msg/Thing", b"int32 x\n", {})
    t0 = 5_000_000_000
    for i in range(3):
        w.write("/replay/poses", serialize_message(pose_array(i)), t0 + i * 100_000_000)
        for topic in ("/old/patches", "/old/patches_no_hash"):
            w.write(topic, serialize_message(DrrPatchArray()), t0 + i * 100_000_000)
    w.write("/models_no_hash", serialize_message(VertebraModelArray()), t0)
    w.write("/unknown", b"\0\1\0\0\0\0\0\0", t0)
    w.close()

    sink = rclpy.create_node("replay_sink", context=rclpy_context)
    got = {"poses": [], "models": [], "patches": []}
    sink.create_subscription(PoseArray, "/replay/poses", got["poses"].append, result_qos())
    sink.create_subscription(VertebraModelArray, "/models_no_hash", got["models"].append, result_qos())
    for topic in ("/old/patches", "/old/patches_no_hash"):
        sink.create_subscription(DrrPatchArray, topic, got["patches"].append, result_qos())
    replay = McapReplay(context=rclpy_context, parameter_overrides=[
        Parameter("bag", value=str(tmp_path / "old")), Parameter("delay", value=1.0), Parameter("clock", value=False)])
    play_to_end(rclpy_context, sink, replay, lambda: len(got["poses"]) == 3 and got["models"])
    assert set(replay.skipped) == {"/old/patches", "/old/patches_no_hash", "/unknown"}
    assert "type hash RIHS01_000" in replay.skipped["/old/patches"]
    assert "schema differs" in replay.skipped["/old/patches_no_hash"]
    assert "not installed" in replay.skipped["/unknown"]
    assert got["patches"] == [] and replay.published == 4


def test_replay_with_no_decodable_topic_is_a_bag_error(rclpy_context, tmp_path):
    patches = "xdrr_msgs/msg/DrrPatchArray"
    w = BagWriter(tmp_path / "old", compression="none")
    w.add_recorded_topic("/old/patches", patches, _old_definition(patches, "xray_patch"),
                         {"topic_type_hash": "RIHS01_" + "0" * 64})
    w.write("/old/patches", b"\0\1\0\0\0\0\0\0", 5_000_000_000)
    w.close()
    with pytest.raises(BagError, match="no topic can be replayed here.*/old/patches: recorded with another"):
        McapReplay(context=rclpy_context, parameter_overrides=[Parameter("bag", value=str(tmp_path / "old"))])


def test_bundled_bag_replayed_and_rerecorded_across_processes(tmp_path):
    """``xdrr replay bags/phantom_seed7`` in one process, ``xdrr record`` in another: every message of the
    bundled bag is re-recorded with its type, and the copy reads back like the original."""
    out = tmp_path / "copy"
    env = child_env()
    rec = subprocess.Popen([sys.executable, "-m", "xdrr_ros.cli", "record", "--output", str(out)], cwd=ROOT, env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        rep = subprocess.run([sys.executable, "-m", "xdrr_ros.cli", "replay", "bags/phantom_seed7", "--rate", "4",
                              "--no-clock"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=60)
        assert rep.returncode == 0, rep.stderr
        time.sleep(1.0)
        rec.send_signal(signal.SIGINT)
        stdout, _ = rec.communicate(timeout=20)
    finally:
        if rec.poll() is None:
            rec.kill()
    assert rec.returncode == 0, stdout
    original = read_with_rosbags(ROOT / "bags" / "phantom_seed7")
    # (the recorder also records the graph's own topics and its own health on /diagnostics)
    copy = [m for m in read_with_rosbags(out) if not m[0].startswith(("/rosout", "/parameter_events", "/diagnostics"))]
    assert sorted((t, ty) for t, ty, _, _ in copy) == sorted((t, ty) for t, ty, _, _ in original)
    images = [m for t, _, _, m in copy if t == "/xray/pa/image"]
    assert images[0].encoding == "mono16" and images[0].width == 1024
