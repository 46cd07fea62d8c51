# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""spine_model_node in-process against a stand-in core (and the real core in the last test): 3D centres
and per-view picks (triangulated through the calibrations) -> initial models; a registration array ->
SpineReconstruction + poses + markers (at the fitted shape); bad input -> ERROR; without the core, configure
fails with an ERROR diagnostic."""
from __future__ import annotations

import time

import numpy as np
import pytest
from geometry_msgs.msg import Pose, PointStamped, PoseArray
from node_case import LEVELS, small_case, spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo
from visualization_msgs.msg import MarkerArray
from xdrr_msgs.msg import SpineReconstruction, VertebraModelArray, VertebraRegistration, VertebraRegistrationArray

from xdrr_ros.nodes.conversions import make_header, projection_to_camera_info, vertebra_to_msg
from xdrr_ros.nodes.node_base import lifecycle_state
from xdrr_ros.nodes.qos import latched_qos, result_qos, xray_qos
from xdrr_ros.nodes.spine_model_node import SpineModelNode


class FakeCore:
    """Stand-in: models at the centres with identity orientation; DLT triangulation; regularisation = the
    input with LOW_CONFIDENCE ones 'corrected'; fixed measures."""

    def __init__(self):
        truth, _, _ = small_case()
        self.templates = truth

    def initial_models(self, centres):
        from xdrr_ros.anatomy.vertebra import VertebraModel

        out = {}
        for lv, c in centres.items():
            pose = np.eye(4)
            pose[:3, 3] = c
            out[lv] = VertebraModel(lv, self.templates[lv].mesh, self.templates[lv].landmarks_local, pose)
        return out

    def centres_from_picks(self, views, picks):
        out = {}
        for lv, (a, b) in picks.items():
            rows = []
            for v, uv in zip(views, (a, b)):
                rows += [uv[0] * v.p[2] - v.p[0], uv[1] * v.p[2] - v.p[1]]
            x = np.linalg.svd(np.array(rows))[2][-1]
            out[lv] = x[:3] / x[3]
        return out

    def regularise(self, models, quality, centres=None, last=None):
        self.centres, self.last = centres, last
        return models, [k for k, (s, _) in quality.items() if s == 1]

    def clinical(self, poses):
        labels = list(poses)
        return {"cobb_angles": [(0.5, labels[0], labels[-1], "coronal")], "kyphosis_t1_t12": float("nan"),
                "kyphosis_t4_t12": float("nan"), "lordosis": float("nan"), "axial_rotation_labels": labels,
                "axial_rotation": [0.0] * len(labels)}


class Probe(Node):
    def __init__(self, ctx):
        super().__init__("spine_probe", context=ctx)
        self.models, self.spine = [], []
        self.create_subscription(VertebraModelArray, "xdrr/initial_models", self.models.append, latched_qos())
        self.create_subscription(SpineReconstruction, "xdrr/spine", self.spine.append, result_qos())
        self.markers = []
        self.create_subscription(MarkerArray, "xdrr/spine_markers", self.markers.append, result_qos())
        self.centres = self.create_publisher(PoseArray, "xdrr/body_centres", result_qos())
        self.picks = self.create_publisher(PointStamped, "xdrr/body_centres_2d", result_qos())
        self.regs = self.create_publisher(VertebraRegistrationArray, "xdrr/registrations", result_qos())
        self.infos = {v: self.create_publisher(CameraInfo, f"xray/{v}/camera_info", xray_qos()) for v in ("pa", "lat")}


@pytest.fixture
def system(rclpy_context, monkeypatch):
    monkeypatch.setattr(SpineModelNode, "core_factory", FakeCore)
    node = SpineModelNode(context=rclpy_context, parameter_overrides=[
        Parameter("levels", value=list(LEVELS)), Parameter("marker_faces", value=200)])
    probe = Probe(rclpy_context)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    ex.add_node(probe)
    assert lifecycle_state(node) == "active"
    yield node, probe, ex
    ex.shutdown()
    node.destroy_node()
    probe.destroy_node()


def _centres(truth):
    return {lv: truth[lv].pose[:3, 3] for lv in LEVELS}


def _centres_msg(truth):
    """The true body centres of LEVELS as the node takes them (PoseArray, metres)."""
    msg = PoseArray(header=make_header("xray_world"))
    for lv in LEVELS:
        p = Pose()
        p.position.x, p.position.y, p.position.z = (truth[lv].pose[:3, 3] / 1000.0).tolist()
        msg.poses.append(p)
    return msg


def _registrations(models, stamp, status=0, confidence=0.98):
    """A VertebraRegistrationArray stamped ``stamp`` with ``models`` {label: VertebraModel} as the fits."""
    arr = VertebraRegistrationArray(header=make_header("xray_world", stamp))
    for lv, m in models.items():
        r = VertebraRegistration(header=make_header("xray_world", stamp), label=lv, status=status,
                                 confidence=confidence)
        r.fitted = r.initial = vertebra_to_msg(m, make_header("xray_world", stamp))
        arr.registrations.append(r)
    return arr


def _positions_mm(vertebrae):
    """(n, 3) mm positions of a message's vertebrae."""
    return 1000.0 * np.array([[v.pose.position.x, v.pose.position.y, v.pose.position.z] for v in vertebrae])


