# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Automatic landmarks and local frames on the undeformed real CT."""
import numpy as np
import pytest

from xdrr_ros.anatomy.landmarks import LandmarkDetectionError, detect_landmarks
from xdrr_ros.geometry.pose import apply_transform
from xdrr_ros.phantom.models import ct_vertebra_models


@pytest.fixture(scope="module")
def models():
    return ct_vertebra_models()


def test_frames_orthonormal_cranial(models):
    for lv, m in models.items():
        r = m.pose[:3, :3]
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-9)
        assert np.linalg.det(r) > 0.999
        assert r[2, 2] > 0.5, lv                 # Z points cranially (+z LPS)
        assert r[1, 0] < -0.5, lv                # X anterior (-y LPS; T1 tilts ~50 deg in this flexed neck)
        lm = m.landmarks_local
        assert lm[0, 1] > 5 and lm[1, 1] < -5, lv  # left pedicle at +Y (patient left), right at -Y
        assert lm[0, 0] < -5 and lm[1, 0] < -5, lv  # pedicles posterior of the body centre
        assert lm[2, 2] > 5 and lm[3, 2] < -5, lv    # endplates above / below the VBC
        h = lm[2, 2] - lm[3, 2]
        assert 12 < h < 32, lv                   # vertebral body height, mm
        assert 15 < lm[0, 1] - lm[1, 1] < 40, lv  # inter-pedicle distance, mm


def test_consecutive_frames_small_rotation(models):
    levels = list(models)
    for a, b in zip(levels, levels[1:]):
        rel = models[a].pose[:3, :3].T @ models[b].pose[:3, :3]
        angle = np.degrees(np.arccos(np.clip((np.trace(rel) - 1) / 2, -1, 1)))
        assert angle < 15.0, (a, b, angle)
        gap = models[a].pose[2, 3] - models[b].pose[2, 3]
        assert 12 < np.linalg.norm(models[a].pose[:3, 3] - models[b].pose[:3, 3]) < 40 and gap > 5


def test_landmarks_on_synthetic_vertebra():
    """A box body (known endplates), a ring around a canal and two pedicle bars of known narrowest part."""
    s = 0.5
    g = np.stack(np.meshgrid(np.arange(-40, 40, s), np.arange(-40, 40, s), np.arange(-15, 15, s),
                             indexing="ij"), axis=-1).reshape(-1, 3)
    x, y, z = g[:, 0], g[:, 1], g[:, 2]   # world LPS: anterior = -y
    body = (np.abs(x) <= 15) & (y >= -30) & (y <= -6) & (np.abs(z) <= 10)
    ring = (np.hypot(x, y - 6) <= 14) & (np.hypot(x, y - 6) >= 9) & (y >= 0) & (np.abs(z) <= 6)
    ped = (np.abs(np.abs(x) - 11.5) <= 2.5) & (y > -6.5) & (y < 0.5) & (np.abs(z) <= 4)
    pts = g[body | ring | ped]
    res = detect_landmarks(pts, (s, s, s))
    lp, rp, sep, iep = res.landmarks
    np.testing.assert_allclose(sep[2], 10.25, atol=0.3)
    np.testing.assert_allclose(iep[2], -10.25, atol=0.3)
    np.testing.assert_allclose(sep[:2], [0, -18], atol=0.6)
    assert lp[0] > 8 and rp[0] < -8 and abs(lp[0] + rp[0]) < 0.5
    assert -6.5 < lp[1] < 0.5 and abs(lp[2]) < 1.0
    np.testing.assert_allclose(res.frame[:3, 2], [0, 0, 1], atol=1e-6)
    np.testing.assert_allclose(res.frame[:3, 0], [0, -1, 0], atol=0.05)
    # a rotated copy gives the rotated landmarks
    rot = np.eye(4)
    c, sn = np.cos(0.3), np.sin(0.3)
    rot[:3, :3] = [[1, 0, 0], [0, c, -sn], [0, sn, c]]
    res2 = detect_landmarks(apply_transform(rot, pts), (s, s, s), cranial_hint=rot[:3, 2])
    np.testing.assert_allclose(res2.landmarks, apply_transform(rot, res.landmarks), atol=0.8)


def test_no_canal_raises():
    g = np.stack(np.meshgrid(np.arange(0, 20.0), np.arange(0, 20.0), np.arange(0, 20.0), indexing="ij"),
                 axis=-1).reshape(-1, 3)
    with pytest.raises(LandmarkDetectionError):
        detect_landmarks(g, (1, 1, 1))
