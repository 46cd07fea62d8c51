# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Square patches of a calibrated view centred on a world point: the per-vertebra crops of the translator (at
training and at run time), the ground-truth DRR patches and the registration targets all use this geometry.

A patch is described by the 3x3 transform A from full-image pixels to patch pixels; the patch's own view is
``view.with_patch_transform(A, size, size)``. The centre point projects onto the patch centre
((size - 1) / 2 in the pixel-centre convention), the patch spans ``field_mm`` at the centre's depth and may be
rotated in-plane by ``rotation_deg`` (counter-clockwise as displayed, v down). A vertebra's patch is centred
on its body centre (VBC) and its side is the body's largest dimension dilated to take in both neighbours
(:func:`vertebra_patch_field_mm`). With ``align=True`` it is also turned so that the vertebra's projected
cranial axis (its pose's Z) points up the patch (:func:`projected_axis_deg`): the translator's crops, so that
the network sees every vertebra upright whatever the scoliosis or kyphosis tilts it by in the image.
"""
from __future__ import annotations

import numpy as np

from .vertebra_frame import LEFT_PEDICLE, RIGHT_PEDICLE

#: Default dilation of a vertebra's body dimension: the patch then holds part of both neighbours.
DEFAULT_DILATION = 2.0


def pixels_per_mm(view, point):
    """Magnification at a world point: pixels per mm for a displacement along the detector's u axis."""
    point = np.asarray(point, dtype=float)
    _, rot, _ = view.krt()
    ends = view.project(np.stack([point - 0.5 * rot[0], point + 0.5 * rot[0]]))
    return float(np.linalg.norm(ends[1] - ends[0]))


def patch_transform(view, centre_world, size_px, field_mm, rotation_deg=0.0):
    """3x3 A mapping full-image pixels to the pixels of a ``size_px`` square patch that covers ``field_mm``
    (at the depth of ``centre_world``) centred on the projection of ``centre_world``, the patch content
    rotated by ``rotation_deg`` about its centre."""
    c = view.project(np.asarray(centre_world, dtype=float))
    s = size_px / (field_mm * pixels_per_mm(view, centre_world))
    half = (size_px - 1) / 2.0
    a = np.deg2rad(rotation_deg)
    rot = s * np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
    out = np.eye(3)
    out[:2, :2] = rot
    out[:2, 2] = half - rot @ c
    return out


def patch_views(views, centre_world, size_px=128, field_mm=100.0):
    """Patch views (``view.with_patch_transform``) of every full view around ``centre_world``."""
    return [v.with_patch_transform(patch_transform(v, centre_world, size_px, field_mm), size_px, size_px)
            for v in views]


def vertebra_dimensions(model):
    """(body width, body depth, body height) mm of a VertebraModel's outer mesh in its local frame (body =
    the outer mesh more than 3 mm anterior of the pedicle centre)."""
    v = model.mesh.outer
    lm = model.landmarks_local
    x_back = 0.5 * (lm[LEFT_PEDICLE, 0] + lm[RIGHT_PEDICLE, 0]) + 3.0
    body = v[v[:, 0] > x_back]
    return float(np.ptp(body[:, 1])), float(np.ptp(body[:, 0])), float(abs(lm[2, 2] - lm[3, 2]))


def vertebra_patch_field_mm(model, dilation=DEFAULT_DILATION):
    """Side (mm, at the VBC's depth) of ``model``'s patch: max(width, depth, 2 x height) x ``dilation``."""
    width, depth, height = vertebra_dimensions(model)
    return dilation * max(width, depth, 2.0 * height)


def projected_axis_deg(view, model):
    """In-plane rotation (deg, as :func:`patch_transform` takes it) that turns the projection of ``model``'s
    cranial axis (pose Z at its VBC) to point up the patch (-v)."""
    c = model.pose[:3, 3]
    z = model.pose[:3, 2] / np.linalg.norm(model.pose[:3, 2])
    du, dv = np.diff(view.project(np.stack([c, c + 10.0 * z])), axis=0)[0]
    return float(np.degrees(np.arctan2(du, -dv)))


def vertebra_patch_transform(view, model, size=256, dilation=DEFAULT_DILATION, shift_mm=(0.0, 0.0, 0.0),
                             scale=1.0, rotation_deg=0.0, align=False):
    """(A (3x3), side_px) of the patch of ``model`` (VertebraModel, world pose) in ``view``: centred on its
    VBC moved by ``shift_mm`` (world), field ``vertebra_patch_field_mm * scale``, rotated in-plane by
    ``rotation_deg`` (plus :func:`projected_axis_deg` with ``align``)."""
    field_mm = vertebra_patch_field_mm(model, dilation) * scale
    centre = model.pose[:3, 3] + np.asarray(shift_mm, float)
    if align:
        rotation_deg = rotation_deg + projected_axis_deg(view, model)
    a = patch_transform(view, centre, size, field_mm, rotation_deg)
    return a, field_mm * pixels_per_mm(view, centre)