def test_centres_3d_and_picks_give_initial_models(system):
    node, probe, ex = system
    truth, _, views = small_case()
    probe.centres.publish(_centres_msg(truth))
    assert spin_until(ex, lambda: probe.models)
    got = [[v.pose.position.x, v.pose.position.y, v.pose.position.z] for v in probe.models[-1].vertebrae]
    np.testing.assert_allclose(np.array(got) * 1000.0, [truth[lv].pose[:3, 3] for lv in LEVELS], atol=1e-6)
    for v in ("pa", "lat"):
        probe.infos[v].publish(projection_to_camera_info(views[v], make_header("xray_world")))
    spin_until(ex, lambda: len(node._views) == 2, 5.0)
    for v in ("pa", "lat"):
        for lv in LEVELS:
            u, w = views[v].project(truth[lv].pose[:3, 3])
            probe.picks.publish(PointStamped(header=make_header(v), point=_point(u, w)))
    assert spin_until(ex, lambda: len(probe.models) >= 2)
    got = [[v.pose.position.x, v.pose.position.y, v.pose.position.z] for v in probe.models[-1].vertebrae]
    np.testing.assert_allclose(np.array(got) * 1000.0, [truth[lv].pose[:3, 3] for lv in LEVELS], atol=1e-3)


def _point(u, v):
    from geometry_msgs.msg import Point

    return Point(x=float(u), y=float(v), z=0.0)


