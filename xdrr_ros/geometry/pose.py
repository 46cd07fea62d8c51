# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Pose parametrisations (paper Eq. 5): the vector v = [t (mm), r (deg), s] <-> 4x4 matrix <-> ROS pose.

Euler convention: ``R(r) = Rz(rz) @ Ry(ry) @ Rx(rx)`` (rotate about x, then y, then z of the fixed frame),
angles in degrees. A pose matrix maps the vertebra's local frame to the world: ``X_world = s R x_local + t``.
ROS poses are (position in metres, quaternion x, y, z, w), unit scale only; no ROS import here.
"""
from __future__ import annotations

import numpy as np

from .units import MM_PER_M


def _axis_rotation(angle_rad, axis):
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    out = np.zeros(np.shape(angle_rad) + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[..., axis, axis] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., i, j] = -s
    out[..., j, i] = s
    return out


def euler_to_matrix(r_deg):
    """Euler angles (..., 3) in degrees -> rotation matrices (..., 3, 3), R = Rz Ry Rx."""
    r = np.deg2rad(np.asarray(r_deg, dtype=float))
    return _axis_rotation(r[..., 2], 2) @ _axis_rotation(r[..., 1], 1) @ _axis_rotation(r[..., 0], 0)


def matrix_to_euler(rot):
    """Rotation matrices (..., 3, 3) -> Euler angles (..., 3) in degrees (inverse of euler_to_matrix;
    ry in [-90, 90])."""
    m = np.asarray(rot, dtype=float)
    ry = np.arcsin(np.clip(-m[..., 2, 0], -1.0, 1.0))
    rx = np.arctan2(m[..., 2, 1], m[..., 2, 2])
    rz = np.arctan2(m[..., 1, 0], m[..., 0, 0])
    return np.rad2deg(np.stack([rx, ry, rz], axis=-1))


def pose_vector_to_matrix(v):
    """v = [tx, ty, tz (mm), rx, ry, rz (deg)] or with a 7th entry, the uniform scale s -> (..., 4, 4)."""
    v = np.asarray(v, dtype=float)
    scale = v[..., 6] if v.shape[-1] > 6 else np.ones(v.shape[:-1])
    out = np.zeros(v.shape[:-1] + (4, 4))
    out[..., :3, :3] = euler_to_matrix(v[..., 3:6]) * scale[..., None, None]
    out[..., :3, 3] = v[..., :3]
    out[..., 3, 3] = 1.0
    return out


def matrix_to_pose_vector(t):
    """(..., 4, 4) similarity transform -> [tx, ty, tz, rx, ry, rz, s] (mm, deg, unitless)."""
    t = np.asarray(t, dtype=float)
    lin = t[..., :3, :3]
    scale = np.cbrt(np.linalg.det(lin))
    rot = lin / scale[..., None, None]
    return np.concatenate([t[..., :3, 3], matrix_to_euler(rot), scale[..., None]], axis=-1)


def quaternion_from_matrix(rot):
    """Rotation matrix (3, 3) -> unit quaternion (x, y, z, w) with w >= 0."""
    m = np.asarray(rot, dtype=float)
    tr = np.trace(m)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
        q[i] = 0.25 * s
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
    q = np.asarray(q)
    q /= np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def matrix_from_quaternion(q_xyzw):
    """Quaternion (x, y, z, w) (normalised here) -> rotation matrix (3, 3)."""
    x, y, z, w = np.asarray(q_xyzw, dtype=float) / np.linalg.norm(q_xyzw)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_ros_pose(t_mm):
    """4x4 rigid transform (mm) -> (position (3,) in metres, quaternion (x, y, z, w)).

    Raises ValueError when the transform carries a scale or shear: a ROS Pose cannot hold it (the vertebra
    message carries the scale separately, see :func:`split_scale`)."""
    t = np.asarray(t_mm, dtype=float)
    rot = t[:3, :3]
    if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-6) or np.linalg.det(rot) <= 0:
        raise ValueError("not a proper rigid transform; split the scale off first")
    return t[:3, 3] / MM_PER_M, quaternion_from_matrix(rot)


def ros_pose_to_matrix(position_m, q_xyzw):
    """(position in metres, quaternion x, y, z, w) -> 4x4 rigid transform in mm."""
    out = np.eye(4)
    out[:3, :3] = matrix_from_quaternion(q_xyzw)
    out[:3, 3] = np.asarray(position_m, dtype=float) * MM_PER_M
    return out


def split_scale(t):
    """Similarity transform -> (rigid 4x4, uniform scale)."""
    t = np.asarray(t, dtype=float)
    scale = float(np.cbrt(np.linalg.det(t[:3, :3])))
    rigid = t.copy()
    rigid[:3, :3] /= scale
    return rigid, scale


def invert_rigid(t):
    """Inverse of a 4x4 rigid transform."""
    t = np.asarray(t, dtype=float)
    out = np.eye(4)
    out[:3, :3] = t[:3, :3].T
    out[:3, 3] = -t[:3, :3].T @ t[:3, 3]
    return out


def apply_transform(t, points):
    """Apply (..., 4, 4) transforms to points (..., N, 3)."""
    t = np.asarray(t, dtype=float)
    return np.asarray(points, dtype=float) @ np.swapaxes(t[..., :3, :3], -1, -2) + t[..., None, :3, 3]
