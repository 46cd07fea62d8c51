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

SHIPPED_IMAGE_SIZE = 512      # px (1024 px gave the same errors, 5 s slower)
# Landmark RMS per vertebra after registration onto the shipped translator's patches, from ~3 mm / 3 deg
# starts: measured 4.0 / 4.5 / 6.6 mm (T8 / T9 / T10) with the weights of 2026-12-14, what the core gives
# on the same input (`xdrr demo` is at the same level); bounded by the literature's success criterion.
SHIPPED_ACCURACY_MM = 10.0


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
    return truth, initial, views, xrays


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


def core_results(weights_dir, initial, views, xrays):
    """The same job by direct core calls (what the nodes must reproduce, their defaults: the X-ray patch as the
    second target weighted XRAY_WEIGHT): {label: fitted landmarks mm}."""
    from xdrr_ros.registration import XRAY_WEIGHT, RegistrationConfig, VertebraRegistrar
    from xdrr_ros.translation.translator import Translator

    tr = Translator(weights_dir=weights_dir)
    translated = {n: tr.translate(xrays[n].display, n, views[n], initial) for n in views}
    reg = VertebraRegistrar(RegistrationConfig(restarts=0, auxiliary_weight=XRAY_WEIGHT))
    out = {}
    for lv, m in initial.items():
        reg.add_model(lv, m.mesh, m.landmarks_local)
        pviews = [views[n].with_patch_transform(translated[n][lv].a, tr.size, tr.size) for n in views]
        xray = np.stack([translated[n][lv].xray for n in views])
        res = reg.register(lv, pviews, np.stack([translated[n][lv].image[1] for n in views]), m.pose,
                           auxiliary_targets=xray)
        out[lv] = res.landmarks_world
    return out


def test_replay_translate_register_in_one_executor(rclpy_context, tmp_path, tiny_weights):  # noqa: F811
    _, initial, views, xrays = write_session(tmp_path / "bag", 256)
    regs = run_pipeline(rclpy_context, tmp_path / "bag", tiny_weights)
    msg = regs[-1]
    assert msg.header.stamp.sec == 51 and msg.header.frame_id == "xray_world"
    assert [r.label for r in msg.registrations] == list(LEVELS)
    assert all(r.evaluations > 0 and r.duration > 0 for r in msg.registrations)
    # thin nodes: the pipeline gives what the direct core calls give on the same input (seeded, deterministic)
    want = core_results(tiny_weights, initial, views, xrays)
    for r in msg.registrations:
        got = 1000.0 * np.array([[p.x, p.y, p.z] for p in r.fitted.landmarks])
        assert np.abs(got - want[r.label]).max() < 0.01, r.label


def test_pipeline_accuracy_with_shipped_weights(rclpy_context, tmp_path):
    from xdrr_ros.translation.translator import weights_path

    if not all(weights_path(v).exists() for v in ("pa", "lat")):
        pytest.skip("no shipped translator weights in xdrr_ros/translation/weights/")
    truth, *_ = write_session(tmp_path / "bag", SHIPPED_IMAGE_SIZE)
    regs = run_pipeline(rclpy_context, tmp_path / "bag", None)
    errors = {r.label: _rms(r, truth) for r in regs[-1].registrations}
    assert sorted(errors) == sorted(LEVELS)
    assert max(errors.values()) < SHIPPED_ACCURACY_MM, errors


def test_session_command_on_a_small_bag(tmp_path, tiny_weights, capsys):  # noqa: F811
    """``xdrr session`` (the main job through the nodes) on a small bag: replays it, registers, records
    every topic to a new bag, prints the table and the latency, writes the pictures and summary.json."""
    import json

    from xdrr_ros.cli import main

    write_session(tmp_path / "bag", 256)
    rc = main(["session", "--bag", str(tmp_path / "bag"), "--out", str(tmp_path / "run"),
               "--weights-dir", str(tiny_weights), "--timeout", "60"])
    out = capsys.readouterr().out
    assert rc == 0, out
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["pairs_registered"] == 1 and [r["level"] for r in summary["pairs"][0]["rows"]] == list(LEVELS)
    lat = summary["latency"][0]
    assert lat["latency_s"] > 0 and "node overhead" in out
    # from the replay's publication of the pair: the core stages fit inside the latency
    assert lat["overhead_s"] >= 0.0 and lat["latency_s"] >= lat["translation_s"] + lat["registration_s"], lat
    assert sorted(summary["pictures"]) == ["overlay_fitted.png", "overlay_initial.png"]
    from test_mcap import read_with_rosbags

    topics = {t for t, *_ in read_with_rosbags(tmp_path / "run" / "bag")}
    assert {"/xray/pa/image", "/xdrr/drr_patches", "/xdrr/registrations", "/xdrr/vertebra_poses",
            "/xdrr/vertebra_markers", "/xdrr/initial_models"} <= topics
    assert "/clock" not in topics          # no /clock without --clock (the nodes go by the stamps)


