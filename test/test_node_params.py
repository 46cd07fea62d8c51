# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The nodes' parameter files (config/*.yaml) load into the nodes; every parameter has a description and
numeric ones a range; the bundled bag is small, readable and from a non-training seed."""
from __future__ import annotations

import pathlib

import pytest
import yaml
from rclpy.context import Context

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("module,cls,config", [
    ("xdrr_ros.nodes.registration_node", "RegistrationNode", "registration.yaml"),
    ("xdrr_ros.nodes.translator_node", "TranslatorNode", "translator.yaml"),
    ("xdrr_ros.nodes.spine_model_node", "SpineModelNode", "spine_model.yaml"),
])
def test_parameter_file_loads(module, cls, config):
    import importlib

    import rclpy

    node_cls = getattr(importlib.import_module(module), cls)
    ctx = Context()
    rclpy.init(context=ctx, args=["x", "--ros-args", "--params-file", str(ROOT / "config" / config),
                                  "-p", "autostart:=false"])
    try:
        node = node_cls(context=ctx)
        want = yaml.safe_load((ROOT / "config" / config).read_text())[node.get_name()]["ros__parameters"]
        for name, value in want.items():
            if name != "autostart":
                got = node.get_parameter(name).value
                assert (list(got) == value) if isinstance(value, list) else got == pytest.approx(value), name
        for name in want:
            d = node.describe_parameters([name])[0]
            assert d.description, name
            if isinstance(want[name], (int, float)) and not isinstance(want[name], bool):
                assert d.integer_range or d.floating_point_range, name
        assert node._state_machine.current_state[1] == "unconfigured"   # autostart false: stays unconfigured
        node.destroy_node()
    finally:
        ctx.try_shutdown()


def test_bundled_bag():
    from xdrr_ros.translation.dataset import TRAIN_SEEDS, VALIDATION_SEEDS

    folder = ROOT / "bags" / "phantom_seed7"
    meta = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    size = sum(f.stat().st_size for f in folder.iterdir())
    assert size <= 10 * 1024 * 1024
    assert 7 not in TRAIN_SEEDS and 7 not in VALIDATION_SEEDS
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert counts["/xray/pa/image"] == counts["/xray/lat/camera_info"] == 2 and counts["/xdrr/initial_models"] == 1


def test_bundled_bag_second_pair_is_a_moved_exposure():
    """The bundled bag's second pair is a new exposure after the patient moved: its own ground truth, stamped
    like the pair, a few mm from the first, and different images through the same calibration."""
    import numpy as np
    from test_mcap import read_with_rosbags

    msgs = read_with_rosbags(ROOT / "bags" / "phantom_seed7")

    def stamp(m):
        return m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec

    truths = [m for t, _, _, m in msgs if t == "/xdrr/ground_truth"]
    images = [m for t, _, _, m in msgs if t == "/xray/pa/image"]
    infos = [m for t, _, _, m in msgs if t == "/xray/lat/camera_info"]
    assert len(truths) == 2 and stamp(truths[1]) == stamp(images[1]) > stamp(images[0]) > stamp(truths[0])
    shift_mm = [1000.0 * np.linalg.norm([a.x - b.x, a.y - b.y, a.z - b.z])
                for va, vb in zip(truths[0].vertebrae, truths[1].vertebrae) for a, b in zip(va.landmarks, vb.landmarks)]
    assert 0.5 < np.median(shift_mm) and max(shift_mm) < 10.0
    assert not np.array_equal(images[0].data, images[1].data)
    np.testing.assert_array_equal(infos[0].p, infos[1].p)


def test_bundled_bag_initial_models_are_the_spine_nodes_of_its_detections():
    """The bag's initial models are what the spine node makes of the bag's body-centre detections, which lie
    within a few SD (2 mm per axis) of the first exposure's true body centres."""
    import numpy as np
    from test_mcap import read_with_rosbags

    from xdrr_ros.geometry.vertebra_frame import body_centre
    from xdrr_ros.nodes.conversions import landmarks_mm, msg_to_vertebra
    from xdrr_ros.nodes.spine_model_node import DEFAULT_LEVELS, SpineCore

    msgs = {t: m for t, _, _, m in reversed(read_with_rosbags(ROOT / "bags" / "phantom_seed7"))}   # the first
    centres = {lv: 1000.0 * np.array([p.position.x, p.position.y, p.position.z])
               for lv, p in zip(DEFAULT_LEVELS, msgs["/xdrr/body_centres"].poses)}
    truth = {v.label: body_centre(landmarks_mm(v)) for v in msgs["/xdrr/ground_truth"].vertebrae}
    errors = np.array([centres[lv] - truth[lv] for lv in DEFAULT_LEVELS])
    assert 0.5 < errors.std() < 4.0 and np.abs(errors).max() < 4 * 2.0
    expected = SpineCore().initial_models(centres)
    got = {v.label: msg_to_vertebra(v) for v in msgs["/xdrr/initial_models"].vertebrae}
    assert list(got) == DEFAULT_LEVELS
    for lv in DEFAULT_LEVELS:
        np.testing.assert_allclose(got[lv].pose, expected[lv].pose, atol=1e-6)


def test_phantom_bag_with_repeated_exposures(tmp_path):
    """``xdrr bag phantom --repeat-exposure``: every pair repeats the first exposure (the same images and
    calibration, one ground truth), pairs ``--period`` s apart from 1 s after the start."""
    import numpy as np
    from test_mcap import read_with_rosbags

    from xdrr_ros.nodes.phantom_bag import T0_NS, write_bag

    write_bag(tmp_path / "bag", seed=7, cobb=35.0, pairs=2, period=3.0, repeat_exposure=True)
    msgs = read_with_rosbags(tmp_path / "bag")

    def stamp(m):
        return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec - T0_NS

    assert [t for t, _, _, _ in msgs].count("/xdrr/ground_truth") == 1
    for view in ("pa", "lat"):
        images = [m for t, _, _, m in msgs if t == f"/xray/{view}/image"]
        infos = [m for t, _, _, m in msgs if t == f"/xray/{view}/camera_info"]
        assert [stamp(m) for m in images] == [stamp(m) for m in infos] == [1_000_000_000, 4_000_000_000]
        np.testing.assert_array_equal(images[0].data, images[1].data)
        np.testing.assert_array_equal(infos[0].p, infos[1].p)
