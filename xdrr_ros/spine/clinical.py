# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Clinical measures of a reconstructed spine (degrees in the core; the message carries radians).

Endplate orientation. Each vertebra's endplates are represented by its frame (paper Eq. 6-8): the cranial
axis Z = unit(SEP - IEP) is taken as the normal of both endplates (wedging inside one vertebra is not
seen; the same definition is applied to the ground truth in the experiments).

* Frontal tilt of a vertebra: the angle of Z projected onto the frontal (coronal, x-z) plane,
  ``atan2(Z_x, Z_z)`` (positive: top towards the patient's left). Sagittal tilt: Z projected onto the sagittal
  (y-z) plane, ``atan2(-Z_y, Z_z)`` (positive: top towards anterior).
* Cobb angles (frontal plane): end vertebrae found automatically as the turning points of the frontal tilt
  along the spine (the most tilted vertebrae; turns smaller than ``min_cobb_deg`` ignored, hysteresis); each
  run between consecutive end vertebrae is a curve, angle = |tilt(superior end) - tilt(inferior end)|
  (the superior endplate of the superior end vertebra against the inferior endplate of the inferior one).
  The largest is the main curve.
* Kyphosis T1-T12 and T4-T12: sagittal tilt(upper) - sagittal tilt(T12) (positive = kyphotic).
  Lordosis: sagittal tilt(lowest lumbar level available) - tilt(L1) (positive = lordotic); this CT ends at
  L2, so it is L1-L2 here (the levels used are reported in ``lordosis_levels``), not L1-S1.
* Axial vertebral rotation (AVR): Cardan decomposition of the vertebra's rotation relative to an upright
  vertebra facing forward (``R R_BASE^T``) in the sequence frontal tilt (about the world antero-posterior
  axis y), sagittal tilt (about the lateral axis x), then axial rotation about the vertebra's own cranial
  axis (intrinsic Y-X-Z), the order of the SRS 3-D terminology (Stokes, Spine 1994;19:236-248); AVR = the
  last angle, positive counter-clockwise seen from above (anterior turning to the patient's left), the
  message's convention. Independent of the tilts, unlike a projection onto the axial plane.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from ..anatomy.labels import level_index, sort_cranial_to_caudal
from .model import R_BASE, rigid_parts

PLANE_CORONAL, PLANE_SAGITTAL = "coronal", "sagittal"


@dataclass
class CobbAngle:
    """One curve: angle (deg, >= 0), end vertebrae, plane."""

    angle_deg: float
    superior_end_vertebra: str
    inferior_end_vertebra: str
    plane: str = PLANE_CORONAL


@dataclass
class ClinicalMeasures:
    """The measures of one spine (deg; NaN where the levels are missing)."""

    cobb_angles: list = field(default_factory=list)   # [CobbAngle], largest first
    kyphosis_t1_t12: float = float("nan")
    kyphosis_t4_t12: float = float("nan")
    lordosis: float = float("nan")
    lordosis_levels: tuple = ()
    axial_rotation: dict = field(default_factory=dict)  # {label: AVR deg}
    frontal_tilt: dict = field(default_factory=dict)
    sagittal_tilt: dict = field(default_factory=dict)

    @property
    def main_cobb_deg(self):
        """The largest coronal Cobb angle (0 when no curve reaches the threshold)."""
        return max([c.angle_deg for c in self.cobb_angles] or [0.0])

    def message_fields(self):
        """The ``SpineReconstruction`` message's measure fields, radians (cobb_angles as (angle, superior end,
        inferior end, plane) tuples); the node builds the messages from them."""
        rad = np.deg2rad
        labels = sort_cranial_to_caudal(self.axial_rotation)
        return {"cobb_angles": [(float(rad(c.angle_deg)), c.superior_end_vertebra, c.inferior_end_vertebra, c.plane)
                                for c in self.cobb_angles],
                "kyphosis_t1_t12": float(rad(self.kyphosis_t1_t12)),
                "kyphosis_t4_t12": float(rad(self.kyphosis_t4_t12)),
                "lordosis": float(rad(self.lordosis)), "axial_rotation_labels": labels,
                "axial_rotation": [float(rad(self.axial_rotation[lv])) for lv in labels]}

    def to_dict(self):
        """JSON-ready (deg)."""
        return {"cobb_angles": [c.__dict__ for c in self.cobb_angles], "main_cobb_deg": self.main_cobb_deg,
                "kyphosis_t1_t12_deg": self.kyphosis_t1_t12, "kyphosis_t4_t12_deg": self.kyphosis_t4_t12,
                "lordosis_deg": self.lordosis, "lordosis_levels": list(self.lordosis_levels),
                "axial_rotation_deg": self.axial_rotation}


def tilts_and_rotation(pose):
    """(frontal tilt, sagittal tilt, AVR) in degrees of one pose (see module doc)."""
    rot, _, _ = rigid_parts(pose)
    z = rot[:, 2]
    frontal = np.degrees(np.arctan2(z[0], z[2]))
    sagittal = np.degrees(np.arctan2(-z[1], z[2]))
    axial = Rotation.from_matrix(rot @ R_BASE.T).as_euler("YXZ", degrees=True)[2]
    return float(frontal), float(sagittal), float(axial)


def end_vertebra_indices(values, threshold_deg):
    """Indices of the end vertebrae along a tilt sequence: its turning points with hysteresis (a turn counts
    once the tilt has come back by ``threshold_deg`` from the extreme), so wiggles below it are ignored."""
    lo = hi = 0
    ends, direction, ext = [], 0, 0
    for i in range(1, len(values)):
        if direction == 0:
            lo = i if values[i] < values[lo] else lo
            hi = i if values[i] > values[hi] else hi
            if values[hi] - values[lo] >= threshold_deg:
                direction, ends, ext = (1 if hi > lo else -1), [min(lo, hi)], max(lo, hi)
        elif direction * (values[i] - values[ext]) > 0:
            ext = i
        elif direction * (values[ext] - values[i]) >= threshold_deg:
            ends.append(ext)
            direction, ext = -direction, i
    return ends + [ext] if direction else []


def cobb_angles(frontal_tilt, min_cobb_deg=5.0, plane=PLANE_CORONAL):
    """[CobbAngle] (largest first) from ``{label: tilt deg}``: one per run between consecutive end
    vertebrae (:func:`end_vertebra_indices`)."""
    labels = sort_cranial_to_caudal(frontal_tilt)
    values = np.array([frontal_tilt[lv] for lv in labels])
    ends = end_vertebra_indices(values, min_cobb_deg)
    curves = [CobbAngle(float(abs(values[b] - values[a])), labels[a], labels[b], plane)
              for a, b in zip(ends, ends[1:])]
    return sorted(curves, key=lambda c: -c.angle_deg)


def clinical_measures(poses, min_cobb_deg=5.0):
    """:class:`ClinicalMeasures` of a spine ``{label: 4x4 pose}``."""
    labels = sort_cranial_to_caudal(poses)
    angles = {lv: tilts_and_rotation(poses[lv]) for lv in labels}
    frontal = {lv: a[0] for lv, a in angles.items()}
    sagittal = {lv: a[1] for lv, a in angles.items()}
    out = ClinicalMeasures(cobb_angles(frontal, min_cobb_deg), frontal_tilt=frontal, sagittal_tilt=sagittal,
                           axial_rotation={lv: a[2] for lv, a in angles.items()})
    if "T12" in sagittal:
        out.kyphosis_t1_t12 = sagittal["T1"] - sagittal["T12"] if "T1" in sagittal else float("nan")
        out.kyphosis_t4_t12 = sagittal["T4"] - sagittal["T12"] if "T4" in sagittal else float("nan")
    lumbar = [lv for lv in labels if lv.startswith("L") or lv == "S1"]
    if "L1" in lumbar and len(lumbar) >= 2:
        lowest = max(lumbar, key=level_index)
        out.lordosis = sagittal[lowest] - sagittal["L1"]
        out.lordosis_levels = ("L1", lowest)
    return out
