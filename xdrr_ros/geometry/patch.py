# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Square patches of a calibrated view centred on a world point (the per-vertebra crops of the translator,
the ground-truth DRR patches and the registration targets all use this geometry).

A patch is described by the 3x3 transform A from full-image pixels to patch pixels; the patch's own view is
``view.with_patch_transform(A, size, size)``. The centre point projects onto the patch centre
((size - 1) / 2 in the pixel-centre convention) and the patch spans ``field_mm`` at the centre's depth.
"""
from __future__ import annotations

import numpy as np


def pixels_per_mm(view, point):
    """Magnification at a world point: pixels per mm for a displacement along the detector's u axis."""
    point = np.asarray(point, dtype=float)
    _, rot, _ = view.krt()
    ends = view.project(np.stack([point - 0.5 * rot[0], point + 0.5 * rot[0]]))
    return float(np.linalg.norm(ends[1] - ends[0]))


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
