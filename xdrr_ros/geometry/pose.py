# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Pose parametrisations (paper Eq. 5): the vector v = [t (mm), r (deg), s] <-> 4x4 matrix <-> ROS pose.

Euler convention: ``R(r) = Rz(rz) @ Ry(ry) @ Rx(rx)`` (rotate about x, then y, then z of the fixed frame),
angles in degrees. A pose matrix maps the vertebra's local frame to the world: ``X_world = s R x_local + t``.
ROS poses are (position in metres, quaternion x, y, z, w), unit scale only; no ROS import here. The
conversions are ``scipy.spatial.transform.Rotation`` (extrinsic "xyz" = Rz Ry Rx, scalar-last quaternions).
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from .units import MM_PER_M


def euler_to_matrix(r_deg):
    """Euler angles (..., 3) in degrees -> rotation matrices (..., 3, 3), R = Rz Ry Rx (extrinsic x, y, z)."""
    r = np.asarray(r_deg, dtype=float)
    return Rotation.from_euler("xyz", r.reshape(-1, 3), degrees=True).as_matrix().reshape(r.shape + (3,))


def matrix_to_euler(rot):
    """Rotation matrices (..., 3, 3) -> Euler angles (..., 3) in degrees (inverse of euler_to_matrix;
    ry in [-90, 90])."""
    m = np.asarray(rot, dtype=float)
    return Rotation.from_matrix(m.reshape(-1, 3, 3)).as_euler("xyz", degrees=True).reshape(m.shape[:-1])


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
    q = Rotation.from_matrix(np.asarray(rot, dtype=float)).as_quat()
    return q if q[3] >= 0 else -q


def matrix_from_quaternion(q_xyzw):
    """Quaternion (x, y, z, w) (normalised here) -> rotation matrix (3, 3)."""
    return Rotation.from_quat(np.asarray(q_xyzw, dtype=float)).as_matrix()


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
