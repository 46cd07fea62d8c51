# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""registration_node in-process: ground-truth DRR patches of three real-CT vertebrae (64 px) -> poses within
1 mm landmark RMS from starts displaced by ~3 mm / 3 deg; lifecycle driven in-process; bad input -> ERROR
diagnostics naming the input, no pose, and the next valid input is still registered; warm start."""
from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseArray
from node_case import LEVELS, diagnostics_with, small_case, spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from visualization_msgs.msg import MarkerArray
from xdrr_msgs.msg import DrrPatchArray, VertebraModelArray, VertebraRegistrationArray

from xdrr_ros.nodes import result_conversions as rc
from xdrr_ros.nodes.conversions import drr_patch_to_msg, make_header, vertebrae_to_array_msg
from xdrr_ros.nodes.qos import diagnostics_qos, latched_qos, result_qos
from xdrr_ros.nodes.registration_node import RegistrationNode

SIZE = 64
ACCURACY_MM = 1.0


@pytest.fixture(scope="module")
def case():
    from xdrr_ros.phantom.ground_truth import ground_truth_patches

    truth, initial, views = small_case()
    gt = ground_truth_patches(truth, views, size=SIZE)
    return truth, initial, views, gt


def patch_array_msg(gt, stamp, levels=LEVELS, xray=None):
    """The DrrPatchArray of the ground-truth patches ``gt`` (``xray`` {(level, view): (S, S)}: X-ray patches)."""
    header = make_header("xray_world", stamp)
    msg = DrrPatchArray(header=header)
    for lv in levels:
        for name, p in gt[lv].items():
            full = p.view  # the patch view; the message carries the full view + A
            msg.patches.append(drr_patch_to_msg(lv, name, p.image, p.a, _full_view(full, p.a),
                                                make_header("xray_world", stamp),
                                                xray_patch=(xray or {}).get((lv, name))))
    return msg


def _full_view(patch_view, a):
    from xdrr_ros.geometry.projection import ProjectionModel

    return ProjectionModel(np.linalg.inv(a) @ patch_view.p, 256, 256)


class Probe(Node):
    def __init__(self, context):
        super().__init__("probe", context=context)
        self.regs, self.poses, self.markers, self.diagnostics = [], [], [], []
        self.create_subscription(VertebraRegistrationArray, "xdrr/registrations", self.regs.append, result_qos())
        self.create_subscription(PoseArray, "xdrr/vertebra_poses", self.poses.append, result_qos())
        self.create_subscription(MarkerArray, "xdrr/vertebra_markers", self.markers.append, result_qos())
        self.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, diagnostics_qos())
        self.tf = []
        if rc.TFMessage is not None:  # tf2_msgs installed (tools/setup_env.sh builds it when missing)
            self.create_subscription(rc.TFMessage, "/tf", self.tf.append, result_qos())
        self.models_pub = self.create_publisher(VertebraModelArray, "xdrr/initial_models", latched_qos())
        self.patches_pub = self.create_publisher(DrrPatchArray, "xdrr/drr_patches", result_qos())


@pytest.fixture
def system(rclpy_context, case):
    truth, initial, views, gt = case
    node = RegistrationNode(context=rclpy_context, parameter_overrides=[
        Parameter("mesh_source", value="phantom_ct"), Parameter("restarts", value=0),
        Parameter("marker_faces", value=300)])
    probe = Probe(rclpy_context)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    ex.add_node(probe)
    probe.models_pub.publish(vertebrae_to_array_msg(initial.values(), make_header("xray_world")))
    assert spin_until(ex, lambda: node.models is not None and len(node.models) == 3)
    yield node, probe, ex
    ex.shutdown()
    node.close()
    node.destroy_node()
    probe.destroy_node()


def _landmark_rms(reg, truth):
    lm = np.array([[p.x, p.y, p.z] for p in reg.fitted.landmarks]) * 1000.0
    return float(np.sqrt(((lm - truth[reg.label].landmarks_world()) ** 2).sum(1).mean()))


def test_registers_to_ground_truth(system, case):
    node, probe, ex = system
    truth, initial, _, gt = case
    probe.patches_pub.publish(patch_array_msg(gt, 1.0))
    assert spin_until(ex, lambda: probe.regs and probe.poses and probe.markers, 60.0)
    regs = probe.regs[-1].registrations
    assert [r.label for r in regs] == list(LEVELS)
    for r in regs:
        assert r.status in (0, 1), r.message
        assert _landmark_rms(r, truth) < ACCURACY_MM, (r.label, _landmark_rms(r, truth))
    poses = probe.poses[-1]
    assert poses.header.frame_id == "xray_world" and len(poses.poses) == 3
    want = truth["T9"].pose[:3, 3] / 1000.0
    got = poses.poses[1].position
    assert np.linalg.norm([got.x - want[0], got.y - want[1], got.z - want[2]]) < 1e-3
    q = poses.poses[1].orientation
    assert abs(np.linalg.norm([q.x, q.y, q.z, q.w]) - 1.0) < 1e-9
    markers = probe.markers[-1].markers
    assert markers[0].action == markers[0].DELETEALL and len(markers) == 4
    assert all(m.type == m.TRIANGLE_LIST and len(m.points) % 3 == 0 and m.points for m in markers[1:])
    assert spin_until(ex, lambda: diagnostics_with(probe, DiagnosticStatus.OK, "vertebrae registered"))
    if rc.TFMessage is not None:
        assert spin_until(ex, lambda: probe.tf)
        tf = probe.tf[-1].transforms
        assert [t.child_frame_id for t in tf] == [f"vertebra_{lv}" for lv in LEVELS]
        assert {t.header.frame_id for t in tf} == {"xray_world"}
        assert tf[1].transform.translation.z == pytest.approx(poses.poses[1].position.z)
    # a second pair shortly after starts from the last results (warm start)
    probe.patches_pub.publish(patch_array_msg(gt, 2.0))
    assert spin_until(ex, lambda: len(probe.regs) >= 2, 60.0)

    def frame_values():  # the node publishes a frame's results first, then its registration status
        return {v.key: v.value for v in node.diagnostics.stage_status("registration").values}

    assert spin_until(ex, lambda: frame_values()["frames"] == "2", 10.0)
    assert frame_values()["warm_started"] == " ".join(LEVELS)
    # ... with the update's smaller search: one stage on 2 x 2 averaged patches
    warm_stages = node.last_results["T9"][1].stages
    assert [s["downsample"] for s in warm_stages] == [2], warm_stages


def test_bad_patches_are_rejected_and_next_valid_processed(system, case):
    node, probe, ex = system
    _, _, _, gt = case
    bad = patch_array_msg(gt, 3.0, levels=("T9",))
    bad.patches[0].image.encoding = "rgb8"                  # wrong encoding in T9/pa
    probe.patches_pub.publish(bad)
    probe.patches_pub.publish(DrrPatchArray())              # empty
    nan = patch_array_msg(gt, 3.1, levels=("T8",))
    data = np.frombuffer(bytes(nan.patches[1].image.data), np.float32).copy()
    data[5] = np.nan
    nan.patches[1].image.data = data.tobytes()
    probe.patches_pub.publish(nan)
    one_view = patch_array_msg(gt, 3.2, levels=("T10",))
    del one_view.patches[1]                                 # lat missing
    probe.patches_pub.publish(one_view)
    unknown = patch_array_msg(gt, 3.3, levels=("T9",))
    for p in unknown.patches:
        p.label = "X9"
    probe.patches_pub.publish(unknown)
    for text in ("T9/pa", "empty", "non-finite", "no patch for view(s) lat", "X9"):
        assert spin_until(ex, lambda: diagnostics_with(probe, DiagnosticStatus.ERROR, text)), text
    assert all("xdrr/drr_patches" in s.message for s in diagnostics_with(probe, DiagnosticStatus.ERROR))
    assert not probe.regs and node.idle()
    probe.patches_pub.publish(patch_array_msg(gt, 4.0, levels=("T9",)))
    assert spin_until(ex, lambda: probe.regs, 60.0)
    assert [r.label for r in probe.regs[-1].registrations] == ["T9"]


def test_lifecycle_in_process(system, case):
    node, probe, ex = system
    _, _, _, gt = case
    assert node.trigger_deactivate() is not None
    probe.patches_pub.publish(patch_array_msg(gt, 5.0, levels=("T9",)))
    spin_until(ex, lambda: False, 0.5)
    assert not probe.regs                                   # inactive: nothing registered
    node.trigger_activate()
    probe.patches_pub.publish(patch_array_msg(gt, 6.0, levels=("T9",)))
    assert spin_until(ex, lambda: probe.regs, 60.0)
    assert node.set_parameters([Parameter("metric", value="BOGUS")])[0].successful is False


def test_worker_processes_give_the_same_results(case):
    """Two worker processes register a frame exactly as one process does (each registration seeds its own
    optimiser), within 1 mm of the truth; a job without a model is SKIPPED."""
    from xdrr_ros.nodes.frame_registrar import FrameRegistrar
    from xdrr_ros.registration import RegistrationConfig

    truth, initial, _, gt = case
    jobs = {lv: ([p.view for p in gt[lv].values()], np.stack([p.image[1] for p in gt[lv].values()]), initial[lv].pose)
            for lv in LEVELS}
    warm = {LEVELS[0]: {"popsize": 6}}
    results = []
    for workers in (1, 2):
        fr = FrameRegistrar(RegistrationConfig(restarts=0), workers)
        fr.set_models({lv: truth[lv] for lv in LEVELS[1:]})
        fr.set_models(truth)                      # a model added later: the registrar is remade with it
        try:
            results.append(fr.register_frame({**jobs, "L5": jobs[LEVELS[0]]}, warm))
        finally:
            fr.close()
    from xdrr_ros.evaluation.errors import landmark_rms

    one, two = results
    assert list(one) == list(two) == [*LEVELS, "L5"] and one["L5"].status.name == "SKIPPED"
    for lv in LEVELS:
        np.testing.assert_array_equal(one[lv].pose, two[lv].pose)
        assert one[lv].evaluations == two[lv].evaluations
        assert landmark_rms(one[lv].landmarks_world, truth[lv].landmarks_world()) < ACCURACY_MM, lv


def test_services_answer_while_registering(system, case):
    """Registration runs in a worker thread: the parameter and lifecycle services answer meanwhile."""
    import time

    from lifecycle_msgs.srv import GetState
    from rcl_interfaces.srv import GetParameters

    node, probe, ex = system
    _, _, _, gt = case
    params = probe.create_client(GetParameters, "/registration_node/get_parameters")
    state = probe.create_client(GetState, "/registration_node/get_state")
    assert spin_until(ex, lambda: params.service_is_ready() and state.service_is_ready())
    probe.patches_pub.publish(patch_array_msg(gt, 20.0))
    assert spin_until(ex, lambda: not node.idle())
    t0 = time.monotonic()
    f1 = params.call_async(GetParameters.Request(names=["metric"]))
    f2 = state.call_async(GetState.Request())
    assert spin_until(ex, lambda: f1.done() and f2.done(), 5.0)
    answered = time.monotonic() - t0
    busy = not node.idle()
    assert f1.result().values[0].string_value == "NCC" and f2.result().current_state.label == "active"
    assert busy, "the frame finished before the services answered: the test proves nothing"
    assert answered < 1.0
    assert spin_until(ex, lambda: probe.regs, 60.0)


def test_xray_patches_are_the_second_target_by_xray_weight(system, case):
    """Patches carrying an X-ray patch drawn at another pose (3 mm off): with ``xray_weight`` 0 the fit stays on
    the translated target (the truth), with a heavy weight it follows the X-ray patch; the diagnostic names
    the vertebrae registered with it."""
    from xdrr_ros.drr.renderer import MeshDRRRenderer
    from xdrr_ros.geometry.pose import pose_vector_to_matrix

    node, probe, ex = system
    truth, _, _, gt = case
    other = truth["T9"].pose @ pose_vector_to_matrix([3.0, 0.0, -2.0, 0.0, 0.0, 0.0])
    r = MeshDRRRenderer([p.view for p in gt["T9"].values()])
    r.add_object("T9", truth["T9"].mesh)
    drawn = r.render("T9", other[None])[0]
    xray = {("T9", name): drawn[k] for k, name in enumerate(gt["T9"])}
    moved = truth["T9"].landmarks_world() - truth["T9"].pose[:3, 3] + other[:3, 3]
    for stamp, weight in ((40.0, 0.0), (41.0, 10.0)):
        done = node.set_parameters([Parameter("xray_weight", value=weight), Parameter("warm_start", value=False)])
        assert all(d.successful for d in done)
        probe.patches_pub.publish(patch_array_msg(gt, stamp, levels=("T9",), xray=xray))
        assert spin_until(ex, lambda: probe.regs and probe.regs[-1].header.stamp.sec == int(stamp), 60.0)
        reg = probe.regs[-1].registrations[0]
        lm = np.array([[p.x, p.y, p.z] for p in reg.fitted.landmarks]) * 1000.0
        to_truth = float(np.sqrt(((lm - truth["T9"].landmarks_world()) ** 2).sum(1).mean()))
        to_moved = float(np.sqrt(((lm - moved) ** 2).sum(1).mean()))
        assert (to_truth < 0.5) if weight == 0 else (to_moved < 1.0 < to_truth), (weight, to_truth, to_moved)

        def frame_values():   # the frame's status comes after its results
            status = node.diagnostics.stage_status("registration")
            return {} if status is None else {v.key: v.value for v in status.values}

        assert spin_until(ex, lambda: frame_values().get("stamp") == f"{stamp:.3f}", 10.0)
        assert frame_values()["with_xray_target"] == ("T9" if weight else "")


def test_parameter_change_applies_to_the_next_pair(system, case):
    node, probe, ex = system
    _, _, _, gt = case
    assert node.set_parameters([Parameter("max_evaluations", value=30)])[0].successful
    probe.patches_pub.publish(patch_array_msg(gt, 30.0, levels=("T9",)))
    assert spin_until(ex, lambda: probe.regs, 60.0)
    assert probe.regs[-1].registrations[0].evaluations <= 30 + 10   # capped (one population may overshoot)


def test_warm_start_from_the_latest_spine(system, case):
    """After a pair's registrations, the regularised spine of that pair (``xdrr/spine``) is the next pair's
    start (of the same pair the spine wins; a newer registration wins over an older spine); a spine in
    another frame is rejected with an ERROR and the previous one kept; ``follow_spine`` false ignores it."""
    from xdrr_msgs.msg import SpineReconstruction

    from xdrr_ros.anatomy.vertebra import VertebraModel
    from xdrr_ros.geometry.pose import pose_vector_to_matrix

    node, probe, ex = system
    truth, initial, _, gt = case
    spine_pub = probe.create_publisher(SpineReconstruction, "xdrr/spine", result_qos())

    def spine_msg(stamp, frame="xray_world"):
        msg = SpineReconstruction(header=make_header(frame, stamp))
        models = [VertebraModel(lv, None, m.landmarks_local, m.pose @ pose_vector_to_matrix([0.5, 0, 0, 0, 1, 0]))
                  for lv, m in truth.items()]
        msg.vertebrae = list(vertebrae_to_array_msg(models, msg.header).vertebrae)
        return msg

    def register(stamp):
        n = len(probe.regs)
        probe.patches_pub.publish(patch_array_msg(gt, stamp))
        assert spin_until(ex, lambda: len(probe.regs) > n, 60.0)

        def values():   # the frame's status is set after its results (and markers) are published
            status = node.diagnostics.stage_status("registration")
            return {} if status is None else {v.key: v.value for v in status.values}

        assert spin_until(ex, lambda: values().get("stamp") == f"{stamp:.3f}", 10.0)
        starts = {r.label: np.array([[p.x, p.y, p.z] for p in r.initial.landmarks])
                  for r in probe.regs[-1].registrations}
        return values(), starts

    def spine_landmarks(msg):
        return {v.label: np.array([[p.x, p.y, p.z] for p in v.landmarks]) for v in msg.vertebrae}

    register(1.0)
    spine = spine_msg(1.0)
    spine_pub.publish(spine)
    assert spin_until(ex, lambda: node.spine.stamp == 1.0)
    values, starts = register(2.0)
    assert values["started_from_spine"] == " ".join(LEVELS)
    for lv, want in spine_landmarks(spine).items():
        np.testing.assert_allclose(starts[lv], want, atol=1e-9)
    spine_pub.publish(spine_msg(1.5, frame="map"))                        # wrong frame: rejected, kept
    assert spin_until(ex, lambda: diagnostics_with(probe, DiagnosticStatus.ERROR, "xdrr/spine"))
    assert node.spine.stamp == 1.0
    values, _ = register(3.0)                                              # pair 2's fits are newer
    assert values["started_from_registration"] == " ".join(LEVELS) and "started_from_spine" not in values
    spine_pub.publish(spine_msg(3.0))
    assert spin_until(ex, lambda: node.spine.stamp == 3.0)
    node.set_parameters([Parameter("follow_spine", value=False)])
    values, _ = register(4.0)
    assert values["started_from_registration"] == " ".join(LEVELS) and "started_from_spine" not in values
    # initial models re-sent unchanged keep both; at other poses they are a new initialisation: start over
    node.set_parameters([Parameter("follow_spine", value=True)])
    taken = node.models
    probe.models_pub.publish(vertebrae_to_array_msg(initial.values(), make_header("xray_world")))
    assert spin_until(ex, lambda: node.models is not taken)
    values, _ = register(4.5)
    assert values["started_from_registration"] == " ".join(LEVELS) and node.spine.stamp == 3.0
    moved = [VertebraModel(lv, None, m.landmarks_local, m.pose @ pose_vector_to_matrix([1, 0, 0, 0, 0, 0]))
             for lv, m in initial.items()]
    probe.models_pub.publish(vertebrae_to_array_msg(moved, make_header("xray_world")))
    assert spin_until(ex, lambda: node.spine.stamp is None and not node.last_results)
    values, _ = register(5.0)
    assert values["started_from_initial"] == " ".join(LEVELS)


def test_nonrigid_mode_publishes_the_fitted_shapes_landmarks(system, case):
    """``mode: nonrigid`` (the pipeline's registration, ``xdrr session``): each level gets a shape model of
    ``shape_modes`` modes; the published fitted landmarks are those of the fitted shape (the result's own),
    not the mean shape's at the fitted pose, and still within the accuracy onto ground-truth DRR targets. A
    warm-started fit holds the start's shape fixed, keeping as many coefficients as the models have modes."""
    from xdrr_ros.geometry.pose import apply_transform
    from xdrr_ros.nodes.conversions import msg_to_pose

    node, probe, ex = system
    truth, _, _, gt = case
    node.set_parameters([Parameter("mode", value="nonrigid"), Parameter("shape_modes", value=4),
                         Parameter("warm_start", value=False)])
    probe.patches_pub.publish(patch_array_msg(gt, 1.0))
    assert spin_until(ex, lambda: probe.regs, 120.0)
    shape_effect_mm = []
    for r in probe.regs[-1].registrations:
        assert len(r.fitted.shape_coefficients) == 4 and r.status in (0, 1), r.message
        assert _landmark_rms(r, truth) < ACCURACY_MM, (r.label, _landmark_rms(r, truth))
        got = np.array([[p.x, p.y, p.z] for p in r.fitted.landmarks]) * 1000.0
        mean_shape = apply_transform(msg_to_pose(r.fitted.pose, r.fitted.scale), node._frames.landmarks(r.label))
        np.testing.assert_allclose(got, node.last_results[r.label][1].landmarks_world, atol=1e-6)
        shape_effect_mm.append(np.abs(got - mean_shape).max())
    assert max(shape_effect_mm) > 1e-3      # the fitted shapes moved the landmarks
    # the markers show the fitted shapes (the level's marker mesh at the fit's coefficients), not the mean's
    assert spin_until(ex, lambda: probe.markers, 10.0)
    for mk in probe.markers[-1].markers[1:]:
        got = np.array([[p.x, p.y, p.z] for p in mk.points]) * 1000.0
        args = (mk.text, node._frames.mesh(mk.text), 300, node._frames.shape_model(mk.text))
        shaped = node._marker_meshes.get(*args, node.last_results[mk.text][1].shape_coefficients)
        mean = node._marker_meshes.get(*args)
        np.testing.assert_allclose(got, shaped.outer[shaped.faces.reshape(-1)], atol=1e-6)
        assert np.abs(got - mean.outer[mean.faces.reshape(-1)]).max() > 1e-3
    # a warm start: the update's rigid search at the last fitted shape, held fixed (spine.update.warm_search)
    first = {lv: node.last_results[lv][1] for lv in LEVELS}
    node.set_parameters([Parameter("warm_start", value=True)])
    probe.patches_pub.publish(patch_array_msg(gt, 2.0))
    assert spin_until(ex, lambda: len(probe.regs) >= 2, 120.0)
    for r in probe.regs[-1].registrations:
        res = node.last_results[r.label][1]
        np.testing.assert_array_equal(res.shape_coefficients, first[r.label].shape_coefficients)
        np.testing.assert_array_equal(r.fitted.shape_coefficients, first[r.label].shape_coefficients)
        assert len(res.parameters) == 6 and _landmark_rms(r, truth) < ACCURACY_MM, (r.label, r.message)
    # a start with more coefficients than the shape models' modes (a spine from before shape_modes was
    # lowered): the models' modes are kept, the rest dropped
    from xdrr_msgs.msg import SpineReconstruction

    u6 = np.array([0.3, -0.2, 0.1, 0.05, 0.4, -0.4])
    spine = SpineReconstruction(header=make_header("xray_world", 2.0))
    spine.vertebrae = list(vertebrae_to_array_msg(
        [type(truth[lv])(lv, None, truth[lv].landmarks_local, truth[lv].pose, u6) for lv in LEVELS],
        spine.header).vertebrae)
    probe.create_publisher(SpineReconstruction, "xdrr/spine", result_qos()).publish(spine)
    assert spin_until(ex, lambda: node.spine.stamp == 2.0)
    probe.patches_pub.publish(patch_array_msg(gt, 3.0))
    assert spin_until(ex, lambda: len(probe.regs) >= 3, 120.0)
    for r in probe.regs[-1].registrations:
        assert r.status in (0, 1), r.message
        np.testing.assert_allclose(r.fitted.shape_coefficients, u6[:4])
    # switched to rigid (no shape models): the warm starts fit the level's mesh, with no coefficients
    node.set_parameters([Parameter("mode", value="rigid")])
    probe.patches_pub.publish(patch_array_msg(gt, 4.0))
    assert spin_until(ex, lambda: len(probe.regs) >= 4, 120.0)
    assert all(r.status in (0, 1) and not len(r.fitted.shape_coefficients) for r in probe.regs[-1].registrations)


def test_registrar_started_at_configure_is_kept_for_the_models(system, case):
    """With ``mesh_source: phantom_ct`` the registrar (its worker processes) starts at configure with every
    level's mesh; initial models through a message (landmarks in metres and back) do not restart it."""
    node, probe, ex = system
    node._job.submit(lambda: None).result(120)          # the start queued at configure has run
    started = node._frames._registrar
    assert started is not None and set(LEVELS) <= set(started.levels) and len(started.levels) == 14
    taken = node.models
    probe.models_pub.publish(vertebrae_to_array_msg(case[1].values(), make_header("xray_world")))
    assert spin_until(ex, lambda: node.models is not taken)
    node._job.submit(lambda: None).result(120)
    assert node._frames._registrar is started
