# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Ground-truth DRR patches (paper Sec. III.C, Fig. 5): per vertebra and view a 3-channel patch (superior,
middle, inferior vertebra, each isolated on a black background) rendered from the ground-truth two-layer
meshes with paper Eq. 2 (:class:`xdrr_ros.drr.renderer.MeshDRRRenderer`).

Patch transform A (3x3, full-image pixels -> patch pixels): :func:`xdrr_ros.geometry.patch.vertebra_patch_transform`,
the geometry the translator crops with (centred on the projected VBC, side = the body's largest dimension
dilated to take in the adjacent bodies). The patch view is ``view.with_patch_transform(A, size, size)``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..anatomy.labels import neighbours
from ..geometry.patch import DEFAULT_DILATION, vertebra_patch_transform


@dataclass
class GroundTruthPatch:
    """``image`` (3, size, size) float32 (channels: superior, middle, inferior; zeros where that neighbour is
    absent), ``a`` (3x3 full px -> patch px), ``view`` (the patch ProjectionModel), ``labels`` (3 names or
    None)."""

    image: np.ndarray
    a: np.ndarray
    view: object
    labels: tuple


def ground_truth_patches(models, views, levels=None, size=256, dilation=DEFAULT_DILATION, renderer=None):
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
        transforms = {n: vertebra_patch_transform(views[n], models[lv], size, dilation)[0] for n in names}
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
