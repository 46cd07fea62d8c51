# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The pipeline composed in ONE process (no launch): mcap_replay -> translator_node -> registration_node in
one executor, on a recorded session of a small case (three real-CT vertebrae T8-T10, X-rays simulated at
reduced size). With a tiny untrained translator every vertebra still comes out registered (structure); with
the shipped weights (when present) the poses are within the accuracy stated below."""
from __future__ import annotations

import numpy as np
import pytest
from node_case import LEVELS, small_case, spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from test_translator_node import tiny_weights  # noqa: F401 - fixture
from xdrr_msgs.msg import VertebraRegistrationArray

from xdrr_ros.nodes.conversions import (array_to_image_msg, make_header, projection_to_camera_info,
                                        vertebrae_to_array_msg)
from xdrr_ros.nodes.mcap_bag import BagWriter
from xdrr_ros.nodes.mcap_replay import McapReplay
from xdrr_ros.nodes.node_base import lifecycle_state
from xdrr_ros.nodes.qos import latched_qos, result_qos, xray_qos
from xdrr_ros.nodes.registration_node import RegistrationNode
from xdrr_ros.nodes.translator_node import TranslatorNode

SHIPPED_IMAGE_SIZE = 512      # px: the shipped translator sees patches at a resolution near its training's
SHIPPED_ACCURACY_MM = 4.0     # landmark RMS per vertebra from ~3 mm / 3 deg starts, translated targets


def write_session(folder, image_size):
    """A bag like bags/: initial models (latched) and one X-ray pair of the small case."""
    from xdrr_ros.phantom.ct import load_ct
    from xdrr_ros.phantom.xray import hu_to_mu, simulate_biplanar

    truth, initial, views = small_case(image_size)
    ct = load_ct()
    xrays = simulate_biplanar(hu_to_mu(ct.hu), ct.affine, views)
    w = BagWriter(folder, compression="none")
    w.add_topic("/xdrr/initial_models", "xdrr_msgs/msg/VertebraModelArray", [latched_qos()])
    for v in views:
        w.add_topic(f"/xray/{v}/image", "sensor_msgs/msg/Image", [xray_qos()])
        w.add_topic(f"/xray/{v}/camera_info", "sensor_msgs/msg/CameraInfo", [xray_qos()])
    t0 = 50 * 10 ** 9
    w.write("/xdrr/initial_models", serialize_message(vertebrae_to_array_msg(initial.values(), make_header())), t0)
    for v, view in views.items():
        h = make_header("xray_world", 51.0)
        w.write(f"/xray/{v}/image", serialize_message(array_to_image_msg(xrays[v].display, h)), t0 + 10 ** 9)
        w.write(f"/xray/{v}/camera_info", serialize_message(projection_to_camera_info(view, h)), t0 + 10 ** 9)
    w.close()
    return truth


def run_pipeline(ctx, bag, weights_dir):
    """Replay + both nodes + a sink in one executor -> (the registrations received, the nodes)."""
    sink = Node("pipeline_sink", context=ctx)
    regs = []
    sink.create_subscription(VertebraRegistrationArray, "xdrr/registrations", regs.append, result_qos())
    common = [Parameter("mesh_source", value="phantom_ct")]
    translator = TranslatorNode(context=ctx, parameter_overrides=common + [
        Parameter("weights_dir", value=str(weights_dir or ""))])
    registration = RegistrationNode(context=ctx, parameter_overrides=common + [Parameter("restarts", value=0)])
    replay = McapReplay(context=ctx, parameter_overrides=[Parameter("bag", value=str(bag)),
                                                          Parameter("delay", value=1.0)])
    nodes = [sink, translator, registration, replay]
    ex = SingleThreadedExecutor(context=ctx)
    for n in nodes:
        ex.add_node(n)
    try:
        assert lifecycle_state(translator) == lifecycle_state(registration) == "active"
        assert spin_until(ex, lambda: regs, 60.0), "no registrations came out of the pipeline"
    finally:
        replay.close()
        registration.close()
        ex.shutdown()
        for n in nodes:
            n.destroy_node()
    return regs


def _rms(reg, truth):
    lm = np.array([[p.x, p.y, p.z] for p in reg.fitted.landmarks]) * 1000.0
    return float(np.sqrt(((lm - truth[reg.label].landmarks_world()) ** 2).sum(1).mean()))


def test_replay_translate_register_in_one_executor(rclpy_context, tmp_path, tiny_weights):  # noqa: F811
    write_session(tmp_path / "bag", 256)
    regs = run_pipeline(rclpy_context, tmp_path / "bag", tiny_weights)
    msg = regs[-1]
    assert msg.header.stamp.sec == 51 and msg.header.frame_id == "xray_world"
    assert [r.label for r in msg.registrations] == list(LEVELS)
    assert all(r.evaluations > 0 and r.duration > 0 for r in msg.registrations)


def test_pipeline_accuracy_with_shipped_weights(rclpy_context, tmp_path):
    from xdrr_ros.translation.translator import weights_path

    if not all(weights_path(v).exists() for v in ("pa", "lat")):
        pytest.skip("no shipped translator weights in xdrr_ros/translation/weights/")
    truth = write_session(tmp_path / "bag", SHIPPED_IMAGE_SIZE)
    regs = run_pipeline(rclpy_context, tmp_path / "bag", None)
    errors = {r.label: _rms(r, truth) for r in regs[-1].registrations}
    assert sorted(errors) == sorted(LEVELS)
    assert max(errors.values()) < SHIPPED_ACCURACY_MM, errors
