# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Unit conversions. The core works in millimetres and degrees (as the paper); ROS interfaces use metres and
radians / quaternions (REP-103). Convert only at that boundary."""
import numpy as np

MM_PER_M = 1000.0


def mm_to_m(x):
    """Millimetres to metres."""
    return np.asarray(x, dtype=float) / MM_PER_M


def m_to_mm(x):
    """Metres to millimetres."""
    return np.asarray(x, dtype=float) * MM_PER_M


def projection_mm_to_m(p_mm):
    """A 3x4 projection acting on world points in mm -> the same projection acting on points in metres."""
    return np.asarray(p_mm, dtype=float) @ np.diag([MM_PER_M, MM_PER_M, MM_PER_M, 1.0])


def projection_m_to_mm(p_m):
    """A 3x4 projection acting on world points in metres -> the same projection acting on points in mm."""
    return np.asarray(p_m, dtype=float) @ np.diag([1.0 / MM_PER_M, 1.0 / MM_PER_M, 1.0 / MM_PER_M, 1.0])


def transform_mm_to_m(t_mm):
    """A 4x4 rigid transform with translation in mm -> the same transform with translation in metres."""
    t = np.array(t_mm, dtype=float)
    t[:3, 3] /= MM_PER_M
    return t


def transform_m_to_mm(t_m):
    """A 4x4 rigid transform with translation in metres -> the same transform with translation in mm."""
    t = np.array(t_m, dtype=float)
    t[:3, 3] *= MM_PER_M
    return t
