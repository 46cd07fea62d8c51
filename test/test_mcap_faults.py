# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Recorder and replay faults (docs/reliability.md, "Faults"): a recorder killed with SIGKILL loses at most
its open chunk (``max_chunk_duration``) and ``xdrr bag recover`` turns what it wrote into a finalised bag;
recovery of a file cut anywhere keeps exactly the messages of its complete chunks; an unwritable output
folder or a full disk is an ERROR (log + /diagnostics), never an exception out of the executor, and the
other nodes keep running; replay of a truncated or corrupted file plays the intact part and names the byte
offset where it stops, and a file that is no MCAP is a clear error (exit 1, no traceback)."""
from __future__ import annotations

import contextlib
import pathlib
import re
import signal
import subprocess
import sys
import time

import pytest
import yaml
from conftest import child_env
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Pose, PoseArray
from node_case import spin_until
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from test_mcap import play_to_end, pose_array, read_with_rosbags, start_recorder, wait_subscribed

from xdrr_ros.nodes.mcap_bag import BagWriter
from xdrr_ros.nodes.mcap_intact import BagError, IntactReader
from xdrr_ros.nodes.mcap_recorder import McapRecorder
from xdrr_ros.nodes.mcap_recover import recover
from xdrr_ros.nodes.mcap_replay import McapReplay
from xdrr_ros.nodes.qos import diagnostics_qos, result_qos

ROOT = pathlib.Path(__file__).resolve().parents[1]
PER_CHUNK = 10      # messages per chunk in the written bags (a flush every 10 messages)
CHUNKS = 6


def _cli(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "xdrr_ros.cli", *map(str, args)], cwd=ROOT, env=child_env(),
                          capture_output=True, text=True, timeout=timeout)


def _stamps(folder):
    return [m.header.stamp.sec for _, _, _, m in read_with_rosbags(folder)]


def _intact_count(path):
    return IntactReader(path).read_all() if path.exists() else 0


@pytest.fixture
def chunked_bag(tmp_path):
    """A finalised bag of 60 PoseArrays (stamps 0..59) in 6 chunks of 10 -> (mcap path, [chunk start offsets],
    [chunk end offsets])."""
    from mcap.reader import make_reader

    w = BagWriter(tmp_path / "src")
    w.add_topic("/faults/poses", "geometry_msgs/msg/PoseArray", [result_qos()])
    for i in range(PER_CHUNK * CHUNKS):
        w.write("/faults/poses", serialize_message(pose_array(i)), 10 ** 9 + i * 10 ** 7)
        if i % PER_CHUNK == PER_CHUNK - 1:
            w.flush()
    w.close()
    with open(w.path, "rb") as f:
        index = make_reader(f).get_summary().chunk_indexes
    assert len(index) == CHUNKS
    index = sorted(index, key=lambda c: c.chunk_start_offset)
    return w.path, [c.chunk_start_offset for c in index], [c.chunk_start_offset + c.chunk_length for c in index]


def test_recovery_keeps_exactly_the_complete_chunks(tmp_path, chunked_bag):
    path, _, ends = chunked_bag
    data = path.read_bytes()
    for k, cut in enumerate([ends[0] - 1, ends[2], ends[2] + 3, (ends[3] + ends[4]) // 2, len(data) - 1]):
        src = tmp_path / f"cut{k}"
        src.mkdir()
        (src / "cut_0.mcap").write_bytes(data[:cut])          # no metadata.yaml, no footer: a killed recording
        r = recover(src, tmp_path / f"rec{k}")
        complete = sum(e <= cut for e in ends)
        assert r["messages"] == PER_CHUNK * complete and r["stop"] is not None and r["stop"].truncated
        assert _stamps(tmp_path / f"rec{k}") == list(range(PER_CHUNK * complete))   # rosbags: finalised, valid
        meta = yaml.safe_load((tmp_path / f"rec{k}" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        assert meta["message_count"] == PER_CHUNK * complete
    whole = recover(path.parent, tmp_path / "whole")
    assert whole["messages"] == PER_CHUNK * CHUNKS and whole["stop"] is None


def test_recorder_sigkill_loses_at_most_the_open_chunk(tmp_path, rclpy_context):
    """SIGKILL mid-run: every message older than ``max_chunk_duration`` is on disk without any further
    traffic, and ``xdrr bag recover`` makes a finalised bag of a contiguous prefix of what was sent."""
    import rclpy

    out = tmp_path / "rec"
    proc = start_recorder(out, "/kill_test", "max_chunk_duration:=0.2")
    node = rclpy.create_node("kill_source", context=rclpy_context)
    pub = node.create_publisher(PoseArray, "/kill_test", result_qos())
    try:
        wait_subscribed(pub)
        for i in range(40):
            pub.publish(pose_array(i))
            time.sleep(0.005)
        assert pub.wait_for_all_acked(Duration(seconds=5))
        deadline = time.monotonic() + 10.0      # the open chunk is written within max_chunk_duration
        while _intact_count(out / "rec_0.mcap") < 40 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _intact_count(out / "rec_0.mcap") == 40, "the recorder kept its last messages in memory"
        for i in range(40, 60):
            pub.publish(pose_array(i))
        assert pub.wait_for_all_acked(Duration(seconds=5))
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_node()
    assert not (out / "metadata.yaml").exists()
    res = _cli("bag", "recover", out)
    assert res.returncode == 0, res.stdout + res.stderr
    n = int(re.search(r"recovered (\d+) messages", res.stdout).group(1))
    print(f"SIGKILL: sent 60, recovered {n}: {res.stdout.strip()}")
    assert 40 <= n <= 60 and _stamps(tmp_path / "rec_recovered") == list(range(n))


class SideChannel:
    """A talker and a listener in the recorder's executor: proof that the executor keeps serving."""

    def __init__(self, ctx):
        import rclpy

        self.node = rclpy.create_node("side_channel", context=ctx)
        self.heard, self.diagnostics = [], []
        self.pub = self.node.create_publisher(PoseArray, "/side", result_qos())
        self.node.create_subscription(PoseArray, "/side", self.heard.append, result_qos())
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, diagnostics_qos())

    def recorder_errors(self):
        return [s.message for a in self.diagnostics for s in a.status
                if s.name == "mcap_recorder" and s.level == DiagnosticStatus.ERROR]

    def still_serving(self, ex, stamp):
        self.pub.publish(pose_array(stamp))
        return spin_until(ex, lambda: any(m.header.stamp.sec == stamp for m in self.heard), 10.0)


