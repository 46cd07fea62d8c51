# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Vertebra local frame from the four landmarks (paper Eq. 6-8)."""
import numpy as np
import pytest

from xdrr_ros.geometry.pose import apply_transform, pose_vector_to_matrix
from xdrr_ros.geometry.vertebra_frame import body_centre, vertebra_frame

# Hand-built vertebra in LPS (x left, y posterior, z superior): body centre at (0, 0, 100), pedicles 20 mm
# posterior, endplates 10 mm above and below.
LANDMARKS = np.array([[12.0, 20.0, 101.0],   # left pedicle
                      [-12.0, 20.0, 101.0],  # right pedicle
                      [0.0, 0.0, 110.0],     # superior endplate centre
                      [0.0, 0.0, 90.0]])     # inferior endplate centre


def test_hand_computed_frame():
    f = vertebra_frame(LANDMARKS)
    np.testing.assert_allclose(f[:3, 3], [0, 0, 100])
    np.testing.assert_allclose(f[:3, 2], [0, 0, 1])   # Z cranial
    # VBC - PC = (0, -20, -1) / |.|; Y = Z x that = (20, 0, 0)/|.| -> +x = patient left.
    np.testing.assert_allclose(f[:3, 1], [1, 0, 0])
    np.testing.assert_allclose(f[:3, 0], [0, -1, 0])  # X = Y x Z = anterior (-y in LPS)
    np.testing.assert_allclose(body_centre(LANDMARKS), [0, 0, 100])


def test_frame_orthonormal_right_handed_and_equivariant():
    rng = np.random.default_rng(3)
    for _ in range(20):
        t = pose_vector_to_matrix(np.concatenate([rng.uniform(-50, 50, 3), rng.uniform(-60, 60, 3)]))
        f = vertebra_frame(apply_transform(t, LANDMARKS + rng.normal(0, 0.5, LANDMARKS.shape)))
        rot = f[:3, :3]
        np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)
        assert np.linalg.det(rot) == pytest.approx(1.0)
    t = pose_vector_to_matrix([5, -7, 9, 10, 20, 30])
    np.testing.assert_allclose(vertebra_frame(apply_transform(t, LANDMARKS)), t @ vertebra_frame(LANDMARKS),
                               atol=1e-12)


def test_degenerate_landmarks_rejected():
    with pytest.raises(ValueError):
        vertebra_frame(np.zeros((4, 3)))
    with pytest.raises(ValueError):
        vertebra_frame(LANDMARKS[:3])
