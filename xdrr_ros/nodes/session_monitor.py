# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The observer of a session (``xdrr session``): a plain node that listens like any consumer would and
collects what the report needs.

- X-ray arrivals: the time (steady clock) the last image of each stamp arrived here, or, given the replay's
  publication times (``McapReplay.sent_at``, in-process), when it was published: a monitor sharing an
  executor with busy nodes takes a 2 MB image late (the overhead came out negative in ``xdrr session``);
- registrations (``xdrr/registrations``) and spines (``xdrr/spine``), with their arrival times: latency =
  arrival - the pair's arrival, per stamp;
- ground truth (``xdrr/ground_truth``, latched, optional; one per exposure when the patient moved) for the
  errors: a pair's truth is the latest one stamped at or before it;
- stage timings from ``/diagnostics`` (``translation_s`` of translator_node, ``frame_s`` of
  registration_node) per stamp: node overhead = latency - (translation + registration core time).
"""
from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image
from xdrr_msgs.msg import SpineReconstruction, VertebraModelArray, VertebraRegistrationArray

from .conversions import landmarks_mm, stamp_to_seconds
from .qos import diagnostics_qos, latched_qos, result_qos, xray_qos


class SessionMonitor(Node):
    """Collects arrivals, results, ground truth and stage timings."""

    def __init__(self, node_name: str = "session_monitor", **kwargs):
        super().__init__(node_name, **kwargs)
        self.image_arrivals = {}   # stamp -> {view: steady time}
        self.results = {}          # stamp -> (steady time, VertebraRegistrationArray)
        self.truths = {}           # stamp -> VertebraModelArray
        self.images = {}           # view -> last Image message
        self.camera_infos = {}     # view -> last CameraInfo message
        self.stage_s = {}          # (stage, stamp) -> seconds
        for v in ("pa", "lat"):
            self.create_subscription(Image, f"xray/{v}/image", lambda m, v=v: self._on_image(v, m), xray_qos())
            self.create_subscription(CameraInfo, f"xray/{v}/camera_info",
                                     lambda m, v=v: self.camera_infos.__setitem__(v, m), xray_qos())
        self.create_subscription(VertebraRegistrationArray, "xdrr/registrations", self._on_regs, result_qos())
        self.spines = {}           # stamp -> (steady time, SpineReconstruction)
        self.create_subscription(SpineReconstruction, "xdrr/spine", lambda m: self.spines.__setitem__(
            round(stamp_to_seconds(m.header.stamp), 6), (time.monotonic(), m)), result_qos())
        self.create_subscription(VertebraModelArray, "xdrr/ground_truth", self._on_truth, latched_qos())
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, diagnostics_qos())

    def _on_image(self, view, msg):
        self.image_arrivals.setdefault(round(stamp_to_seconds(msg.header.stamp), 6), {})[view] = time.monotonic()
        self.images[view] = msg

    def _on_regs(self, msg):
        self.results[round(stamp_to_seconds(msg.header.stamp), 6)] = (time.monotonic(), msg)

    def _on_truth(self, msg):
        self.truths[round(stamp_to_seconds(msg.header.stamp), 6)] = msg

    def _on_diag(self, msg):
        for s in msg.status:
            values = {kv.key: kv.value for kv in s.values}
            for key in ("translation_s", "frame_s"):
                if key in values and "stamp" in values:
                    self.stage_s[(key, round(float(values["stamp"]), 3))] = float(values[key])

    def _pair_sent(self, stamp, sent_at):
        """Steady time the replay published the last image of the pair stamped ``stamp`` (None: unknown)."""
        topics = {self.resolve_topic_name(f"xray/{v}/image") for v in ("pa", "lat")}
        sent = {t: s for (t, log_ns), s in list(sent_at.items()) if t in topics and abs(log_ns / 1e9 - stamp) < 1e-3}
        return max(sent.values()) if len(sent) == len(topics) else None

    def latencies(self, sent_at=None):
        """[{stamp, latency_s, translation_s, registration_s, overhead_s}] per stamp with a result; the pair's
        arrival is its publication when ``sent_at`` ({(topic, log time ns): steady time}) holds it."""
        rows = []
        for stamp, (t_out, _) in sorted(self.results.items()):
            arrived = self.image_arrivals.get(stamp)
            sent = self._pair_sent(stamp, sent_at or {})
            if not arrived and sent is None:
                continue
            start = sent if sent is not None else max(arrived.values())
            lat = t_out - start
            tr = self.stage_s.get(("translation_s", round(stamp, 3)), float("nan"))
            rg = self.stage_s.get(("frame_s", round(stamp, 3)), float("nan"))
            row = {"stamp": stamp, "latency_s": lat, "translation_s": tr, "registration_s": rg,
                   "overhead_s": lat - tr - rg}
            if stamp in self.spines:
                row["spine_latency_s"] = self.spines[stamp][0] - start
            rows.append(row)
        return rows

    def truth_landmarks_mm(self, stamp):
        """{label: (4, 3) mm} of the ground truth of the pair stamped ``stamp`` (empty without one)."""
        earlier = [t for t in self.truths if t <= stamp + 1e-6]
        if not earlier:
            return {}
        truth = self.truths[max(earlier)]
        return {v.label: landmarks_mm(v) for v in truth.vertebrae}
