# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Hostile and oversized input into the managed nodes (``xdrr_ros.nodes.hostile_inputs``): images claiming
or carrying 20000^2 pixels, absurd CameraInfo (1e300, zero focal, NaN, 2^32 - 1 sizes), a 10-million-triangle
mesh, 10 kB labels / encodings / frames, arrays far longer than the spine. Each is rejected by the node's
callback with an ERROR (stage ``input``) whose short message names the reason, without any allocation
proportional to the message (peak resident memory of the call, VmHWM), and the next valid input is
processed. One test sends the DDS-sized ones over DDS into a running translator_node."""
from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from node_case import LEVELS, small_case, spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from test_fuzz import Source
from test_registration_node import case as reg_case  # noqa: F401 - fixture
from test_registration_node import patch_array_msg
from test_spine_model_node import FakeCore
from test_translator_node import case, tiny_weights, xray_set  # noqa: F401 - fixtures
from xdrr_msgs.msg import VertebraRegistration, VertebraRegistrationArray

from xdrr_ros.benchmarks.peak_memory import can_reset_peak, peak_increase
from xdrr_ros.nodes import hostile_inputs as hi
from xdrr_ros.nodes.conversions import make_header, projection_to_camera_info, vertebra_to_msg, vertebrae_to_array_msg
from xdrr_ros.nodes.qos import latched_qos, result_qos, xray_qos

MIB = 1 << 20
#: The most a rejection may allocate: far below the 400 MB image, the 10-million-triangle mesh (an
#: (N, 3) int64 array alone would be 240 MB) or a float copy of an image.
PEAK_LIMIT = 32 * MIB
MAX_MESSAGE = 600  # characters of a rejection: no 10 kB string echoed
TRANSLATOR_CASES = (hi.image_cases("xray/pa/image") + hi.camera_info_cases("xray/pa/camera_info")
                    + hi.model_cases("xdrr/initial_models") + hi.model_cases("xdrr/spine"))
needs_peak = pytest.mark.skipif(not can_reset_peak(), reason="needs /proc/self/clear_refs (Linux) to measure")


@pytest.fixture(scope="module")
def context():
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    ctx.try_shutdown()


def _rejected(node, feed, hostile, good=None):
    """Feed ``hostile``'s message to ``feed``; assert exactly one ERROR reject naming it and a small peak."""
    msg = hostile.build(good)
    before = node.rejected
    _, peak = peak_increase(lambda: feed(msg))
    status = node.diagnostics.stage_status("input")
    assert node.rejected == before + 1, hostile.name
    assert status.level == DiagnosticStatus.ERROR and hostile.expect in status.message, status.message
    assert len(status.message) < MAX_MESSAGE, status.message[:200]
    assert peak < PEAK_LIMIT, f"{hostile.name}: the rejection allocated {peak / MIB:.0f} MiB"


@pytest.fixture(scope="module")
def translator(context, tiny_weights, case):  # noqa: F811
    from xdrr_ros.nodes.translator_node import TranslatorNode

    _, initial, views = case
    node = TranslatorNode(context=context, parameter_overrides=[
        Parameter("weights_dir", value=str(tiny_weights)), Parameter("mesh_source", value="auto")])
    models = vertebrae_to_array_msg(initial.values(), make_header("xray_world"), include_mesh=True)
    yield node, models, views
    node.destroy_node()


def _wait_until(condition, timeout=30.0):
    import time

    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.05)