def _recorder(ctx, output, **params):
    overrides = [Parameter("output", value=str(output)), Parameter("discovery_period", value=0.1)]
    return McapRecorder(context=ctx, parameter_overrides=overrides + [Parameter(k, value=v)
                                                                      for k, v in params.items()])


@contextlib.contextmanager
def _mounted(args, target):
    """``mount args target`` for the block (root only); skips the test where mounting is not allowed."""
    target.mkdir(exist_ok=True)
    if subprocess.run(["mount", *args, str(target)], capture_output=True).returncode != 0:
        pytest.skip(f"cannot mount {' '.join(args)} here (needs root)")
    try:
        yield target
    finally:
        subprocess.run(["umount", "-l", str(target)], capture_output=True)


@pytest.mark.parametrize("where", ["under a file", "read-only mount"])
def test_recorder_unwritable_output_is_an_error_not_a_crash(tmp_path, rclpy_context, where):
    if where == "under a file":      # (root ignores permissions: a file where a folder is expected)
        (tmp_path / "plain_file").write_text("x")
        ctx_manager, output = contextlib.nullcontext(), tmp_path / "plain_file" / "bag"
    else:
        ctx_manager, output = _mounted(["-t", "tmpfs", "-o", "ro,size=1m", "tmpfs"], tmp_path / "ro"), None
    with ctx_manager as mount:
        output = output or mount / "bag"
        side = SideChannel(rclpy_context)
        ex = SingleThreadedExecutor(context=rclpy_context)
        ex.add_node(side.node)
        rec = _recorder(rclpy_context, output)
        ex.add_node(rec)
        try:
            assert rec.failed and str(output) in rec.failed and rec.message_count == 0
            assert spin_until(ex, side.recorder_errors, 10.0), "no ERROR diagnostic from the recorder"
            assert side.still_serving(ex, 7)
            rec.close()
        finally:
            ex.shutdown()
            rec.destroy_node()
            side.node.destroy_node()


def heavy_pose_array(i, poses=1800):
    """~100 kB: a PoseArray stamped ``i`` with many poses."""
    msg = pose_array(i)
    msg.poses = [Pose() for _ in range(poses)]
    return msg


