# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Ground-truth DRR patches (paper Sec. III.C, Fig. 5): per vertebra and view a 3-channel patch (superior,
middle, inferior vertebra, each isolated on a black background) rendered from the ground-truth two-layer
meshes with paper Eq. 2 (:class:`xdrr_ros.drr.renderer.MeshDRRRenderer`).

Patch transform A (3x3, full-image pixels -> patch pixels), axis-aligned: centred on the projected VBC,
side ``side_mm = dilation * max(body width, body depth, 2 * body height)`` of the vertebra (body = the outer
mesh anterior of the pedicles; the default dilation 2.0 takes in the adjacent bodies), converted to pixels at
the VBC's magnification, resampled to ``size`` x ``size`` (:mod:`xdrr_ros.geometry.patch`). The patch view is
``view.with_patch_transform(A, size, size)``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..anatomy.labels import neighbours
from ..geometry.patch import patch_transform as geometry_patch_transform
from ..geometry.patch import pixels_per_mm
from ..geometry.vertebra_frame import LEFT_PEDICLE, RIGHT_PEDICLE


@dataclass
class GroundTruthPatch:
    """``image`` (3, size, size) float32 (channels: superior, middle, inferior; zeros where that neighbour is
    absent), ``a`` (3x3 full px -> patch px), ``view`` (the patch ProjectionModel), ``labels`` (3 names or
    None)."""

    image: np.ndarray
    a: np.ndarray
    view: object
    labels: tuple


def vertebra_dimensions(model):
    """(body width, body depth, body height) mm of a VertebraModel's outer mesh in its local frame."""
    v = model.mesh.outer
    lm = model.landmarks_local
    x_back = 0.5 * (lm[LEFT_PEDICLE, 0] + lm[RIGHT_PEDICLE, 0]) + 3.0
    body = v[v[:, 0] > x_back]
    width = np.ptp(body[:, 1])
    depth = np.ptp(body[:, 0])
    height = abs(lm[2, 2] - lm[3, 2])
    return float(width), float(depth), float(height)


def patch_field_mm(model, dilation=2.0):
    """Side (mm, at the VBC's depth) of the patch of ``model``: the body dimension dilated by ``dilation``."""
    width, depth, height = vertebra_dimensions(model)
    return dilation * max(width, depth, 2.0 * height)


def patch_transform(view, model, size=256, dilation=2.0):
    """(A (3x3), side_px) of the patch of ``model`` (VertebraModel, world pose) in ``view``."""
    field_mm = patch_field_mm(model, dilation)
    vbc = model.pose[:3, 3]
    return geometry_patch_transform(view, vbc, size, field_mm), field_mm * pixels_per_mm(view, vbc)


def ground_truth_patches(models, views, levels=None, size=256, dilation=2.0, renderer=None):
    """{level: {view name: GroundTruthPatch}} for ``levels`` (default all of ``models``); ``models``
    {level: VertebraModel} at their ground-truth poses, ``views`` {name: ProjectionModel}."""
    from ..drr.renderer import MeshDRRRenderer

    names = list(views)
    levels = list(models) if levels is None else list(levels)
    first = {n: views[n].with_patch_transform(np.eye(3), size, size) for n in names}
    r = renderer or MeshDRRRenderer([first[n] for n in names])
    for lv, m in models.items():
        r.add_object(lv, m.mesh)
    out = {}
    for lv in levels:
        up, down = neighbours(lv)
        trio = (up if up in models else None, lv, down if down in models else None)
        per_view = {}
        transforms = {n: patch_transform(views[n], models[lv], size, dilation)[0] for n in names}
        pviews = [views[n].with_patch_transform(transforms[n], size, size) for n in names]
        r.set_views(pviews)
        present = [x for x in trio if x is not None]
        imgs = r.render_objects([(x, models[x].pose[None]) for x in present], combine="channels")[0]
        for vi, n in enumerate(names):
            img = np.zeros((3, size, size), np.float32)
            for ci, x in enumerate(trio):
                if x is not None:
                    img[ci] = imgs[vi, present.index(x)]
            per_view[n] = GroundTruthPatch(img, transforms[n], pviews[vi], trio)
        out[lv] = per_view
    return out
