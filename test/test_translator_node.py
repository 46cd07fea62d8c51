# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""translator_node in-process with a tiny untrained generator (64 px patches): the four X-ray messages are
paired by stamp and every vertebra gets a DrrPatch per view whose transform is the core's crop geometry;
bad input (encoding, NaN, size vs CameraInfo, missing / degenerate P, stale or mismatched stamps, unknown
label, empty / duplicated models) -> an ERROR naming the input, no patches, and the next valid set is
processed; a missing weights directory fails configure; lifecycle in-process."""
from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from lifecycle_msgs.msg import State  # noqa: F401 - documents the states used
from node_case import LEVELS, diagnostics_with, small_case, spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, Image
from xdrr_msgs.msg import DrrPatchArray, VertebraModelArray

from xdrr_ros.nodes.conversions import (array_to_image_msg, make_header, msg_to_drr_patch,
                                        projection_to_camera_info, vertebrae_to_array_msg)
from xdrr_ros.nodes.node_base import lifecycle_state
from xdrr_ros.nodes.qos import diagnostics_qos, latched_qos, result_qos, xray_qos
from xdrr_ros.nodes.translator_node import TranslatorNode

PATCH = 64


@pytest.fixture(scope="module")
def tiny_weights(tmp_path_factory):
    import torch

    from xdrr_ros.translation.networks import UNetGenerator
    from xdrr_ros.translation.translator import export_weights

    d = tmp_path_factory.mktemp("weights")
    for view in ("pa", "lat"):
        torch.manual_seed(0)
        export_weights(UNetGenerator(ngf=4, depth=6), view, d / f"translator_{view}.pt",
                       {"patch_size": PATCH, "held_out_levels": ["T9"], "train_levels": ["T8"],
                        "train_seeds": [0], "command": "xdrr train translator test"})
    return d


@pytest.fixture(scope="module")
def case():
    return small_case()


def xray_set(views, stamp, rng):
    """{(view, kind): message} of a random 256 px X-ray pair stamped ``stamp``."""
    out = {}
    for name, view in views.items():
        h = make_header("xray_world", stamp)
        out[(name, "image")] = array_to_image_msg(rng.random((view.height, view.width)).astype(np.float32), h)
        out[(name, "camera_info")] = projection_to_camera_info(view, make_header("xray_world", stamp))
    return out


class Probe(Node):
    def __init__(self, context):
        super().__init__("probe_t", context=context)
        self.patches, self.diagnostics = [], []
        self.create_subscription(DrrPatchArray, "xdrr/drr_patches", self.patches.append, result_qos())
        self.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, diagnostics_qos())
        self.models_pub = self.create_publisher(VertebraModelArray, "xdrr/initial_models", latched_qos())
        self.pubs = {(v, k): self.create_publisher(Image if k == "image" else CameraInfo, f"xray/{v}/{k}",
                                                   xray_qos()) for v in ("pa", "lat") for k in ("image", "camera_info")}

    def send(self, msgs):
        for key, m in msgs.items():
            self.pubs[key].publish(m)


def _make(ctx, weights, **params):
    overrides = [Parameter("weights_dir", value=str(weights)), Parameter("mesh_source", value="message")]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    node = TranslatorNode(context=ctx, parameter_overrides=overrides)
    probe = Probe(ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(probe)
    return node, probe, ex


@pytest.fixture
def system(rclpy_context, tiny_weights, case):
    _, initial, _ = case
    node, probe, ex = _make(rclpy_context, tiny_weights)
    assert lifecycle_state(node) == "active"
    probe.models_pub.publish(vertebrae_to_array_msg(initial.values(), make_header("xray_world"), include_mesh=True))
    assert spin_until(ex, lambda: node.models is not None)
    yield node, probe, ex
    ex.shutdown()
    node.destroy_node()
    probe.destroy_node()


def test_pair_is_translated(system, case):
    from xdrr_ros.geometry.patch import vertebra_patch_transform

    node, probe, ex = system
    _, initial, views = case
    probe.send(xray_set(views, 1.0, np.random.default_rng(0)))
    assert spin_until(ex, lambda: probe.patches)
    msg = probe.patches[-1]
    assert msg.header.stamp.sec == 1 and msg.header.frame_id == "xray_world"
    assert [(p.label, p.view_name) for p in msg.patches] == [(lv, v) for lv in LEVELS for v in ("pa", "lat")]
    for p in msg.patches:
        d = msg_to_drr_patch(p)
        assert d.image.shape == (3, PATCH, PATCH) and np.all(np.isfinite(d.image))
        want, _ = vertebra_patch_transform(views[p.view_name], initial[p.label], PATCH)
        np.testing.assert_allclose(d.patch_transform, want, rtol=1e-6, atol=1e-6)
        assert d.xray_patch is not None                    # publish_xray_patch is on by default
    assert spin_until(ex, lambda: diagnostics_with(probe, DiagnosticStatus.OK, "vertebrae translated"))
    status = node.diagnostics.stage_status("translation")
    assert float({v.key: v.value for v in status.values}["translation_s"]) > 0


def test_xray_patches_ride_with_the_translated_ones_unless_turned_off(system, case):
    """``publish_xray_patch`` (default on): every DrrPatch carries the radiograph in its own crop (the core's
    ``Translator.xray_patch`` through the message's transform), the registration's second target; off, none."""
    from xdrr_ros.nodes.conversions import image_msg_to_array

    node, probe, ex = system
    _, _, views = case
    sent = xray_set(views, 2.0, np.random.default_rng(5))
    probe.send(sent)
    assert spin_until(ex, lambda: probe.patches and probe.patches[-1].header.stamp.sec == 2)
    for p in probe.patches[-1].patches:
        d = msg_to_drr_patch(p)
        image = image_msg_to_array(sent[(p.view_name, "image")])
        np.testing.assert_array_equal(d.xray_patch, node.translator.xray_patch(image, d.patch_transform))
        assert d.xray_patch.shape == (PATCH, PATCH) and abs(float(d.xray_patch.mean())) < 0.05
    node.set_parameters([Parameter("publish_xray_patch", value=False)])
    probe.send(xray_set(views, 3.0, np.random.default_rng(6)))
    assert spin_until(ex, lambda: probe.patches and probe.patches[-1].header.stamp.sec == 3)
    assert all(msg_to_drr_patch(p).xray_patch is None for p in probe.patches[-1].patches)


def _bad_inputs(views, rng):
    """(description fragment, messages) of bad X-ray sets, each stamped on its own."""
    cases = []
    s = xray_set(views, 10.0, rng)
    s[("pa", "image")].encoding = "rgb8"
    cases.append(("'rgb8'", s))
    s = xray_set(views, 11.0, rng)
    img = rng.random((256, 256)).astype(np.float32)
    img[3, 3] = np.inf
    s[("lat", "image")] = array_to_image_msg(img, make_header("xray_world", 11.0), allow_non_finite=True)
    cases.append(("non-finite", s))
    s = xray_set(views, 12.0, rng)
    s[("pa", "image")] = array_to_image_msg(rng.random((200, 256)).astype(np.float32), make_header("xray_world", 12.0))
    cases.append(("but its CameraInfo says", s))
    s = xray_set(views, 13.0, rng)
    s[("lat", "camera_info")].p = np.zeros(12)
    cases.append(("not calibrated", s))
    s = xray_set(views, 14.0, rng)
    p = np.array(s[("pa", "camera_info")].p).reshape(3, 4)
    p[:, 2] = p[:, 0]                                       # singular left 3x3
    s[("pa", "camera_info")].p = p.reshape(12)
    cases.append(("singular", s))
    s = xray_set(views, 15.0, rng)
    s[("lat", "image")].header.stamp.sec = 16               # mismatched stamp (beyond the tolerance)
    cases.append(("xray/lat/image @ 16.000 s (stale)", s))
    return cases


def test_bad_xrays_are_rejected_and_next_valid_processed(system, case):
    node, probe, ex = system
    _, _, views = case
    rng = np.random.default_rng(1)
    for text, msgs in _bad_inputs(views, rng):
        probe.send(msgs)
        spin_until(ex, lambda: False, 0.2)
    probe.send(xray_set(views, 30.0, rng))                   # also makes the mismatched set stale
    assert spin_until(ex, lambda: probe.patches)
    spin_until(ex, lambda: False, 0.3)
    assert [p.header.stamp.sec for p in probe.patches] == [30]
    for text, _ in _bad_inputs(views, rng):
        assert diagnostics_with(probe, DiagnosticStatus.ERROR, text), text
    assert all("xray/" in s.message or "models" in s.message for s in diagnostics_with(probe, DiagnosticStatus.ERROR))


def test_bad_models_are_rejected(system, case):
    node, probe, ex = system
    _, initial, views = case
    probe.models_pub.publish(VertebraModelArray())
    assert spin_until(ex, lambda: diagnostics_with(probe, DiagnosticStatus.ERROR, "empty"))
    dup = vertebrae_to_array_msg(initial.values(), make_header("xray_world"), include_mesh=True)
    dup.vertebrae.append(dup.vertebrae[0])
    probe.models_pub.publish(dup)
    assert spin_until(ex, lambda: diagnostics_with(probe, DiagnosticStatus.ERROR, "duplicated vertebra label(s) T8"))
    unknown = vertebrae_to_array_msg(initial.values(), make_header("xray_world"), include_mesh=True)
    unknown.vertebrae[2].label = "Q3"
    probe.models_pub.publish(unknown)
    assert spin_until(ex, lambda: diagnostics_with(probe, DiagnosticStatus.ERROR, "Q3"))
    assert sorted(node.models) == ["T8", "T9"]              # the unknown one left out
    probe.send(xray_set(views, 40.0, np.random.default_rng(2)))
    assert spin_until(ex, lambda: probe.patches)
    assert sorted({p.label for p in probe.patches[-1].patches}) == ["T8", "T9"]


def test_missing_weights_fail_configure_and_lifecycle(rclpy_context, tmp_path, tiny_weights):
    node, probe, ex = _make(rclpy_context, tmp_path / "none")
    try:
        assert lifecycle_state(node) == "unconfigured"
        assert "configure failed" in node.diagnostics.stage_status("lifecycle").message
        node.set_parameters([Parameter("weights_dir", value=str(tiny_weights))])
        node.trigger_configure()
        assert lifecycle_state(node) == "inactive"
        node.trigger_activate()
        assert lifecycle_state(node) == "active"
        node.trigger_deactivate()
        node.trigger_cleanup()
        assert lifecycle_state(node) == "unconfigured" and node.translator is None
    finally:
        ex.shutdown()
        node.destroy_node()
        probe.destroy_node()


def test_best_effort_publishers_with_image_reliability(rclpy_context, tiny_weights, case):
    """``image_reliability: best_effort`` accepts sensor-data (best-effort) camera publishers."""
    from xdrr_ros.nodes.qos import sensor_data_qos

    _, initial, views = case
    node, probe, ex = _make(rclpy_context, tiny_weights, image_reliability="best_effort")
    try:
        pubs = {k: probe.create_publisher(Image if k[1] == "image" else CameraInfo, f"xray/{k[0]}/{k[1]}",
                                          sensor_data_qos()) for k in probe.pubs}
        probe.models_pub.publish(vertebrae_to_array_msg(initial.values(), make_header("xray_world"),
                                                        include_mesh=True))
        assert spin_until(ex, lambda: node.models is not None)
        spin_until(ex, lambda: False, 0.5)   # best effort: let the publishers match first
        for k, m in xray_set(views, 2.0, np.random.default_rng(3)).items():
            pubs[k].publish(m)
        assert spin_until(ex, lambda: probe.patches)
    finally:
        ex.shutdown()
        node.destroy_node()
        probe.destroy_node()


def _spine_msg(models, stamp):
    from xdrr_msgs.msg import SpineReconstruction

    msg = SpineReconstruction(header=make_header("xray_world", stamp))
    msg.vertebrae = list(vertebrae_to_array_msg(models.values(), msg.header).vertebrae)   # no meshes, as the spine node
    return msg


def test_pair_after_a_spine_is_cropped_about_it(system, case):
    """A pair at most ``spine_max_age`` after the latest regularised spine (``xdrr/spine``) is cropped about
    the spine's vertebrae (the update crops about the last result); an older spine, or ``follow_spine``
    false, leaves the initial models."""
    from xdrr_msgs.msg import SpineReconstruction

    from xdrr_ros.anatomy.vertebra import VertebraModel
    from xdrr_ros.geometry.patch import vertebra_patch_transform
    from xdrr_ros.geometry.pose import pose_vector_to_matrix

    node, probe, ex = system
    _, initial, views = case
    moved = {lv: VertebraModel(lv, m.mesh, m.landmarks_local, m.pose @ pose_vector_to_matrix([3, -2, 1, 2, 0, -3]))
             for lv, m in initial.items() if lv != LEVELS[0]}            # one vertebra not in the spine
    spine_pub = probe.create_publisher(SpineReconstruction, "xdrr/spine", result_qos())
    spine_pub.publish(_spine_msg(moved, 5.0))
    assert spin_until(ex, lambda: node.spine.stamp == 5.0)

    def crops(stamp):
        probe.patches.clear()
        probe.send(xray_set(views, stamp, np.random.default_rng(1)))
        assert spin_until(ex, lambda: probe.patches)
        about = {v.key: v.value for v in node.diagnostics.stage_status("translation").values}["cropped_about"]
        return {(p.label, p.view_name): msg_to_drr_patch(p).patch_transform for p in probe.patches[-1].patches}, about

    def expected(models):
        return {(lv, v): vertebra_patch_transform(views[v], models[lv], PATCH)[0] for lv in LEVELS for v in views}

    assert not np.allclose(expected(moved | initial)[(LEVELS[1], "pa")], expected(initial | moved)[(LEVELS[1], "pa")])
    got, about = crops(6.0)
    assert about == "spine"
    for key, want in expected({**initial, **moved}).items():
        np.testing.assert_allclose(got[key], want, rtol=1e-6, atol=1e-6)
    node.set_parameters([Parameter("follow_spine", value=False)])
    assert crops(7.0)[1] == "initial models"
    node.set_parameters([Parameter("follow_spine", value=True)])
    got, about = crops(5.0 + 31.0)                                       # the spine is older than 30 s
    assert about == "initial models"
    for key, want in expected(initial).items():
        np.testing.assert_allclose(got[key], want, rtol=1e-6, atol=1e-6)
    spine_pub.publish(_spine_msg(moved, 36.5))
    assert spin_until(ex, lambda: node.spine.stamp == 36.5)
    again = vertebrae_to_array_msg(initial.values(), make_header("xray_world"), include_mesh=True)
    taken = node.models
    probe.models_pub.publish(again)                                      # the same models: the spine stays
    assert spin_until(ex, lambda: node.models is not taken)
    assert node.spine.stamp == 36.5
    other = [VertebraModel(lv, m.mesh, m.landmarks_local, m.pose @ pose_vector_to_matrix([1, 0, 0, 0, 0, 0]))
             for lv, m in initial.items()]
    probe.models_pub.publish(vertebrae_to_array_msg(other, make_header("xray_world"), include_mesh=True))
    assert spin_until(ex, lambda: node.spine.stamp is None)             # a new initialisation: start over
