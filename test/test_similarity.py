# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Known answers of the batched similarity metrics (SSD, NCC, NGI, NCC_GRAD, NMI)."""
import numpy as np
import pytest

from xdrr_ros.similarity import METRICS, make_metric


def _target(seed=0, v=2, size=40):
    """Smooth DRR-like images: blobs on a dark background."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:size, 0:size].astype(float)
    out = np.zeros((v, size, size))
    for j in range(v):
        for _ in range(4):
            cy, cx, s, a = rng.uniform(8, size - 8), rng.uniform(8, size - 8), rng.uniform(3, 7), rng.uniform(1, 5)
            out[j] += a * np.exp(-((yy - cy) ** 2 + (xx - cx) ** 2) / (2 * s * s))
    return out


def _perturbed(t, seed=1):
    rng = np.random.default_rng(seed)
    return np.stack([t + 0.2 * rng.normal(size=t.shape), np.roll(t, 2, axis=-1), np.roll(t, -1, axis=-2),
                     0.8 * t + 0.3 * np.roll(t, 3, axis=-1)])


@pytest.mark.parametrize("name", METRICS)
def test_peaks_at_identical_image(name):
    t = _target()
    m = make_metric(name, t)
    s_same = m.score(t[None])
    s_other = m.score(_perturbed(t))
    assert s_same.shape == (1,) and s_other.shape == (4,)
    assert np.all(s_same[0] > s_other)
    per_view = m.score_views(np.concatenate([t[None], _perturbed(t)]))
    assert per_view.shape == (5, 2)
    np.testing.assert_allclose(per_view.sum(1), np.concatenate([s_same, s_other]))


@pytest.mark.parametrize("name", METRICS)
def test_finite_on_blank_images(name):
    t = _target()
    blank = np.zeros_like(t)
    for target, batch in ((t, blank[None]), (blank, t[None]), (blank, blank[None]),
                          (t, np.full_like(t, 3.0)[None])):
        s = make_metric(name, target).score_views(batch)
        assert np.all(np.isfinite(s)), (name, s)


@pytest.mark.parametrize("name", METRICS)
def test_weight_map_of_ones_equals_unweighted(name):
    t = _target(3)
    b = np.concatenate([t[None], _perturbed(t)])
    np.testing.assert_allclose(make_metric(name, t, weights=np.ones(t.shape[1:])).score_views(b),
                               make_metric(name, t).score_views(b), rtol=1e-6, atol=1e-6)


def test_weights_select_pixels():
    """Zero weight outside a window == the metric of the cropped images."""
    t = _target(4)
    b = _perturbed(t)
    w = np.zeros(t.shape[1:])
    w[5:30, 6:33] = 1.0
    for name in ("SSD", "NCC", "NMI"):
        got = make_metric(name, t, weights=w).score_views(b)
        want = make_metric(name, t[:, 5:30, 6:33]).score_views(b[..., 5:30, 6:33])
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)


def test_ncc_known_values_and_affine_invariance():
    t = _target(5)
    m = make_metric("NCC", t)
    np.testing.assert_allclose(m.score_views(t[None]), 1.0, atol=1e-6)
    np.testing.assert_allclose(m.score_views(2.5 * t[None] + 3.0), 1.0, atol=1e-5)
    np.testing.assert_allclose(m.score_views(-t[None]), -1.0, atol=1e-6)
    b = _perturbed(t)
    np.testing.assert_allclose(m.score_views(1.7 * b + 0.4), m.score_views(b), atol=1e-5)
    # matches the textbook formula (float64)
    x, y = b[0, 0].ravel(), t[0].ravel()
    want = np.corrcoef(x, y)[0, 1]
    assert abs(m.score_views(b)[0, 0] - want) < 1e-5
    assert make_metric("NCC", t).score_views(np.full_like(t, 2.0)[None]).tolist() == [[0.0, 0.0]]


def test_nmi_of_identical_images_is_two():
    t = _target(6)
    m = make_metric("NMI", t)
    np.testing.assert_allclose(m.score_views(t[None]), 2.0, atol=1e-12)
    assert np.all(m.score_views(_perturbed(t)) < 2.0)
    assert np.all(m.score_views(_perturbed(t)) >= 1.0 - 1e-12)


def test_ssd_known_value_and_gradient_metrics_at_one():
    t = _target(7)
    np.testing.assert_allclose(make_metric("SSD", t).score_views((t + 0.5)[None]), -0.25, atol=1e-6)
    for name in ("NGI", "NCC_GRAD"):
        np.testing.assert_allclose(make_metric(name, t).score_views(t[None]), 1.0, atol=1e-6)


def test_single_view_shapes_and_bad_name():
    t = _target(8, v=1)[0]
    m = make_metric("ncc", t)
    assert m.score(t).shape == (1,)
    assert m.score(np.stack([t, t])).shape == (2,)
    assert m.score_views(np.stack([t, t])[:, None]).shape == (2, 1)
    with pytest.raises(ValueError):
        make_metric("MI", t)
    with pytest.raises(ValueError):
        m.score(np.zeros((2, 5, 5)))