def test_recorder_disk_full_is_an_error_not_a_crash(tmp_path, rclpy_context):
    """A 2 MiB tmpfs fills after ~20 messages of 100 kB: an ERROR, the executor keeps serving, and the
    complete chunks written before the disk filled are recovered to another disk."""
    with _mounted(["-t", "tmpfs", "-o", "size=2m", "tmpfs"], tmp_path / "small") as small:
        side = SideChannel(rclpy_context)
        ex = SingleThreadedExecutor(context=rclpy_context)
        ex.add_node(side.node)
        rec = _recorder(rclpy_context, small / "bag", compression="none", chunk_size=65536, topics=["/fill_test"])
        ex.add_node(rec)
        pub = side.node.create_publisher(PoseArray, "/fill_test", result_qos())
        try:
            assert spin_until(ex, lambda: pub.get_subscription_count(), 10.0)
            for i in range(40):                         # 4 MB into 2 MiB
                pub.publish(heavy_pose_array(i))
                spin_until(ex, lambda: False, 0.05)
            assert spin_until(ex, side.recorder_errors, 10.0), "no ERROR diagnostic from the recorder"
            assert "No space left on device" in rec.failed
            assert side.still_serving(ex, 99)
            rec.close()
        finally:
            ex.shutdown()
            rec.destroy_node()
            side.node.destroy_node()
        r = recover(small / "bag", tmp_path / "recovered")
    print(f"disk full: {rec.message_count} of 40 written before the error, {r['messages']} recovered")
    assert 5 <= r["messages"] < 40 and r["stop"] is not None
    assert _stamps(tmp_path / "recovered") == list(range(r["messages"]))


def _damaged(tmp_path, chunked_bag, kind):
    """The chunked bag cut inside its 5th chunk, or with one byte flipped inside its 3rd (summary intact) ->
    (file, messages before the damage, byte offset where the damaged chunk starts)."""
    path, starts, ends = chunked_bag
    data = bytearray(path.read_bytes())
    bag = tmp_path / kind / "f.mcap"
    bag.parent.mkdir()
    if kind == "truncated":
        bag.write_bytes(bytes(data[:(starts[4] + ends[4]) // 2]))
        return bag, 40, starts[4]
    data[(starts[2] + ends[2]) // 2] ^= 0xFF
    bag.write_bytes(bytes(data))
    return bag, 20, starts[2]


@pytest.mark.parametrize("kind", ["truncated", "corrupted"])
def test_replay_plays_the_intact_part_and_names_the_offset(tmp_path, rclpy_context, chunked_bag, kind):
    import rclpy

    bag, before, offset = _damaged(tmp_path, chunked_bag, kind)
    sink = rclpy.create_node("damaged_sink", context=rclpy_context)
    got = []
    sink.create_subscription(PoseArray, "/faults/poses", got.append, result_qos(100))
    replay = McapReplay(context=rclpy_context, parameter_overrides=[     # 10 ms apart: no history overwritten
        Parameter("bag", value=str(bag)), Parameter("rate", value=1.0), Parameter("delay", value=1.0)])
    damage = replay.damage
    play_to_end(rclpy_context, sink, replay, lambda: len(got) >= before)
    assert damage is not None and damage.offset == offset
    assert [m.header.stamp.sec for m in got] == list(range(before)) and replay.published == before
    res = _cli("replay", bag, "--rate", "20", "--no-clock", "--delay", "0", "--wait-for-subscribers", "0")
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr
    assert f"unreadable from byte {offset} of {bag.stat().st_size}" in res.stderr
    assert f"replay finished: {before} messages published" in res.stderr


@pytest.mark.parametrize("kind", ["sound", "truncated"])
def test_reading_twice_gives_the_same_counts(tmp_path, chunked_bag, kind):
    path = chunked_bag[0] if kind == "sound" else _damaged(tmp_path, chunked_bag, kind)[0]
    reader = IntactReader(path)

    def counts():
        n = reader.read_all()
        return n, reader.chunks, reader.orphans, len(reader.schemas), len(reader.channels), reader.stop, reader.header

    first = counts()
    assert first[1] == (CHUNKS if kind == "sound" else 4) and counts() == first


def test_replay_of_a_file_that_is_no_mcap_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"this is not an MCAP file at all" * 4)
    reader = IntactReader(bad)
    assert reader.read_all() == 0 and str(reader.stop).startswith("unreadable from byte 0 of 124: InvalidMagic")
    with pytest.raises(BagError, match="not a readable MCAP file"):
        recover(bad, tmp_path / "nothing")
    assert not (tmp_path / "nothing").exists()
    res = _cli("replay", bad, "--delay", "0", "--wait-for-subscribers", "0")
    assert res.returncode == 1 and "Traceback" not in res.stderr, res.stderr
    assert "xdrr replay: error:" in res.stderr and "unreadable from byte 0" in res.stderr
    res = _cli("bag", "recover", bad)
    assert res.returncode == 1 and "unreadable from byte 0" in res.stderr and "Traceback" not in res.stderr
