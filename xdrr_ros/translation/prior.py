# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The shape-prior input of a prior-guided translator.

Beside the X-ray patch, such a translator sees what the pipeline already believes before it translates: the
mesh DRRs (Eq. 2, mm) of the *initial* models of the superior, middle and inferior vertebrae (the levels'
mean shapes at their initial poses, off by several mm and degrees), rendered with the patch's own view. It
learns to move and reshape them to where the X-ray shows the vertebrae, instead of drawing a vertebra shape
from memory (the shape memorisation that limits the plain translator at levels held out of training).

In training, the prior of each channel is the level's template (the undeformed CT: the mean shape) at the
ground-truth pose displaced about the vertebra's own frame by U[-shift, shift] mm and U[-rotation,
rotation] deg per axis (:func:`displaced_prior`; each vertebra independently, :data:`PRIOR_SHIFT_MM` /
:data:`PRIOR_ROTATION_DEG`: the starts of Table III, wider than the pipeline's initial solution), and the
patch is cropped about the displaced middle one, as at run time. Channels of absent neighbours are zero,
as in the targets. The network sees each channel as :func:`~xdrr_ros.translation.training.to_network`.
"""
from __future__ import annotations

import numpy as np

from ..anatomy.labels import neighbours
from ..anatomy.vertebra import VertebraModel

PRIOR_CHANNELS = 3
PRIOR_SHIFT_MM = 5.0
PRIOR_ROTATION_DEG = 10.0


def trio(level, models):
    """[superior, level, inferior] labels, None where ``models`` does not hold one."""
    up, down = neighbours(level)
    return [x if x in models else None for x in (up, level, down)]


def displaced_prior(template, pose, rng, shift_mm=PRIOR_SHIFT_MM, rotation_deg=PRIOR_ROTATION_DEG):
    """``template`` (the level's mean shape) at ``pose`` displaced about its own frame by a seeded U[-shift,
    shift] mm, U[-rotation, rotation] deg per axis."""
    from ..geometry.pose import pose_vector_to_matrix

    dv = np.r_[rng.uniform(-shift_mm, shift_mm, 3), rng.uniform(-rotation_deg, rotation_deg, 3)]
    return VertebraModel(template.label, template.mesh, template.landmarks_local, pose @ pose_vector_to_matrix(dv))


def level_drrs(renderer, patch_view, labels, models, key=str):
    """{label: (S, S) float32 mm}: the DRRs of ``models`` ({label: VertebraModel, world pose}) of ``labels``
    (None skipped) in ``patch_view``, in one render call; ``renderer`` holds each mesh under ``key(label)``."""
    drawn = [x for x in labels if x is not None]
    renderer.set_views([patch_view])
    imgs = renderer.render_objects([(key(x), models[x].pose[None]) for x in drawn], combine="channels")[0, 0]
    return dict(zip(drawn, imgs))


def trio_channels(images, labels, shape):
    """(3, H, W) float32: ``images`` {label: (H, W)} of the superior / middle / inferior ``labels`` (a
    :func:`trio`), zeros where a label is None."""
    out = np.zeros((PRIOR_CHANNELS,) + tuple(shape), np.float32)
    for c, x in enumerate(labels):
        if x is not None:
            out[c] = images[x]
    return out


def prior_patch(renderer, patch_view, level, models, key=str):
    """(3, S, S) float32 mm: the DRRs of the superior / middle / inferior ``models`` ({label: VertebraModel,
    world pose}) in ``patch_view`` (S x S); ``renderer`` holds each model's mesh under ``key(label)``."""
    labels = trio(level, models)
    return trio_channels(level_drrs(renderer, patch_view, labels, models, key), labels,
                         (patch_view.height, patch_view.width))