def test_session_as_separate_processes(tmp_path, tiny_weights, capsys):  # noqa: F811
    """``xdrr session --processes --xray-weight 2``: the translator and registration nodes as their own
    processes, the X-ray patch carried with every DRR patch and used as every vertebra's second target."""
    import json

    from test_mcap import read_with_rosbags

    from xdrr_ros.cli import main

    write_session(tmp_path / "bag", 256)
    rc = main(["session", "--bag", str(tmp_path / "bag"), "--out", str(tmp_path / "run"), "--processes",
               "--weights-dir", str(tiny_weights), "--timeout", "60", "--xray-weight", "2"])
    out = capsys.readouterr().out
    assert rc == 0, out + (tmp_path / "run" / "registration_node.log").read_text()
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert [r["level"] for r in summary["pairs"][0]["rows"]] == list(LEVELS)
    recorded = read_with_rosbags(tmp_path / "run" / "bag")
    patches = [p for t, _, _, m in recorded if t == "/xdrr/drr_patches" for p in m.patches]
    assert patches and all(p.xray_patch.encoding == "32FC1" and p.xray_patch.width == p.image.width
                           for p in patches)
    frames = [s for t, _, _, m in recorded if t == "/diagnostics" for s in m.status
              if s.name.endswith(": registration")]
    used = [v.value for s in frames for v in s.values if v.key == "with_xray_target"]
    assert used and sorted(used[-1].split()) == sorted(LEVELS)


def test_session_monitor_takes_each_pairs_own_ground_truth(rclpy_context):
    """One ground truth per exposure (the bundled bag's moved second pair): a pair is scored against the
    latest truth stamped at or before it, none before the first."""
    from xdrr_ros.anatomy.vertebra import VertebraModel
    from xdrr_ros.nodes.session_monitor import SessionMonitor

    truth, *_ = small_case(64)
    monitor = SessionMonitor(context=rclpy_context)
    try:
        for stamp, shift in ((10.0, 0.0), (12.0, 3.0)):
            moved = []
            for lv, m in truth.items():
                pose = m.pose.copy()
                pose[:3, 3] += shift          # mm along every axis
                moved.append(VertebraModel(lv, None, m.landmarks_local, pose))
            monitor._on_truth(vertebrae_to_array_msg(moved, make_header("xray_world", stamp)))
        assert monitor.truth_landmarks_mm(9.0) == {}
        lv = LEVELS[0]
        for stamp, shift in ((10.0, 0.0), (11.0, 0.0), (12.0, 3.0), (30.0, 3.0)):
            np.testing.assert_allclose(monitor.truth_landmarks_mm(stamp)[lv],
                                       truth[lv].landmarks_world() + shift, atol=1e-6)
    finally:
        monitor.destroy_node()


def test_session_latency_runs_from_the_replays_publication_of_the_pair(rclpy_context):
    """Latency = the registrations' arrival - the replay's publication of the pair's last image when the
    replay's times are given (the monitor may hear a large image late), else - the monitor's own arrival."""
    from xdrr_msgs.msg import VertebraRegistrationArray

    from xdrr_ros.nodes.session_monitor import SessionMonitor

    monitor = SessionMonitor(context=rclpy_context)
    try:
        monitor.results[10.0] = (105.0, VertebraRegistrationArray())
        monitor.image_arrivals[10.0] = {"pa": 103.0, "lat": 104.0}
        monitor.stage_s.update({("translation_s", 10.0): 0.5, ("frame_s", 10.0): 2.0})
        sent = {("/xray/pa/image", 10_000_000_000): 101.0, ("/xray/lat/image", 10_000_000_000): 101.5,
                ("/xray/pa/image", 11_000_000_000): 110.0}
        (row,) = monitor.latencies(sent)
        assert row["latency_s"] == pytest.approx(3.5) and row["overhead_s"] == pytest.approx(1.0)
        assert monitor.latencies()[0]["latency_s"] == pytest.approx(1.0)
        assert monitor.latencies({("/xray/pa/image", 10_000_000_000): 101.0})[0]["latency_s"] == pytest.approx(1.0)
    finally:
        monitor.destroy_node()


def test_session_spine_landmark_rms_known_answer():
    """The session's spine figure: the landmark RMS of the regularised vertebrae against the exposure's
    truth, over the labels the truth has; None without truth."""
    from xdrr_msgs.msg import SpineReconstruction

    from xdrr_ros.anatomy.vertebra import VertebraModel
    from xdrr_ros.nodes.session import _spine_landmark_rms

    truth, *_ = small_case(64)
    shifted = []
    for lv, m in truth.items():
        pose = m.pose.copy()
        pose[:3, 3] += [3.0, 0.0, 4.0]           # 5 mm off, every landmark
        shifted.append(VertebraModel(lv, None, m.landmarks_local, pose))
    spine = SpineReconstruction(vertebrae=list(vertebrae_to_array_msg(shifted, make_header("xray_world")).vertebrae))
    truth_mm = {lv: m.landmarks_world() for lv, m in truth.items()}
    assert _spine_landmark_rms(spine, truth_mm) == pytest.approx(5.0, abs=1e-6)
    assert _spine_landmark_rms(spine, {LEVELS[0]: truth_mm[LEVELS[0]]}) == pytest.approx(5.0, abs=1e-6)
    assert _spine_landmark_rms(spine, {}) is None
