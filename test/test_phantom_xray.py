# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Biplanar X-ray simulation of the real CT: geometry conventions, footprints, brightness, determinism."""
import numpy as np
import pytest
from scipy import ndimage

from xdrr_ros.geometry.projection import ProjectionModel
from xdrr_ros.phantom.ct import load_ct
from xdrr_ros.phantom.geometry import CArmGeometry, biplanar_views
from xdrr_ros.phantom.models import ct_vertebra_models
from xdrr_ros.phantom.xray import BONE_SLOPE, MU_WATER_PER_MM, hu_to_mu, line_integrals, simulate_biplanar, soft_bone_mu

SMALL = CArmGeometry().scaled(256)


@pytest.fixture(scope="module")
def setup():
    ct = load_ct()
    models = ct_vertebra_models()
    views = biplanar_views(geometry=SMALL)
    return ct, models, views, hu_to_mu(ct.hu)


@pytest.fixture(scope="module")
def images(setup):
    ct, _, views, mu = setup
    return simulate_biplanar(mu, ct.affine, views)


def test_hu_to_mu():
    # water's line up to 0 HU; above it the bone slope (1000 HU: 1 + 1.22 water); air and below: 0
    np.testing.assert_allclose(hu_to_mu(np.array([-1000.0, -500.0, 0.0, 1000.0, -2048.0])),
                               [0.0, 0.5 * MU_WATER_PER_MM, MU_WATER_PER_MM, (1 + BONE_SLOPE) * MU_WATER_PER_MM, 0.0],
                               rtol=1e-6)
    assert BONE_SLOPE == pytest.approx((2.94 - 1) / (2.59 - 1), abs=0.01)  # NIST cortical bone 60 vs 70 keV
    soft, bone = soft_bone_mu(np.array([-300.0, 800.0]))
    np.testing.assert_allclose(soft + BONE_SLOPE * bone, hu_to_mu(np.array([-300.0, 800.0])), rtol=1e-6)


def test_view_conventions(setup):
    _, _, views, _ = setup
    pa, lat = views["pa"], views["lat"]
    c = np.array([0.0, 50.0, -170.0])
    # PA: source posterior (+y), u -> patient right (-x), v -> inferior (-z)
    assert pa.source_position[1] > 900
    du = pa.project(c + [-10, 0, 0]) - pa.project(c)
    dv = pa.project(c + [0, 0, -10]) - pa.project(c)
    assert du[0] > 5 and abs(du[1]) < 1e-6 and dv[1] > 5 and abs(dv[0]) < 1e-6
    # LAT: source on the patient's right (-x), u -> anterior (-y)
    assert lat.source_position[0] < -900
    assert (lat.project(c + [0, -10, 0]) - lat.project(c))[0] > 5
    # magnification 1.5 at the isocentre: 10 mm -> 15 mm on the detector
    np.testing.assert_allclose(np.linalg.norm(du) * SMALL.pixel_mm, 15.0, rtol=0.05)
    # CameraInfo round trip (metres)
    back = ProjectionModel.from_camera_info(pa.camera_info_p(), pa.width, pa.height)
    np.testing.assert_allclose(back.p, pa.p, rtol=1e-12)


def test_line_integral_known_answer():
    # a water cube 100 mm on a side: central PA ray crosses 100 mm of water
    mu = np.zeros((60, 60, 60), np.float32)
    mu[10:50, 10:50, 10:50] = MU_WATER_PER_MM
    affine = np.diag([2.5, 2.5, 2.5, 1.0])
    affine[:3, 3] = -29.5 * 2.5
    view = biplanar_views(isocentre=np.zeros(3), geometry=CArmGeometry().scaled(64))["pa"]
    li = line_integrals(mu, affine, view)
    u, v = view.project(np.zeros(3))
    np.testing.assert_allclose(li[int(round(v)), int(round(u))], 100.0 * MU_WATER_PER_MM, rtol=0.02)


def test_body_centre_inside_label_footprint(setup):
    ct, models, views, _ = setup
    for name, view in views.items():
        for lv, m in models.items():
            uv = np.round(view.project(ct.label_points(lv))).astype(int)
            footprint = np.zeros((view.height, view.width), bool)
            ok = (uv[:, 0] >= 0) & (uv[:, 0] < view.width) & (uv[:, 1] >= 0) & (uv[:, 1] < view.height)
            footprint[uv[ok, 1], uv[ok, 0]] = True
            # voxel centres of 2.5 mm slices land ~2 px apart here: close the gaps between them
            footprint = ndimage.binary_closing(footprint, iterations=2)
            u, v = np.round(view.project(m.pose[:3, 3])).astype(int)
            assert footprint[v, u], (name, lv)
            # and inside the detector with margin: T1-L2 all visible
            assert 5 < u < view.width - 5 and 5 < v < view.height - 5


def test_bone_brighter_than_soft_tissue(setup, images):
    _, models, views, _ = setup
    pa = images["pa"]
    for lv in ("T6", "T8", "T10", "L1"):
        c = models[lv].pose[:3, 3]
        u, v = np.round(views["pa"].project(c)).astype(int)
        spine = pa.display[v - 1:v + 2, u - 1:u + 2].mean()
        for dx in (-60.0, 60.0):
            u2, v2 = np.round(views["pa"].project(c + [dx, 0, 0])).astype(int)
            # 0.005: at T10 the liver dome and a rib lie 60 mm to the right (0.008 darker than the spine, 0.015
            # with the CT's own bone slope, once the contrast-enhanced aorta no longer adds to the spine's pixels)
            assert spine > pa.display[v2 - 1:v2 + 2, u2 - 1:u2 + 2].mean() + 0.005, (lv, dx)
            assert pa.line_integral[v, u] > pa.line_integral[v2, u2], (lv, dx)
    for im in images.values():
        assert im.display.dtype == np.float32 and 0 <= im.display.min() and im.display.max() <= 1


def test_same_seed_identical_images(setup):
    ct, _, views, mu = setup
    a = simulate_biplanar(mu, ct.affine, views, photons=1e4, scatter_fraction=0.1, seed=5)
    b = simulate_biplanar(mu, ct.affine, views, photons=1e4, scatter_fraction=0.1, seed=5)
    c = simulate_biplanar(mu, ct.affine, views, photons=1e4, scatter_fraction=0.1, seed=6)
    for n in views:
        np.testing.assert_array_equal(a[n].display, b[n].display)
        assert not np.array_equal(a[n].log_image, c[n].log_image)


def test_view_jitter_seeded():
    from xdrr_ros.phantom.geometry import default_isocentre

    iso = default_isocentre()
    a = biplanar_views(iso, SMALL, rng=np.random.default_rng(3))
    b = biplanar_views(iso, SMALL, rng=np.random.default_rng(3))
    nominal = biplanar_views(iso, SMALL)
    for n in a:
        np.testing.assert_array_equal(a[n].p, b[n].p)
        assert not np.allclose(a[n].p, nominal[n].p)
        assert np.linalg.norm(a[n].source_position - nominal[n].source_position) < 60
