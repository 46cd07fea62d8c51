# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Table I / Table III measures on known answers."""
import numpy as np
import pytest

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


def test_position_fidelity_tells_a_faithful_translator_from_a_centre_biased_one():
    from xdrr_ros.evaluation.translator_quality import centroid, position_fidelity

    def blob(du, dv):
        v, u = np.mgrid[:32, :32]
        return np.exp(-((u - 15.5 - du) ** 2 + (v - 15.5 - dv) ** 2) / 8.0)

    offsets = np.random.default_rng(0).uniform(-5, 5, (12, 2))
    truth = [blob(*o) for o in offsets]
    np.testing.assert_allclose(centroid(blob(2.0, -3.0)), [17.5, 12.5], atol=1e-6)
    gain, err, _ = position_fidelity(truth, truth)
    assert gain == pytest.approx(1.0) and err == pytest.approx(0.0, abs=1e-9)
    gain, err, _ = position_fidelity([blob(0, 0)] * 12, truth)          # always at the crop centre
    assert abs(gain) < 1e-6 and err > 2.0
    gain, _, _ = position_fidelity([blob(*(0.5 * o)) for o in offsets], truth)  # halfway
    assert gain == pytest.approx(0.5, abs=0.01)
    gain, _, (gain_u, gain_v) = position_fidelity([blob(o[0], 0.0) for o in offsets], truth)  # follows u only
    assert gain_u == pytest.approx(1.0, abs=0.01) and abs(gain_v) < 1e-6 and 0.2 < gain < 0.8


def test_table3_statuses_are_the_registration_nodes():
    """Table III's trials are classified as the registration node classifies: NCC fits with the X-ray patch
    (the ``combined`` target, as the node registers) by the shipped rigid calibration, the other metrics and
    targets by the raw rule."""
    from xdrr_ros.evaluation.target_comparison import trial_config
    from xdrr_ros.registration import XRAY_WEIGHT
    from xdrr_ros.registration.calibration import load_calibration

    cfg = trial_config(4)
    assert cfg.seed == 4 and cfg.mode == "rigid"
    assert cfg.calibration.score_threshold == load_calibration().score_threshold
    assert cfg.calibration.applies_to("NCC", "rigid", XRAY_WEIGHT)
    assert not cfg.calibration.applies_to("NGI", "rigid", XRAY_WEIGHT)
    assert not cfg.calibration.applies_to("NCC", "rigid")     # fits without the X-ray patch: the raw rule


def test_table3_targets_combined_is_the_translated_target_with_the_xray_patch_beside_it():
    """``combined`` registers onto the translated middle channel with the X-ray patch (the translator's own
    crop of the radiograph) as the auxiliary target; ``xray`` and ``translated`` carry none."""
    from types import SimpleNamespace

    from xdrr_ros.evaluation.target_comparison import _targets
    from xdrr_ros.geometry.projection import ProjectionModel

    class Stub:
        size = 8

        def translate(self, display, name, view, initial, uncertainty_passes, labels):
            image = np.stack([np.full((8, 8), c + display[0, 0]) for c in (10.0, 20.0, 30.0)])
            return {labels[0]: SimpleNamespace(a=np.eye(3) * display[0, 0], image=image, uncertainty=None,
                                               xray=np.full((8, 8), -display[0, 0]))}

    p = np.hstack([np.eye(3), np.zeros((3, 1))])
    views = {"pa": ProjectionModel(p, 16, 16), "lat": ProjectionModel(p, 16, 16)}
    displays = {"pa": np.full((16, 16), 1.0), "lat": np.full((16, 16), 2.0)}
    cases = _targets(Stub(), displays, views, "T8", {}, 0)
    middle, xray = np.stack([np.full((8, 8), 21.0), np.full((8, 8), 22.0)]), -np.stack([np.ones((8, 8)),
                                                                                        2 * np.ones((8, 8))])
    for name, (images, aux) in {"xray": (xray, None), "translated": (middle, None),
                                "combined": (middle, xray)}.items():
        pviews, got, weights, got_aux = cases[name]
        np.testing.assert_array_equal(got, images)
        assert weights is None and (got_aux is None if aux is None else np.array_equal(got_aux, aux))
        np.testing.assert_array_equal(pviews[1].p, 2.0 * p)          # each view through its own crop
