# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Projection model: hand-built P, source position (null space), rays, CameraInfo units, K R t."""
import numpy as np
import pytest

from xdrr_ros.geometry.pose import euler_to_matrix
from xdrr_ros.geometry.projection import DegenerateProjectionError, ProjectionModel

# Source at (0, 0, -1000) mm looking along +z, focal 1500 px, principal point (511.5, 511.5).
K = np.array([[1500.0, 0, 511.5], [0, 1500.0, 511.5], [0, 0, 1]])
R = np.eye(3)
T = np.array([0.0, 0.0, 1000.0])


def test_known_points_project_where_hand_computed():
    view = ProjectionModel.from_krt(K, R, T, 1024, 1024)
    # The isocentre projects onto the principal point; a point 10 mm off-axis at depth 1000 mm lands
    # 1500 * 10 / 1000 = 15 px away.
    np.testing.assert_allclose(view.project([[0, 0, 0], [10, 0, 0], [0, -20, 500]]),
                               [[511.5, 511.5], [526.5, 511.5], [511.5, 511.5 - 1500 * 20 / 1500]])
    assert view.homogeneous([0, 0, 0])[2] == pytest.approx(1000.0)


def test_source_position_is_null_space_of_p():
    rot = euler_to_matrix([10, -20, 30])
    c = np.array([120.0, -800.0, 50.0])
    view = ProjectionModel.from_krt(K, rot, -rot @ c, 1024, 1024)
    np.testing.assert_allclose(view.source_position, c, atol=1e-9)
    np.testing.assert_allclose(view.p @ np.append(view.source_position, 1.0), 0, atol=1e-6)


def test_pixel_rays_invert_projection():
    rot = euler_to_matrix([0, 90, 0])
    view = ProjectionModel.from_krt(K, rot, [0, 0, 1000], 1024, 1024)
    rng = np.random.default_rng(2)
    pts = rng.uniform(-100, 100, (50, 3))
    src, d = view.pixel_rays(view.project(pts))
    along = pts - src
    # Each point lies on its pixel's ray, in front of the source.
    np.testing.assert_allclose(np.cross(along, d), 0, atol=1e-6)
    assert np.all(np.einsum("ij,ij->i", along, d) > 0)


def test_camera_info_round_trip_in_metres():
    view = ProjectionModel.from_krt(K, R, T, 1024, 768)
    p_m = view.camera_info_p()
    # Acting on metres: the isocentre 0.01 m off-axis lands 15 px away.
    h = p_m.reshape(3, 4) @ [0.01, 0, 0, 1]
    assert h[0] / h[2] == pytest.approx(526.5)
    back = ProjectionModel.from_camera_info(p_m, 1024, 768)
    np.testing.assert_allclose(back.p, view.p, rtol=1e-12)


def test_krt_decomposition_recovers_factors():
    rot = euler_to_matrix([5, 80, -15])
    view = ProjectionModel(3.7 * (K @ np.hstack([rot, [[1], [2], [900]]])), 1024, 1024)
    k, r, t = view.krt()
    np.testing.assert_allclose(k, K, atol=1e-9)
    np.testing.assert_allclose(r, rot, atol=1e-12)
    np.testing.assert_allclose(t, [1, 2, 900], atol=1e-9)


def test_sign_normalised_so_depth_positive():
    view = ProjectionModel(-(K @ np.hstack([R, T[:, None]])), 1024, 1024)
    assert view.homogeneous([0, 0, 0])[2] > 0


def test_patch_transform_maps_full_pixels_to_patch_pixels():
    view = ProjectionModel.from_krt(K, R, T, 1024, 1024)
    a = np.array([[0.5, 0, -100], [0, 0.5, -120], [0, 0, 1]])
    patch = view.with_patch_transform(a, 256, 256)
    uv = view.project([[10, 20, 30]])[0]
    np.testing.assert_allclose(patch.project([[10, 20, 30]])[0], 0.5 * uv - [100, 120])
    np.testing.assert_allclose(patch.source_position, view.source_position, atol=1e-9)


@pytest.mark.parametrize("p, w, h", [
    (np.zeros((3, 4)), 10, 10),
    (np.full((3, 4), np.nan), 10, 10),
    (np.hstack([np.ones((3, 3)), np.ones((3, 1))]), 10, 10),
    (np.hstack([K, np.zeros((3, 1))]), 0, 10),
    (np.ones((2, 4)), 10, 10),
])
def test_degenerate_calibrations_rejected(p, w, h):
    with pytest.raises(DegenerateProjectionError):
        ProjectionModel(p, w, h)


def test_patch_views_centre_the_point_and_span_the_field():
    from xdrr_ros.geometry.patch import patch_views, pixels_per_mm

    view = ProjectionModel.from_krt(K, R, T, 1024, 1024)
    centre = np.array([15.0, -10.0, 0.0])
    # Magnification at depth 1000 mm: 1500 px / 1000 mm.
    assert pixels_per_mm(view, centre) == pytest.approx(1.5)
    (patch,) = patch_views([view], centre, size_px=64, field_mm=80.0)
    np.testing.assert_allclose(patch.project(centre), [31.5, 31.5], atol=1e-9)
    # 40 mm either side of the centre at its depth reaches the patch borders (-0.5 and 63.5).
    np.testing.assert_allclose(patch.project([centre + [40.0, 0, 0], centre - [40.0, 0, 0]])[:, 0],
                               [31.5 + 32.0, 31.5 - 32.0], atol=1e-9)
