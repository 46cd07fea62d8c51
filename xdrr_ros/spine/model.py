# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The spine model: a chain of vertebra poses (body centres + orientations) with inter-vertebral statistics.

A spine state is ``{label: 4x4 pose}`` (local -> world mm, may carry the uniform scale s), cranial -> caudal.
Between consecutive levels i (upper) and i+1 (lower) the model holds the relative transform
``M_i = T_i^-1 T_{i+1}`` (rigid parts) of the template CT as its mean, with standard deviations:

* relative rotation, per local axis (X anterior: lateral bending, Y left: flexion-extension, Z cranial:
  axial rotation): half the representative segmental range of motion of White & Panjabi (Clinical
  Biomechanics of the Spine, 2nd ed. 1990): upper thoracic lateral bending 6 deg, flexion-extension 4-6 deg,
  axial rotation 8-9 deg; T10-L1 8-9 / 12 / 2 deg; lumbar 6 / 12-17 / 2 deg; floored at 1.5 deg (an
  assumption: ranges are motion limits, not population spreads; see :data:`ROTATION_SD_DEG`; the
  regularisation widens lateral bending for a deformed spine,
  :data:`~xdrr_ros.spine.regularisation.DEFORMITY_SD_SCALE`);
* relative translation (the lower body centre seen in the upper vertebra's frame, per axis, divided by the
  spine's scale): :data:`TRANSLATION_SD_MM`, 2 mm along the axis and 2.5 mm across: an assumption (not a
  literature table), of the order of the inter-subject spread of disc height and of segmental shear.

Sizes per level (body width, depth, height of the CT template, mm) are kept for reference and for the patient
scale estimate (the spine's arc length against the template's).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from ..anatomy.labels import level_index, sort_cranial_to_caudal
from ..geometry.patch import vertebra_dimensions
from ..geometry.pose import invert_rigid, split_scale

# Local frame -> world (LPS) of an upright vertebra facing the patient's front: X anterior = -y, Y left = +x,
# Z cranial = +z.
R_BASE = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])

# Per region: SD of the relative rotation (deg) about local (X: lateral bending, Y: flexion-extension,
# Z: axial rotation), half of the White & Panjabi segmental ranges (see module doc).
ROTATION_SD_DEG = {"upper_thoracic": (3.0, 2.5, 4.0), "lower_thoracic": (4.0, 6.0, 1.5),
                   "lumbar": (3.0, 7.0, 1.5)}
TRANSLATION_SD_MM = (2.5, 2.5, 2.0)   # lower body centre in the upper frame: X, Y (shear), Z (axial)


def rotation_sd_deg(upper_label):
    """SD (3,) deg of the relative rotation between ``upper_label`` and the level below it."""
    i = level_index(upper_label)
    if i < level_index("T10"):
        return np.array(ROTATION_SD_DEG["upper_thoracic"])
    if i < level_index("L1"):
        return np.array(ROTATION_SD_DEG["lower_thoracic"])
    return np.array(ROTATION_SD_DEG["lumbar"])


def rigid_parts(pose):
    """(R (3, 3), centre (3,), scale) of a similarity pose."""
    rigid, s = split_scale(pose)
    return rigid[:3, :3], rigid[:3, 3], s


def relative_transform(upper_pose, lower_pose):
    """Rigid ``T_upper^-1 T_lower`` (scale removed from both; translation divided by the upper scale)."""
    ru, cu, su = rigid_parts(upper_pose)
    rl, cl, _ = rigid_parts(lower_pose)
    out = np.eye(4)
    out[:3, :3] = ru.T @ rl
    out[:3, 3] = ru.T @ (cl - cu) / su
    return out


@dataclass
class SpineStatistics:
    """Mean inter-vertebral transforms (template CT) and their SDs, per consecutive pair of ``levels``."""

    levels: tuple                          # cranial -> caudal
    mean_relative: np.ndarray              # (n-1, 4, 4) rigid M_i = T_i^-1 T_{i+1} of the template
    rotation_sd_deg: np.ndarray            # (n-1, 3) about local X, Y, Z
    translation_sd_mm: np.ndarray          # (n-1, 3)
    template_poses: dict = field(default_factory=dict)  # {label: 4x4} template (CT) poses
    sizes_mm: dict = field(default_factory=dict)        # {label: (width, depth, height)}

    @property
    def spacing_mm(self):
        """(n-1,) distances between consecutive template body centres."""
        return np.linalg.norm(self.mean_relative[:, :3, 3], axis=1)

    def pair_index(self, upper, lower):
        """Index of the pair (upper, lower) (consecutive levels), else None."""
        i = self.levels.index(upper) if upper in self.levels else -1
        return i if 0 <= i < len(self.levels) - 1 and self.levels[i + 1] == lower else None

    def arc_length_mm(self, labels):
        """Template arc length through the body centres of ``labels`` (consecutive in the model)."""
        c = np.array([self.template_poses[lv][:3, 3] for lv in sort_cranial_to_caudal(labels)])
        return float(np.linalg.norm(np.diff(c, axis=0), axis=1).sum())

    def predict(self, poses, label):
        """The neighbours' prediction of ``label``'s rigid pose: each neighbour's pose composed with the mean
        relative transform (scaled by its scale); the mean of the available ones (rotation: chordal mean)."""
        i = self.levels.index(label)
        guesses = []
        if i > 0 and self.levels[i - 1] in poses:
            up = poses[self.levels[i - 1]]
            r, c, s = rigid_parts(up)
            m = self.mean_relative[i - 1]
            guesses.append((r @ m[:3, :3], c + s * r @ m[:3, 3]))
        if i + 1 < len(self.levels) and self.levels[i + 1] in poses:
            r, c, s = rigid_parts(poses[self.levels[i + 1]])
            m = invert_rigid(self.mean_relative[i])
            guesses.append((r @ m[:3, :3], c + s * r @ m[:3, 3]))
        if not guesses:
            return None
        rot = Rotation.from_matrix(np.array([g[0] for g in guesses])).mean().as_matrix()
        out = np.eye(4)
        out[:3, :3], out[:3, 3] = rot, np.mean([g[1] for g in guesses], axis=0)
        return out


def spine_statistics(template_models):
    """:class:`SpineStatistics` of template models ``{label: VertebraModel}`` (the undeformed CT): levels must
    be consecutive (e.g. T1..L2)."""
    levels = tuple(sort_cranial_to_caudal(template_models))
    idx = [level_index(lv) for lv in levels]
    if any(b - a != 1 for a, b in zip(idx, idx[1:])):
        raise ValueError(f"spine levels must be consecutive, got {levels}")
    poses = {lv: np.asarray(template_models[lv].pose, float) for lv in levels}
    rel = np.array([relative_transform(poses[a], poses[b]) for a, b in zip(levels, levels[1:])])
    rot_sd = np.array([rotation_sd_deg(a) for a in levels[:-1]])
    trans_sd = np.tile(np.array(TRANSLATION_SD_MM, float), (len(levels) - 1, 1))
    sizes = {lv: vertebra_dimensions(template_models[lv]) for lv in levels}
    return SpineStatistics(levels, rel, rot_sd, trans_sd, poses, sizes)