def test_registrations_give_the_spine(system, monkeypatch):
    node, probe, ex = system
    truth, _, _ = small_case()

    def no_decimation(*args):   # the markers' meshes were made at configure, not per spine
        raise AssertionError("decimated a marker mesh after configure")

    monkeypatch.setattr("xdrr_ros.registration.multires.decimate_two_layer", no_decimation)
    arr = VertebraRegistrationArray(header=make_header("xray_world", 7.0))
    for i, lv in enumerate(LEVELS):
        r = VertebraRegistration(header=make_header("xray_world", 7.0), label=lv, status=1 if i == 1 else 0,
                                 confidence=0.95)
        r.fitted = r.initial = vertebra_to_msg(truth[lv], make_header("xray_world", 7.0))
        arr.registrations.append(r)
    probe.regs.publish(arr)
    assert spin_until(ex, lambda: probe.spine)
    assert node.core.centres is None                      # no initialisation yet: no detections to add
    spine = probe.spine[-1]
    assert [v.label for v in spine.vertebrae] == list(LEVELS) and spine.header.stamp.sec == 7
    assert spine.cobb_angles[0].angle == pytest.approx(0.5) and spine.cobb_angles[0].plane == "coronal"
    assert node.diagnostics.stage_status("regularisation").message.endswith("1 corrected")
    # after an initialisation its centres (mm) go to the regularisation as observations
    probe.centres.publish(_centres_msg(truth))
    assert spin_until(ex, lambda: probe.models)
    probe.regs.publish(arr)
    assert spin_until(ex, lambda: len(probe.spine) >= 2)
    np.testing.assert_allclose([node.core.centres[lv] for lv in LEVELS], [truth[lv].pose[:3, 3] for lv in LEVELS],
                               atol=1e-6)
    assert node.core.last is None                         # the same stamp again: not an update
    # a later pair (stamp 8): an update, regularised with the last spine instead of the (older) detections
    later = VertebraRegistrationArray(header=make_header("xray_world", 8.0), registrations=arr.registrations)
    probe.regs.publish(later)
    assert spin_until(ex, lambda: len(probe.spine) >= 3)
    assert node.core.centres is None and sorted(node.core.last) == sorted(LEVELS)
    values = {kv.key: kv.value for kv in node.diagnostics.stage_status("regularisation").values}
    assert values["observations"] == "last spine moved (update)"
    probe.centres.publish(_centres_msg(truth))            # a new initialisation starts over
    assert spin_until(ex, lambda: len(probe.models) >= 2)
    probe.regs.publish(VertebraRegistrationArray(header=make_header("xray_world", 9.0),
                                                 registrations=arr.registrations))
    assert spin_until(ex, lambda: len(probe.spine) >= 4)
    assert node.core.last is None and node.core.centres is not None
    # bad input: wrong number of centres, a pick in an unknown frame
    probe.centres.publish(PoseArray(header=make_header("xray_world"), poses=[Pose()]))
    probe.picks.publish(PointStamped(header=make_header("odom")))
    assert spin_until(ex, lambda: node.rejected >= 2)


def test_markers_show_the_fitted_shape(system):
    """A registration whose shape coefficients move one level's surface by millimetres: its marker (decimated
    at configure) lies on the fitted surface, not on the mean shape; a level at the mean shape keeps it."""
    from scipy.spatial import cKDTree

    node, probe, ex = system
    truth, _, _ = small_case()
    shaped, plain = LEVELS[0], LEVELS[1]
    model = node._shape_models[shaped]
    u = np.zeros(model.n_modes + 3)                       # extra coefficients (another model's) are cut off
    u[:2] = (2.5, -2.0)
    fitted = {lv: truth[lv] for lv in LEVELS}
    fitted[shaped] = type(truth[shaped])(shaped, truth[shaped].mesh, truth[shaped].landmarks_local,
                                         truth[shaped].pose, shape_coefficients=u)
    probe.regs.publish(_registrations(fitted, 7.0))
    assert spin_until(ex, lambda: probe.markers)
    by_label = {m.text: m for m in probe.markers[-1].markers if m.text}
    assert np.linalg.norm(model.outer(u[:model.n_modes]) - model.outer(), axis=1).max() > 2.0

    def distance(marker, surface):
        """Median distance (mm) of a marker's points to a surface's vertices."""
        pts = 1000.0 * np.array([[p.x, p.y, p.z] for p in marker.points])
        return float(np.median(cKDTree(surface).query(pts)[0]))

    fitted = by_label[shaped]
    assert distance(fitted, model.outer(u[:model.n_modes])) < 0.5 * distance(fitted, model.outer())
    assert distance(by_label[plain], truth[plain].mesh.outer) < distance(by_label[plain],
                                                                         node._shape_models[plain].outer(u[:2]))


def test_close_waits_for_the_regularisation_under_way(system):
    """Shutdown (close from another thread) during a regularisation: the callback finishes and publishes,
    nothing raises (before: close emptied the publishers under it, KeyError 'spine')."""
    import threading

    node, probe, _ = system
    truth, _, _ = small_case()
    arr = _registrations({lv: truth[lv] for lv in LEVELS}, 9.0, confidence=0.95)
    started, plain = threading.Event(), node.core.regularise

    def slow(models, quality, centres=None, last=None):
        started.set()
        time.sleep(0.5)
        return plain(models, quality, centres, last)

    node.core.regularise = slow
    errors = []
    worker = threading.Thread(target=lambda: errors.append(None) if node._on_regs(arr) is None else None)
    worker.start()
    assert started.wait(10.0)
    node.close()
    worker.join(10.0)
    assert errors == [None] and node.last_spine.header.stamp.sec == 9 and node.core is None