@needs_peak
@pytest.mark.parametrize("hostile", TRANSLATOR_CASES, ids=[f"{c.topic} {c.name}" for c in TRANSLATOR_CASES])
def test_translator_input_rejected(translator, hostile):
    node, models, views = translator
    node._on_models(models)
    rng = np.random.default_rng(len(hostile.name))
    feeds = {"xray/pa/image": lambda m: node._on_xray(("pa", "image"), m, {}),
             "xray/pa/camera_info": lambda m: node._on_xray(("pa", "camera_info"), m, {}),
             "xdrr/initial_models": node._on_models, "xdrr/spine": node.spine.take}
    good = {"xray/pa/camera_info": projection_to_camera_info(views["pa"]), "xdrr/initial_models": models,
            "xdrr/spine": models}   # a spine message holds vertebrae under a header, as a model array
    _rejected(node, feeds[hostile.topic], hostile, good.get(hostile.topic))
    node._on_models(models)                                    # the next valid input is processed
    stamp = 100 + node.processed * 10
    for key, m in xray_set(views, float(stamp), rng).items():
        node._on_xray(key, m, {})
    _wait_until(lambda: node.idle() and node.last_patches is not None
                and node.last_patches.header.stamp.sec == stamp)  # translation runs in the node's thread
    assert node.last_patches.header.stamp.sec == stamp
    assert sorted({p.label for p in node.last_patches.patches}) == sorted(LEVELS)


@pytest.fixture(scope="module")
def registration(context, reg_case):  # noqa: F811
    from xdrr_ros.nodes.registration_node import RegistrationNode

    _, initial, _, gt = reg_case
    node = RegistrationNode(context=context, parameter_overrides=[
        Parameter("mesh_source", value="phantom_ct"), Parameter("restarts", value=0),
        Parameter("max_evaluations", value=60), Parameter("marker_faces", value=0)])
    node._on_models(vertebrae_to_array_msg(initial.values(), make_header("xray_world")))
    yield node, gt
    node.close()
    node.destroy_node()


@needs_peak
@pytest.mark.parametrize("hostile", hi.patch_cases("xdrr/drr_patches"),
                         ids=[c.name for c in hi.patch_cases("xdrr/drr_patches")])
def test_registration_input_rejected(registration, hostile):
    node, gt = registration
    _rejected(node, lambda m: node._on_patches(m, {}), hostile, patch_array_msg(gt, 1.0, levels=("T9",)))
    assert node.idle()                                         # nothing registered for it
    done = node.frames_done
    node._on_patches(patch_array_msg(gt, 50.0 + done, levels=("T9",)), {})
    _wait_until(lambda: node.frames_done > done)
    regs = node.last_output["registrations"].registrations
    assert node.frames_done == done + 1 and [r.label for r in regs] == ["T9"]


@pytest.fixture(scope="module")
def spine(context):
    from xdrr_ros.nodes.spine_model_node import SpineModelNode

    truth, _, views = small_case()
    SpineModelNode.core_factory, saved = FakeCore, SpineModelNode.core_factory
    try:
        node = SpineModelNode(context=context, parameter_overrides=[
            Parameter("levels", value=list(LEVELS)), Parameter("marker_faces", value=0)])
    finally:
        SpineModelNode.core_factory = saved
    yield node, truth, views
    node.destroy_node()


def _registrations(truth, stamp):
    arr = VertebraRegistrationArray(header=make_header("xray_world", stamp))
    for lv in LEVELS:
        r = VertebraRegistration(header=make_header("xray_world", stamp), label=lv, confidence=0.95)
        r.fitted = r.initial = vertebra_to_msg(truth[lv], make_header("xray_world", stamp))
        arr.registrations.append(r)
    return arr


SPINE_CASES = (hi.registration_cases("xdrr/registrations") + hi.centre_cases("xdrr/body_centres")
               + [c for c in hi.camera_info_cases("xray/pa/camera_info") if "max_image_pixels" not in c.expect])


@needs_peak
@pytest.mark.parametrize("hostile", SPINE_CASES, ids=[c.name for c in SPINE_CASES])
def test_spine_input_rejected(spine, hostile):
    node, truth, views = spine
    feeds = {"xdrr/registrations": node._on_regs, "xdrr/body_centres": node._on_centres,
             "xray/pa/camera_info": lambda m: node._on_info("pa", m)}
    good = {"xdrr/registrations": _registrations(truth, 1.0),
            "xray/pa/camera_info": projection_to_camera_info(views["pa"])}
    _rejected(node, feeds[hostile.topic], hostile, good.get(hostile.topic))
    stamp = 60 + int(node.rejected)
    node._on_regs(_registrations(truth, float(stamp)))         # the next valid input is processed
    assert node.last_spine.header.stamp.sec == stamp and len(node.last_spine.vertebrae) == len(LEVELS)


