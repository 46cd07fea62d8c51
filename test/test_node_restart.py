# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""A node killed with SIGKILL mid-run and restarted (docs/reliability.md, "Faults"): translator_node and
registration_node run as their own processes (``python -m``, this checkout), this process publishes the
initial models ONCE (latched) and an X-ray pair every ``PERIOD`` seconds, and listens to the patches, the
registrations and /diagnostics. Killing one node leaves the other serving (its diagnostics, or the
translator's patches, keep coming); the restarted node picks up the latched models by itself and results
flow again. One vertebra (T9), 64 px patches from a tiny untrained translator, a capped optimiser: bounded."""
from __future__ import annotations

import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import child_env
from diagnostic_msgs.msg import DiagnosticArray
from node_case import small_case
from rclpy.executors import SingleThreadedExecutor
from test_translator_node import tiny_weights, xray_set  # noqa: F401 - fixture
from xdrr_msgs.msg import DrrPatchArray, VertebraModelArray, VertebraRegistrationArray

from xdrr_ros.nodes.conversions import make_header, vertebrae_to_array_msg
from xdrr_ros.nodes.qos import diagnostics_qos, latched_qos, result_qos

PERIOD = 1.5          # seconds between X-ray pairs
NODES = {"translator_node": ["mesh_source:=message"],
         "registration_node": ["mesh_source:=message", "restarts:=0", "max_evaluations:=150", "marker_faces:=0"]}


class Pipeline:
    """The two node processes and this process's source / listener node."""

    def __init__(self, ctx, weights, tmp_path):
        import rclpy

        self.tmp_path, self.weights, self.procs, self.starts = tmp_path, weights, {}, {}
        self.node = rclpy.create_node("restart_source", context=ctx)
        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(self.node)
        self.patches, self.registrations, self.diagnostics = [], [], []
        self.node.create_subscription(DrrPatchArray, "xdrr/drr_patches", self._stamped(self.patches), result_qos())
        self.node.create_subscription(VertebraRegistrationArray, "xdrr/registrations",
                                      self._stamped(self.registrations), result_qos())
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, diagnostics_qos())
        self._models = self.node.create_publisher(VertebraModelArray, "xdrr/initial_models", latched_qos())
        self._xrays = None
        self.models_published = 0
        self.stamp = 0
        self._next = 0.0

    def _stamped(self, into):
        return lambda m: into.append(m.header.stamp.sec)

    def _on_diagnostics(self, msg):
        self.diagnostics += [(time.monotonic(), s.name.split(":")[0]) for s in msg.status]

    def start(self, name):
        params = [f"weights_dir:={self.weights}"] if name == "translator_node" else []
        args = sum((["-p", p] for p in NODES[name] + params), [])
        log = open(self.tmp_path / f"{name}_{len(self.starts)}.log", "w")
        self.procs[name] = subprocess.Popen([sys.executable, "-m", f"xdrr_ros.nodes.{name}", "--ros-args", *args],
                                            env=child_env(), stdout=log, stderr=subprocess.STDOUT)
        self.starts[name] = self.starts.get(name, 0) + 1

    def publish_models(self, case):
        """Once both nodes subscribe (so only a restarted node relies on the latching)."""
        _, initial, _ = case
        deadline = time.monotonic() + 60.0
        while self._models.get_subscription_count() < len(NODES) and time.monotonic() < deadline:
            self.ex.spin_once(timeout_sec=0.1)
        self._models.publish(vertebrae_to_array_msg([initial["T9"]], make_header("xray_world"), include_mesh=True))
        self.models_published += 1

    def run_until(self, predicate, views, timeout):
        """Spin, publishing an X-ray pair every PERIOD s, until ``predicate()``; returns whether it held."""
        from sensor_msgs.msg import CameraInfo, Image

        from xdrr_ros.nodes.qos import xray_qos

        if self._xrays is None:
            self._xrays = {(v, k): self.node.create_publisher(Image if k == "image" else CameraInfo,
                                                              f"xray/{v}/{k}", xray_qos())
                           for v in ("pa", "lat") for k in ("image", "camera_info")}
        deadline = time.monotonic() + timeout
        rng = np.random.default_rng(self.stamp)
        while time.monotonic() < deadline:
            if time.monotonic() >= self._next:
                self.stamp += 1
                for key, m in xray_set(views, float(self.stamp), rng).items():
                    self._xrays[key].publish(m)
                self._next = time.monotonic() + PERIOD
            self.ex.spin_once(timeout_sec=0.05)
            if predicate():
                return True
        return False

    def logs(self):
        return "\n".join(f"--- {p.name}\n{p.read_text()}" for p in sorted(self.tmp_path.glob("*.log")))

    def close(self):
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in self.procs.values():
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                p.kill()
        self.ex.shutdown()
        self.node.destroy_node()


@pytest.mark.parametrize("killed", ["translator_node", "registration_node"])
def test_node_killed_and_restarted_mid_run(rclpy_context, tiny_weights, tmp_path, killed):  # noqa: F811
    case = small_case()
    views = case[2]
    other = next(n for n in NODES if n != killed)
    pipe = Pipeline(rclpy_context, tiny_weights, tmp_path)
    try:
        for name in NODES:
            pipe.start(name)
        pipe.publish_models(case)                                # once, latched, for the whole test
        assert pipe.run_until(lambda: pipe.registrations, views, 90.0), "no results before the kill\n" + pipe.logs()
        pipe.procs[killed].send_signal(signal.SIGKILL)
        pipe.procs[killed].wait(10)
        killed_at, stamp_at_kill = time.monotonic(), pipe.stamp
        # the survivor keeps serving: the translator's patches of new pairs, the registration node's health
        if other == "translator_node":
            alive = lambda: any(s > stamp_at_kill for s in pipe.patches)  # noqa: E731
        else:
            alive = lambda: sum(t > killed_at and n == other for t, n in pipe.diagnostics) >= 3  # noqa: E731
        assert pipe.run_until(alive, views, 30.0), f"{other} stopped serving after {killed} was killed"
        assert pipe.procs[other].poll() is None, pipe.logs()
        pipe.start(killed)
        restarted_at, t_restart = pipe.stamp, time.monotonic()
        assert pipe.run_until(lambda: any(s > restarted_at for s in pipe.registrations), views, 90.0), \
            f"no results after {killed} was restarted\n" + pipe.logs()
        print(f"{killed} killed: {other} served on; restarted, results again after "
              f"{time.monotonic() - t_restart:.1f} s (pairs {restarted_at + 1}..{pipe.stamp})")
    finally:
        pipe.close()
    assert pipe.models_published == 1 and pipe.starts[killed] == 2
