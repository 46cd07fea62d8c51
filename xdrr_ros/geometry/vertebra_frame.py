# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The vertebra local frame from its four landmarks (paper Fig. 10, Eq. 6-8).

Landmark order everywhere (core arrays and ROS messages): left pedicle centre, right pedicle centre,
superior endplate centre, inferior endplate centre. Origin: vertebral body centre VBC = (SEP + IEP) / 2;
Z = unit(SEP - IEP) (cranial); Y = Z x unit(VBC - PC) with PC = (LP + RP) / 2 (patient left);
X = Y x Z (anterior). Right-handed: x forward, y left, z up, like a REP-103 body frame.
"""
from __future__ import annotations

import numpy as np

LANDMARK_NAMES = ("left_pedicle", "right_pedicle", "superior_endplate", "inferior_endplate")
LEFT_PEDICLE, RIGHT_PEDICLE, SUPERIOR_ENDPLATE, INFERIOR_ENDPLATE = range(4)


def _unit(v):
    n = np.linalg.norm(v)
    if not np.isfinite(n) or n < 1e-9:
        raise ValueError("degenerate landmarks: zero-length axis")
    return v / n


def vertebra_frame(landmarks):
    """Landmarks (4, 3) in the order of LANDMARK_NAMES -> 4x4 transform local frame -> landmarks' frame."""
    lm = np.asarray(landmarks, dtype=float)
    if lm.shape != (4, 3) or not np.all(np.isfinite(lm)):
        raise ValueError(f"expected 4 finite landmarks (4, 3), got {lm.shape}")
    sep, iep = lm[SUPERIOR_ENDPLATE], lm[INFERIOR_ENDPLATE]
    vbc = 0.5 * (sep + iep)
    pc = 0.5 * (lm[LEFT_PEDICLE] + lm[RIGHT_PEDICLE])
    z = _unit(sep - iep)
    y = _unit(np.cross(z, _unit(vbc - pc)))
    x = np.cross(y, z)
    out = np.eye(4)
    out[:3, 0], out[:3, 1], out[:3, 2], out[:3, 3] = x, y, z, vbc
    return out


def body_centre(landmarks):
    """Vertebral body centre VBC = (SEP + IEP) / 2."""
    lm = np.asarray(landmarks, dtype=float)
    return 0.5 * (lm[SUPERIOR_ENDPLATE] + lm[INFERIOR_ENDPLATE])
