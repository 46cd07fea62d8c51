# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Synthetic spines with prescribed orientations, for tests with known clinical answers."""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from .model import R_BASE


def pose_from_angles(centre, frontal_deg, sagittal_deg, axial_deg, scale=1.0):
    """4x4 pose whose rotation is ``R_Y(frontal) R_X(sagittal) R_Z(axial) R_BASE`` (world axes; the Cardan
    sequence of :mod:`xdrr_ros.spine.clinical`) at ``centre``."""
    out = np.eye(4)
    rot = Rotation.from_euler("YXZ", [frontal_deg, sagittal_deg, axial_deg], degrees=True).as_matrix()
    out[:3, :3] = scale * rot @ R_BASE
    out[:3, 3] = centre
    return out


def synthetic_spine(levels, frontal_deg, sagittal_deg, axial_deg, spacing_mm=25.0, origin=(0.0, 0.0, 0.0)):
    """{label: pose} of ``levels`` (cranial -> caudal) with the given per-level angles (dicts or sequences,
    deg); body centres chained along each upper vertebra's -Z by ``spacing_mm`` from ``origin`` (the first)."""
    def get(v, i, lv):
        return float(v[lv] if isinstance(v, dict) else v[i])

    out, c = {}, np.asarray(origin, float)
    for i, lv in enumerate(levels):
        out[lv] = pose_from_angles(c, get(frontal_deg, i, lv), get(sagittal_deg, i, lv), get(axial_deg, i, lv))
        c = c - spacing_mm * out[lv][:3, 2]
    return out
