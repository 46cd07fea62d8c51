# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Per-vertebra patch views: a square patch of a full calibrated view centred on a world point."""
from __future__ import annotations

import numpy as np


def pixels_per_mm(view, point):
    """Magnified pixel density (pixels per mm) at a world point, for displacements normal to the ray."""
    point = np.asarray(point, dtype=float)
    axis = view.principal_axis()
    e = np.cross(axis, [0.0, 0.0, 1.0])
    if np.linalg.norm(e) < 1e-6:
        e = np.cross(axis, [1.0, 0.0, 0.0])
    e /= np.linalg.norm(e)
    return float(np.linalg.norm(view.project(point + e) - view.project(point)))


def patch_transform(view, centre_world, size_px, field_mm):
    """3x3 A mapping full-image pixels to the pixels of a ``size_px`` square patch that covers ``field_mm``
    (at the depth of ``centre_world``) centred on the projection of ``centre_world``."""
    c = view.project(np.asarray(centre_world, dtype=float))
    s = size_px / (field_mm * pixels_per_mm(view, centre_world))
    half = (size_px - 1) / 2.0
    return np.array([[s, 0.0, half - s * c[0]], [0.0, s, half - s * c[1]], [0.0, 0.0, 1.0]])


def patch_views(views, centre_world, size_px=128, field_mm=100.0):
    """Patch views (``view.with_patch_transform``) of every full view around ``centre_world``."""
    return [v.with_patch_transform(patch_transform(v, centre_world, size_px, field_mm), size_px, size_px)
            for v in views]
