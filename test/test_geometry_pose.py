# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Pose parametrisation round trips (paper Eq. 5) and the ROS pose boundary (metres, quaternions)."""
import numpy as np
import pytest

from xdrr_ros.geometry.pose import (apply_transform, euler_to_matrix, invert_rigid, matrix_from_quaternion,
                                    matrix_to_euler, matrix_to_pose_vector, matrix_to_ros_pose,
                                    pose_vector_to_matrix, quaternion_from_matrix, ros_pose_to_matrix,
                                    split_scale)


def test_euler_convention_is_rz_ry_rx():
    # Rotating x by 90 deg about z gives y; the x-rotation applies first.
    np.testing.assert_allclose(euler_to_matrix([0, 0, 90]) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    r = euler_to_matrix([90, 0, 90])
    # Rx(90) takes y to z, then Rz(90) leaves z: so y -> z.
    np.testing.assert_allclose(r @ [0, 1, 0], [0, 0, 1], atol=1e-12)


def test_vector_matrix_round_trip_random():
    rng = np.random.default_rng(0)
    v = np.column_stack([rng.uniform(-50, 50, (200, 3)), rng.uniform(-170, 170, (200, 1)),
                         rng.uniform(-85, 85, (200, 1)), rng.uniform(-170, 170, (200, 1)),
                         rng.uniform(0.8, 1.2, (200, 1))])
    t = pose_vector_to_matrix(v)
    np.testing.assert_allclose(matrix_to_pose_vector(t), v, atol=1e-9)
    np.testing.assert_allclose(matrix_to_euler(euler_to_matrix(v[:, 3:6])), v[:, 3:6], atol=1e-9)


def test_known_vector_to_matrix():
    t = pose_vector_to_matrix([10, -20, 30, 0, 0, 90, 2.0])
    # s R x + t for x = (1, 0, 0): R takes x to y, scale 2.
    np.testing.assert_allclose(apply_transform(t, [[1, 0, 0]]), [[10, -18, 30]], atol=1e-12)


def test_ros_pose_round_trip_units_and_quaternion():
    t = pose_vector_to_matrix([100.0, -250.0, 42.0, 0, 0, 90])
    position_m, q = matrix_to_ros_pose(t)
    np.testing.assert_allclose(position_m, [0.1, -0.25, 0.042])
    np.testing.assert_allclose(q, [0, 0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-12)
    np.testing.assert_allclose(ros_pose_to_matrix(position_m, q), t, atol=1e-12)


def test_quaternion_round_trip_all_branches():
    rng = np.random.default_rng(1)
    angles = np.vstack([rng.uniform(-180, 180, (500, 3)), [[180, 0, 0], [0, 180, 0], [0, 0, 180]]])
    for r in euler_to_matrix(angles):
        q = quaternion_from_matrix(r)
        assert q[3] >= 0 and abs(np.linalg.norm(q) - 1) < 1e-12
        np.testing.assert_allclose(matrix_from_quaternion(q), r, atol=1e-9)


def test_ros_pose_rejects_scaled_transform_and_split_scale_recovers_it():
    t = pose_vector_to_matrix([1, 2, 3, 10, 20, 30, 1.1])
    with pytest.raises(ValueError):
        matrix_to_ros_pose(t)
    rigid, scale = split_scale(t)
    assert scale == pytest.approx(1.1)
    np.testing.assert_allclose(rigid, pose_vector_to_matrix([1, 2, 3, 10, 20, 30]), atol=1e-12)


def test_invert_rigid():
    t = pose_vector_to_matrix([5, 6, 7, 30, -40, 50])
    np.testing.assert_allclose(invert_rigid(t) @ t, np.eye(4), atol=1e-12)
