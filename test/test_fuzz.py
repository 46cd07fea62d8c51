# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Seeded fuzzing of every input topic of translator_node and registration_node: 1000 malformed messages
per topic, published over DDS one at a time; each is rejected with an ERROR diagnostic (counted by the
node), nothing is published for it, the node does not crash, and the next valid input is processed."""
from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from node_case import LEVELS, spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, Image
from test_registration_node import case as reg_case  # noqa: F401 - fixture
from test_registration_node import patch_array_msg
from test_translator_node import case, tiny_weights, xray_set  # noqa: F401 - fixtures
from xdrr_msgs.msg import DrrPatchArray, VertebraModelArray, VertebraRegistrationArray

from xdrr_ros.nodes.conversions import make_header, vertebrae_to_array_msg
from xdrr_ros.nodes.qos import diagnostics_qos, latched_qos, result_qos, xray_qos
from xdrr_ros.nodes.registration_node import RegistrationNode
from xdrr_ros.nodes.translator_node import TranslatorNode

N = 1000


def bad_image(rng, i):
    m = Image(height=int(rng.integers(1, 20)), width=int(rng.integers(1, 20)))
    m.header.stamp.sec = 1000 + i
    kind = i % 5
    m.encoding = "32FC1" if kind else str(rng.choice(["rgb8", "bgr8", "32FC3", "yuv422", "", "16SC1", "x" * 9]))
    m.step = m.width * 4
    data = rng.random(m.height * m.width).astype(np.float32)
    if kind == 1:
        data[rng.integers(0, data.size)] = rng.choice([np.nan, np.inf, -np.inf])
    raw = data.tobytes()
    if kind == 2:
        raw = raw[:int(rng.integers(0, len(raw)))]            # truncated
    if kind == 3:
        m.step = int(rng.integers(0, m.width * 4))             # step shorter than a row
    if kind == 4:
        m.height = 0                                           # empty
    m.data = raw
    return m


def bad_camera_info(rng, i, good):
    m = CameraInfo(width=good.width, height=good.height)
    m.header.stamp.sec = 1000 + i
    p = np.array(good.p).reshape(3, 4)
    kind = i % 4
    if kind == 0:
        p[:] = 0.0                                             # missing calibration
    elif kind == 1:
        p[rng.integers(0, 3), rng.integers(0, 4)] = rng.choice([np.nan, np.inf])
    elif kind == 2:
        p[:, 2] = p[:, 0] * rng.uniform(0.5, 2.0)              # singular
    else:
        m.width = 0
    m.p = p.reshape(12)
    return m


def bad_models(rng, i, good):
    m = VertebraModelArray(header=make_header("xray_world"))
    kind = i % 4
    if kind == 1:
        m.vertebrae = [good.vertebrae[0]] * int(rng.integers(2, 4))
    elif kind == 2:
        m.vertebrae = list(good.vertebrae)
        for v in m.vertebrae:
            v.label = str(rng.choice(["X1", "T13", "l1", "", "C0", "S2"]))
    elif kind == 3:
        m.vertebrae = list(good.vertebrae)
        m.header.frame_id = "odom"
    return m


def bad_patches(rng, i, good):
    m = patch_array_msg(good, 500.0 + i, levels=("T9",))
    kind = i % 5
    if kind == 0:
        m.patches = []
    elif kind == 1:
        m.patches[int(rng.integers(0, 2))].image.encoding = "mono8"
    elif kind == 2:
        for p in m.patches:
            p.label = "Z9"
    elif kind == 3:
        del m.patches[int(rng.integers(0, 2))]
    else:
        m.patches[0].patch_transform = np.zeros(9)
    return m


class Source(Node):
    def __init__(self, ctx):
        super().__init__("fuzz_source", context=ctx)
        self.diag, self.patches, self.regs = [], [], []
        self.create_subscription(DiagnosticArray, "/diagnostics", self.diag.append, diagnostics_qos())
        self.create_subscription(DrrPatchArray, "xdrr/drr_patches", self.patches.append, result_qos())
        self.create_subscription(VertebraRegistrationArray, "xdrr/registrations", self.regs.append, result_qos())


def _fuzz(ex, node, pub, messages):
    for k, msg in enumerate(messages):
        before = node.rejected
        pub.publish(msg)
        assert spin_until(ex, lambda: node.rejected > before, 5.0), f"message {k} was not rejected"
        assert node.rejected == before + 1


@pytest.mark.parametrize("topic", ["xray/pa/image", "xray/lat/image", "xray/pa/camera_info", "xray/lat/camera_info",
                                   "xdrr/initial_models"])
def test_translator_fuzz(rclpy_context, tiny_weights, case, topic):  # noqa: F811
    _, initial, views = case
    rng = np.random.default_rng(abs(hash(topic)) % 2 ** 32)
    node = TranslatorNode(context=rclpy_context, parameter_overrides=[
        Parameter("weights_dir", value=str(tiny_weights)), Parameter("mesh_source", value="phantom_ct")])
    src = Source(rclpy_context)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    ex.add_node(src)
    good_models = vertebrae_to_array_msg(initial.values(), make_header("xray_world"))
    pubs = {k: src.create_publisher(Image if k[1] == "image" else CameraInfo, f"xray/{k[0]}/{k[1]}", xray_qos(True, 50))
            for k in [(v, t) for v in ("pa", "lat") for t in ("image", "camera_info")]}
    latched = models_pub = src.create_publisher(VertebraModelArray, "xdrr/initial_models", latched_qos())
    try:
        latched.publish(good_models)
        assert spin_until(ex, lambda: node.models is not None)
        if topic.startswith("xray/"):
            key = tuple(topic.split("/")[1:])
            good = xray_set(views, 0.0, rng)[(key[0], "camera_info")]
            msgs = [bad_image(rng, i) if key[1] == "image" else bad_camera_info(rng, i, good) for i in range(N)]
            pub = pubs[key]
        else:
            msgs, pub = [bad_models(rng, i, good_models) for i in range(N)], models_pub
        _fuzz(ex, node, pub, msgs)
        assert spin_until(ex, lambda: any(s.level == DiagnosticStatus.ERROR for a in src.diag for s in a.status))
        assert not src.patches                                 # nothing published for malformed input
        for k, m in xray_set(views, 5000.0, rng).items():     # the next valid set is translated
            pubs[k].publish(m)
        assert spin_until(ex, lambda: src.patches, 10.0)
        assert sorted({p.label for p in src.patches[-1].patches}) == sorted(LEVELS)
    finally:
        ex.shutdown()
        node.destroy_node()
        src.destroy_node()


@pytest.mark.parametrize("topic", ["xdrr/drr_patches", "xdrr/initial_models"])
def test_registration_fuzz(rclpy_context, reg_case, topic):  # noqa: F811
    _, initial, _, gt = reg_case
    rng = np.random.default_rng(abs(hash(topic)) % 2 ** 32)
    node = RegistrationNode(context=rclpy_context, parameter_overrides=[
        Parameter("mesh_source", value="phantom_ct"), Parameter("restarts", value=0),
        Parameter("marker_faces", value=0)])
    src = Source(rclpy_context)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    ex.add_node(src)
    good_models = vertebrae_to_array_msg(initial.values(), make_header("xray_world"))
    patches_pub = src.create_publisher(DrrPatchArray, "xdrr/drr_patches", xray_qos(True, 50))
    latched = models_pub = src.create_publisher(VertebraModelArray, "xdrr/initial_models", latched_qos())
    try:
        latched.publish(good_models)
        assert spin_until(ex, lambda: node.models is not None)
        if topic == "xdrr/drr_patches":
            _fuzz(ex, node, patches_pub, [bad_patches(rng, i, gt) for i in range(N)])
        else:
            _fuzz(ex, node, models_pub, [bad_models(rng, i, good_models) for i in range(N)])
        assert not src.regs and node.idle()                    # nothing registered for malformed input
        patches_pub.publish(patch_array_msg(gt, 9000.0, levels=("T9",)))
        assert spin_until(ex, lambda: src.regs, 30.0)
        r = src.regs[-1].registrations
        assert [x.label for x in r] == ["T9"] and r[0].status in (0, 1)
    finally:
        ex.shutdown()
        node.close()
        node.destroy_node()
        src.destroy_node()