def test_configure_fails_without_the_spine_core(rclpy_context, monkeypatch):
    def missing():
        raise ImportError("No module named 'xdrr_ros.spine'")

    monkeypatch.setattr(SpineModelNode, "core_factory", staticmethod(missing))
    node = SpineModelNode(context=rclpy_context)
    try:
        assert lifecycle_state(node) == "unconfigured"
        assert "spine model core not available" in node.diagnostics.stage_status("lifecycle").message
    finally:
        node.destroy_node()


def test_real_spine_core_when_installed(rclpy_context):
    """With the spine model core (issue 10) installed: centres -> initial models near them; registrations at
    the truth -> a spine whose vertebrae stay within 1 mm of the truth and finite clinical measures."""
    from xdrr_ros.phantom.models import ct_vertebra_models

    truth = ct_vertebra_models()
    levels = list(truth)
    node = SpineModelNode(context=rclpy_context, parameter_overrides=[Parameter("levels", value=levels),
                                                                      Parameter("marker_faces", value=100)])
    probe = Probe(rclpy_context)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    ex.add_node(probe)
    try:
        assert lifecycle_state(node) == "active", node.diagnostics.stage_status("lifecycle").message
        msg = PoseArray(header=make_header("xray_world"))
        for lv in levels:
            p = Pose()
            p.position.x, p.position.y, p.position.z = (truth[lv].pose[:3, 3] / 1000.0).tolist()
            msg.poses.append(p)
        probe.centres.publish(msg)
        assert spin_until(ex, lambda: probe.models, 30.0)
        assert np.abs(_positions_mm(probe.models[-1].vertebrae) - [truth[lv].pose[:3, 3] for lv in levels]).max() < 5.0
        probe.regs.publish(_registrations(truth, 8.0))
        assert spin_until(ex, lambda: probe.spine, 60.0)
        spine = probe.spine[-1]
        assert np.abs(_positions_mm(spine.vertebrae) - [truth[lv].pose[:3, 3] for lv in levels]).max() < 1.0
        assert np.isfinite(spine.kyphosis_t4_t12) and len(spine.axial_rotation) == len(levels)
        # the next pair: the patient moved 4 mm and 2 deg; every registration follows with low confidence. The
        # update follows the motion instead of pulling the spine back to the (older) detections
        from xdrr_ros.anatomy.vertebra import VertebraModel
        from xdrr_ros.geometry.pose import pose_vector_to_matrix

        centre = np.mean([truth[lv].pose[:3, 3] for lv in levels], axis=0)
        motion = pose_vector_to_matrix([4.0, 0.0, 0.0, 0.0, 2.0, 0.0])
        motion[:3, 3] += centre - motion[:3, :3] @ centre
        moved = {lv: VertebraModel(lv, m.mesh, m.landmarks_local, motion @ m.pose) for lv, m in truth.items()}
        probe.regs.publish(_registrations(moved, 9.0, status=1, confidence=0.85))
        assert spin_until(ex, lambda: len(probe.spine) >= 2, 60.0)
        assert np.abs(_positions_mm(probe.spine[-1].vertebrae) - [moved[lv].pose[:3, 3] for lv in levels]).max() < 0.5
    finally:
        ex.shutdown()
        node.destroy_node()
        probe.destroy_node()


def test_weights_are_keyed_on_the_ncc_not_on_a_calibrated_confidence():
    from xdrr_ros.nodes.spine_model_node import ncc_confidence

    calibrated = VertebraRegistration(label="T4", metric="NCC", similarity_per_view=[0.93, 0.88], confidence=0.02)
    assert ncc_confidence(calibrated) == pytest.approx(0.88)          # the worse view's NCC, not P(error < 2 mm)
    other = VertebraRegistration(label="T4", metric="NGI", similarity_per_view=[0.5, 0.4], confidence=0.7)
    assert ncc_confidence(other) == pytest.approx(0.7)                # no NCC to read: the published confidence
    assert ncc_confidence(VertebraRegistration(label="T4", metric="NCC", confidence=0.6)) == pytest.approx(0.6)
