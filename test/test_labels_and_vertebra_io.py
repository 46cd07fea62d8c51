# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Vertebra labels and the vertebra JSON round trip (mm and metres)."""
import numpy as np
import pytest

from xdrr_ros.anatomy.labels import LEVELS, UnknownVertebraError, neighbours, sort_cranial_to_caudal
from xdrr_ros.anatomy.vertebra_io import dump_vertebrae, load_vertebrae, vertebra_record
from xdrr_ros.geometry.pose import pose_vector_to_matrix


def test_levels_and_neighbours():
    assert len(LEVELS) == 25 and LEVELS[7] == "T1" and LEVELS[-1] == "S1"
    assert neighbours("T12") == ("T11", "L1")
    assert neighbours("C1") == (None, "C2")
    assert sort_cranial_to_caudal(["L1", "T8", "C7"]) == ["C7", "T8", "L1"]
    with pytest.raises(UnknownVertebraError):
        neighbours("T13")


def test_json_round_trip(tmp_path):
    pose = pose_vector_to_matrix([10, 20, 30, 0, 0, 90, 1.05])
    lm = np.array([[1.0, 2, 3], [4, 5, 6], [7, 8, 9], [1, 1, 1]])
    path = tmp_path / "gt.json"
    dump_vertebrae([vertebra_record("L1", pose, lm), vertebra_record("T8", np.eye(4), lm)], path)
    frame, recs, doc = load_vertebrae(path)
    assert frame == "xray_world" and [v["label"] for v in doc["vertebrae"]] == ["T8", "L1"]
    np.testing.assert_allclose(recs["L1"]["pose_mm"], pose)
    assert recs["L1"]["scale"] == pytest.approx(1.05)
    np.testing.assert_allclose(recs["L1"]["position_m"], [0.01, 0.02, 0.03])
    np.testing.assert_allclose(recs["L1"]["landmarks_m"], recs["L1"]["landmarks_mm"] / 1000)
