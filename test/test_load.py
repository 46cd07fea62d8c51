# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Sustained load through translator_node -> registration_node in-process: X-ray pairs at 20 Hz for 5 s
(100 pairs) while one stage is held busy (its first item waits on a gate), then released.

What is asserted, from the ``load`` statuses the nodes publish on ``/diagnostics``:
- the counters are exact at each stage: pairs seen = done + dropped (+ 0 in flight once idle), and what the
  translator did equals what the registration node saw;
- the bounds hold: no synchroniser queue above its bound, never more than one item waiting per stage, and
  the held stage processes exactly two items (the one it held and the NEWEST one that waited), never the
  backlog (a node that queued every item would process all of them: this fails then);
- pairs lost below the application (a KEEP_LAST 2 reader overrun) are counted from sequence gaps.
No timing is asserted (figures come from ``bench/bench_load.py``)."""
from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from node_case import small_case, spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, Image
from test_translator_node import tiny_weights  # noqa: F401 - the fixture
from xdrr_msgs.msg import VertebraModelArray, VertebraRegistrationArray

from xdrr_ros.nodes import registration_node as registration_module
from xdrr_ros.nodes.conversions import (array_to_image_msg, make_header, projection_to_camera_info,
                                        stamp_to_seconds, vertebrae_to_array_msg)
from xdrr_ros.nodes.frame_registrar import FrameRegistrar
from xdrr_ros.nodes.qos import diagnostics_qos, latched_qos, result_qos, xray_qos
from xdrr_ros.nodes.registration_node import RegistrationNode
from xdrr_ros.nodes.translator_node import INPUT_TOPICS, SYNC_QUEUE, TranslatorNode

RATE_HZ, SECONDS = 20.0, 5.0
PAIRS = int(RATE_HZ * SECONDS)
T0 = 1000.0          # stamp of the first pair; pairs are stamped 1 s apart (well outside the 0.05 s tolerance)


class Gate:
    """Holds every call while closed (open to begin with); ``held`` is set once a call was held."""

    def __init__(self):
        self.open, self.held = threading.Event(), threading.Event()
        self.open.set()

    def hold(self):
        if not self.open.is_set():
            self.held.set()
        assert self.open.wait(60)


class Source(Node):
    """Publishes X-ray pairs and the models; listens to the registrations and /diagnostics."""

    def __init__(self, context, views):
        super().__init__("load_source", context=context)
        self.pubs = {k: self.create_publisher(Image if k[1] == "image" else CameraInfo, t, xray_qos())
                     for k, t in INPUT_TOPICS.items()}
        self.models_pub = self.create_publisher(VertebraModelArray, "xdrr/initial_models", latched_qos())
        rng = np.random.default_rng(0)
        self.msgs = {}
        for name, view in views.items():
            self.msgs[(name, "image")] = array_to_image_msg(rng.random((view.height, view.width)).astype(np.float32))
            self.msgs[(name, "camera_info")] = projection_to_camera_info(view)
        self.regs, self.loads = [], {}
        self.create_subscription(VertebraRegistrationArray, "xdrr/registrations", self.regs.append, result_qos())
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, diagnostics_qos())

    def send(self, stamp):
        for key, msg in self.msgs.items():
            msg.header = make_header("xray_world", stamp)
            self.pubs[key].publish(msg)

    def _on_diag(self, msg):
        for s in msg.status:
            if s.name.endswith(": load"):
                self.loads.setdefault(s.name.split(":")[0], []).append({kv.key: kv.value for kv in s.values})

    def load(self, node):
        """The latest published load counters of ``node`` ({} before one), as ints where they are."""
        last = self.loads.get(node, [{}])[-1]
        return {k: int(v) if v.lstrip("-").isdigit() else v for k, v in last.items()}


@pytest.fixture
def pipeline(rclpy_context, tiny_weights, monkeypatch):  # noqa: F811 - the imported fixture
    """(translator, registration, source, executor, gates {'translation', 'registration'})."""
    truth, initial, views = small_case()
    gates = {"translation": Gate(), "registration": Gate()}

    class GatedFrameRegistrar(FrameRegistrar):
        def register_frame(self, jobs, job_overrides=None, auxiliary_targets=None, **overrides):
            gates["registration"].hold()
            return super().register_frame(jobs, job_overrides, auxiliary_targets, **overrides)

    monkeypatch.setattr(registration_module.FrameRegistrarFactory, "make",
                        staticmethod(lambda config, workers: GatedFrameRegistrar(config, workers)))
    translator = TranslatorNode(context=rclpy_context, parameter_overrides=[
        Parameter("weights_dir", value=str(tiny_weights)), Parameter("mesh_source", value="message")])
    translate = translator.translator.translate

    def gated_translate(*args, **kwargs):
        if args[1] == "pa":                                  # once per set
            gates["translation"].hold()
        return translate(*args, **kwargs)

    translator.translator.translate = gated_translate
    registration = RegistrationNode(context=rclpy_context, parameter_overrides=[
        Parameter("mesh_source", value="phantom_ct"), Parameter("restarts", value=0),
        Parameter("max_evaluations", value=20), Parameter("marker_faces", value=0)])
    source = Source(rclpy_context, views)
    ex = SingleThreadedExecutor(context=rclpy_context)
    for n in (translator, registration, source):
        ex.add_node(n)
    source.models_pub.publish(vertebrae_to_array_msg(initial.values(), make_header("xray_world"), include_mesh=True))
    assert spin_until(ex, lambda: translator.models is not None and registration.models is not None, 30.0)
    try:
        yield translator, registration, source, ex, gates
    finally:
        for g in gates.values():
            g.open.set()
        ex.shutdown()
        for n in (translator, registration):
            n.close()
            n.destroy_node()
        source.destroy_node()


def _send_at_rate(source, ex, first_stamp, pairs=PAIRS):
    """Publish ``pairs`` pairs RATE_HZ apart (stamps 1 s apart from ``first_stamp``), spinning meanwhile."""
    import time

    t0 = time.monotonic()
    for i in range(pairs):
        source.send(first_stamp + i)
        spin_until(ex, lambda: time.monotonic() >= t0 + (i + 1) / RATE_HZ, 5.0)


def _settle(ex, source, nodes):
    """Spin until every node is idle and its latest published load status holds its final counters."""
    assert spin_until(ex, lambda: all(n.idle() for n in nodes), 60.0)

    def settled():  # the counters now, not a snapshot: a sample still in flight may land after idle
        return all(n.idle() and source.loads.get(n.get_name(), [None])[-1]
                   == {k: str(v) for k, v in n.load_counts().items()} for n in nodes)

    assert spin_until(ex, settled, 20.0)
    return [source.load(n.get_name()) for n in nodes]


def _assert_exact(load):
    assert load["in_flight"] == 0, load
    assert load["pairs_seen"] == load["pairs_done"] + load["dropped_pairs"], load
    assert load["dropped_pairs"] == sum(v for k, v in load.items() if k.startswith("dropped_") and k != "dropped_pairs")


def _assert_translator_bounds(t):
    for key in INPUT_TOPICS:
        name = f"{key[0]}_{key[1]}"
        assert t[f"{name}_max_queued"] <= t["sync_queue_bound"] == SYNC_QUEUE, (name, t)
        # every message received is in a set, dropped by the synchroniser, invalid or still queued
        assert t[f"{name}_received"] == t["sets_matched"] + t[f"{name}_sync_dropped"] + t[f"{name}_invalid"] + \
            t[f"{name}_queued"], (name, t)
    assert t["sets_max_waiting"] <= t["sets_waiting_bound"] == 1
    assert t["sets_matched"] == t["pairs_done"] + t["dropped_superseded"] + t["dropped_rejected"] + \
        t["dropped_failed"]


def test_registration_sheds_load_and_counts_every_pair(pipeline):
    """Registration held on its first frame while 100 pairs arrive: it registers exactly the held frame and
    the newest one; every other translated pair is counted as superseded."""
    translator, registration, source, ex, gates = pipeline
    gates["registration"].open.clear()
    _send_at_rate(source, ex, T0)
    assert gates["registration"].held.is_set()
    # every pair accounted for by the translator (a set still in DDS or its synchroniser is not idle work yet)

    def translator_done():
        c = translator.load_counts()
        return translator.idle() and c["pairs_seen"] == PAIRS and c["in_flight"] == 0

    assert spin_until(ex, translator_done, 30.0)
    t_now = translator.load_counts()
    assert spin_until(ex, lambda: registration.load_counts()["pairs_seen"] == t_now["pairs_done"], 30.0)
    gates["registration"].open.set()
    t, r = _settle(ex, source, (translator, registration))
    _assert_exact(t)
    _assert_exact(r)
    _assert_translator_bounds(t)
    assert t["pairs_seen"] == PAIRS                                    # from the sequence numbers
    assert r["pairs_seen"] == r["arrays_received"] == t["pairs_done"]  # every translated pair reached it
    assert r["pairs_done"] == 2, r                                     # the held frame + the newest waiting
    assert r["dropped_superseded"] == t["pairs_done"] - 2 and r["dropped_pairs"] == r["dropped_superseded"]
    assert r["frames_max_waiting"] == r["frames_waiting_bound"] == 1
    stamps = [stamp_to_seconds(m.header.stamp) for m in source.regs]
    assert stamps == [T0, T0 + PAIRS - 1], stamps                      # the first pair, then the newest


def test_translation_sheds_load_and_counts_every_pair(pipeline):
    """Translation held on its first set while 100 pairs arrive: exactly the held set and the newest are
    translated (and registered); 98 sets are counted as superseded."""
    translator, registration, source, ex, gates = pipeline
    gates["translation"].open.clear()
    _send_at_rate(source, ex, T0)
    assert gates["translation"].held.is_set()
    gates["translation"].open.set()
    t, r = _settle(ex, source, (translator, registration))
    _assert_exact(t)
    _assert_exact(r)
    _assert_translator_bounds(t)
    assert t["pairs_seen"] == PAIRS
    assert t["pairs_done"] == 2 and t["dropped_superseded"] == t["sets_matched"] - 2 > PAIRS / 2
    assert r["pairs_seen"] == r["pairs_done"] == 2 and r["dropped_pairs"] == 0
    assert [stamp_to_seconds(m.header.stamp) for m in source.regs] == [T0, T0 + PAIRS - 1]


def test_pairs_lost_in_a_reader_overrun_are_counted(pipeline):
    """Ten pairs published with nobody taking them: the KEEP_LAST 2 readers keep the last two per topic,
    the eight before are lost below the application and counted from the publisher's sequence numbers."""
    translator, registration, source, ex, _ = pipeline
    source.send(T0)
    assert spin_until(ex, lambda: translator.load_counts()["pairs_done"] == 1, 10.0)
    for i in range(1, 11):
        source.send(T0 + i)                                  # no spinning: the readers overrun
    t, r = _settle(ex, source, (translator, registration))
    _assert_exact(t)
    _assert_exact(r)
    assert all(t[f"{k[0]}_{k[1]}_dds_lost"] == 8 and t[f"{k[0]}_{k[1]}_received"] == 3 for k in INPUT_TOPICS), t
    assert t["pairs_seen"] == 11 and t["dropped_lost_dds"] == 8
    assert t["pairs_done"] + t["dropped_superseded"] == 3


def test_node_memory_counts_its_worker_processes():
    """The load bench's memory of a node sums its process and the processes below it (the registration
    node's workers)."""
    import os
    import subprocess
    import sys

    from xdrr_ros.nodes.load_bench import _one_rss_kb, _process_tree, _rss_kb

    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        deadline = time.monotonic() + 10.0
        while _one_rss_kb(child.pid, "VmRSS") in (None, 0) and time.monotonic() < deadline:
            time.sleep(0.05)
        me = os.getpid()
        assert {me, child.pid} <= _process_tree(me) and me not in _process_tree(child.pid)
        assert _rss_kb(me, "VmRSS") >= _one_rss_kb(me, "VmRSS") + _one_rss_kb(child.pid, "VmRSS") - 1024
    finally:
        child.kill()
        child.wait()
