# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Table I / Table III measures on known answers."""
import numpy as np

from xdrr_ros.evaluation.target_comparison import uncertainty_weights
from xdrr_ros.evaluation.translator_quality import middle_leak_share, patch_scores


def _disc(centre, radius=8, size=64):
    vv, uu = np.mgrid[0:size, 0:size]
    return (((uu - centre[0]) ** 2 + (vv - centre[1]) ** 2) < radius ** 2).astype(np.float32) * 5.0


def test_patch_scores_identical_and_shifted():
    truth = np.stack([_disc((32, 12)), _disc((32, 32)), _disc((32, 52))])
    same = patch_scores(truth, truth, 24.0)
    for ssim, ncc, mse in same.values():
        assert abs(ssim - 1.0) < 1e-9 and abs(ncc - 1.0) < 1e-5 and mse == 0.0
    moved = patch_scores(np.roll(truth, 6, axis=2), truth, 24.0)
    assert moved["middle"][0] < 0.99 and moved["middle"][1] < 0.8 and moved["middle"][2] > 0


def test_middle_leak_share():
    truth = _disc((32, 32))
    assert middle_leak_share(truth, truth) == 0.0
    assert middle_leak_share(_disc((10, 10), radius=4), truth) == 1.0      # all of it outside (dilated 2 px)
    half = truth + _disc((10, 10), radius=8)
    assert abs(middle_leak_share(half, truth) - 0.5) < 0.02
    assert middle_leak_share(np.zeros((64, 64)), truth) == 0.0


def test_uncertainty_weights():
    sd = np.array([[[0.0, 1.0, 2.0, 1.0]]])
    np.testing.assert_allclose(uncertainty_weights(sd), [[[1.0, 0.5, 0.2, 0.5]]])