def test_hostile_messages_over_dds(rclpy_context, tiny_weights, case):  # noqa: F811
    """The DDS-sized cases, published into a running translator_node (limits lowered so that a real but
    moderately sized image and mesh exceed them): each is an ERROR on /diagnostics naming the reason, and
    the next valid set is translated."""
    from sensor_msgs.msg import CameraInfo, Image
    from xdrr_msgs.msg import SpineReconstruction, VertebraModelArray

    from xdrr_ros.nodes.translator_node import TranslatorNode

    _, initial, views = case
    node = TranslatorNode(context=rclpy_context, parameter_overrides=[
        Parameter("weights_dir", value=str(tiny_weights)), Parameter("mesh_source", value="auto"),
        Parameter("max_image_pixels", value=300 * 300 - 1), Parameter("max_mesh_faces", value=40_000)])
    src = Source(rclpy_context)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    ex.add_node(src)
    pubs = {"xray/pa/image": src.create_publisher(Image, "xray/pa/image", xray_qos(True, 50)),
            "xray/pa/camera_info": src.create_publisher(CameraInfo, "xray/pa/camera_info", xray_qos(True, 50)),
            "xdrr/initial_models": src.create_publisher(VertebraModelArray, "xdrr/initial_models", latched_qos()),
            "xdrr/spine": src.create_publisher(SpineReconstruction, "xdrr/spine", result_qos())}
    models = vertebrae_to_array_msg(initial.values(), make_header("xray_world"), include_mesh=True)
    cases = [c for c in TRANSLATOR_CASES if not c.large] + [
        hi.Case("Image 300x300 carrying its data", "xray/pa/image", lambda good: hi.image_carrying(300),
                "max_image_pixels")] + hi.model_cases("xdrr/initial_models", mesh_faces=60_000)[:1]
    good = {"xray/pa/camera_info": projection_to_camera_info(views["pa"]), "xdrr/initial_models": models,
            "xdrr/spine": models}

    def message(c):   # a hostile spine: the hostile model array's header and vertebrae as a SpineReconstruction
        m = c.build(good.get(c.topic))
        return SpineReconstruction(header=m.header, vertebrae=m.vertebrae) if c.topic == "xdrr/spine" else m

    try:
        for c in cases:
            before, seen = node.rejected, len(src.diag)
            pubs[c.topic].publish(message(c))
            assert spin_until(ex, lambda: node.rejected > before, 10.0), c.name
            assert spin_until(ex, lambda: any(s.level == DiagnosticStatus.ERROR and c.expect in s.message
                                              and s.name.endswith(": input") for a in src.diag[seen:]
                                              for s in a.status), 5.0), c.name
            pubs["xdrr/initial_models"].publish(models)
            assert spin_until(ex, lambda: node.models is not None and len(node.models) == len(LEVELS))
        rng = np.random.default_rng(5)
        set_pubs = {k: src.create_publisher(Image if k[1] == "image" else CameraInfo, f"xray/{k[0]}/{k[1]}",
                                            xray_qos(True, 50)) for k in [("lat", "image"), ("lat", "camera_info")]}
        for key, m in xray_set(views, 900.0, rng).items():
            (pubs.get(f"xray/{key[0]}/{key[1]}") or set_pubs[key]).publish(m)
        assert spin_until(ex, lambda: src.patches, 10.0)
        assert src.patches[-1].header.stamp.sec == 900
    finally:
        ex.shutdown()
        node.destroy_node()
        src.destroy_node()
