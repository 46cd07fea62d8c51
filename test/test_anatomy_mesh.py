# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Mesh extraction, two-layer meshes and the mesh cache on the real CT (cached meshes)."""
import numpy as np
import pytest

from xdrr_ros.anatomy.cortical_thickness import (REGION_NAMES, clamp_thin_walls, ray_mesh_distance,
                                                 vertex_normals)
from xdrr_ros.anatomy.mesh_extraction import extract_surface
from xdrr_ros.anatomy.two_layer import winding_number
from xdrr_ros.phantom.models import ct_vertebra_info, ct_vertebra_models


@pytest.fixture(scope="module")
def models():
    return ct_vertebra_models()


def test_sphere_known_volume_anisotropic():
    spacing = np.array([0.7, 0.7, 2.5])
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in (80, 80, 24)], indexing="ij"), axis=-1)
    centre = np.array([40, 40, 12]) * spacing
    mask = np.linalg.norm(idx * spacing - centre, axis=-1) <= 20.0
    affine = np.diag([*spacing, 1.0])
    mesh = extract_surface(mask, affine, target_faces=4000)
    assert mesh.is_watertight and mesh.volume > 0
    assert abs(mesh.volume - 4 / 3 * np.pi * 20 ** 3) / (4 / 3 * np.pi * 20 ** 3) < 0.03
    r = np.linalg.norm(mesh.vertices - centre, axis=1)
    assert abs(r.mean() - 20.0) < 0.5 and len(mesh.faces) <= 4012


def test_meshes_watertight_outward(models):
    import trimesh

    assert list(models) == ["T1", "T2", "T3", "T4", "T5", "T6", "T7", "T8", "T9", "T10", "T11", "T12",
                            "L1", "L2"]
    for lv, m in models.items():
        tm = trimesh.Trimesh(m.mesh.outer, m.mesh.faces, process=False)
        assert tm.is_watertight and tm.is_winding_consistent, lv
        assert tm.volume > 10000, lv  # > 10 cm^3, positive = outward normals
        assert abs(len(m.mesh.faces) - 10000) <= 20, lv
        assert m.mesh.inner.shape == m.mesh.outer.shape and m.mesh.faces.dtype == np.int32
        # local frame: origin VBC = midpoint of the endplate centres
        np.testing.assert_allclose(0.5 * (m.landmarks_local[2] + m.landmarks_local[3]), 0, atol=1e-6)


def test_inner_layer_inside_outer(models):
    for lv in ("T1", "L1"):
        m = models[lv]
        sample = m.mesh.inner[::7]
        w = winding_number(m.mesh.outer, m.mesh.faces, sample)
        assert (w > 0.5).mean() > 0.995, lv
        d = np.linalg.norm(m.mesh.outer - m.mesh.inner, axis=1)
        np.testing.assert_allclose(d, m.mesh.thickness, atol=1e-9)


def test_thickness_regions_and_clamp(models):
    for lv in ("T8", "L2"):
        m, info = models[lv], ct_vertebra_info(lv)
        t, region = m.mesh.thickness, info["region"]
        assert set(np.unique(region)) == set(range(len(REGION_NAMES)))
        ok = ~info["thin_flagged"]
        assert t.min() > 0 and 0.2 <= t[ok].min() and t.max() <= 2.0
        assert ok.mean() > 0.98
        # regional means follow the literature ordering: pedicle > posterior > endplate, body wall ~0.5
        mean = [t[(region == r) & ok].mean() for r in range(4)]
        assert mean[2] > mean[3] > mean[0] > mean[1] - 0.05
        # no vertex keeps more than half its local wall
        assert np.all(t <= 0.5 * info["wall"] + 1e-9)
    t, flag = clamp_thin_walls(np.array([1.0, 1.0]), np.array([5.0, 1.5]))
    np.testing.assert_allclose(t, [1.0, 0.675])
    assert flag.tolist() == [False, True]


def test_ray_cast_known_answer():
    # unit cube [0, 1]^3 as 12 triangles: inward ray from the centre of a face hits the opposite one at 1
    import trimesh

    box = trimesh.creation.box(extents=(1, 1, 1))
    d = ray_mesh_distance(np.array([[0.5 - 1e-3, 0.0, 0.0]]), np.array([[-1.0, 0.0, 0.0]]), box.vertices,
                          box.faces)
    np.testing.assert_allclose(d, [1.0 - 1e-3], atol=1e-9)
    n = vertex_normals(box.vertices, box.faces)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    assert np.all(np.sum(n * box.vertices, axis=1) > 0)  # outward


def test_cache_second_call_is_fast_and_identical(models):
    import time

    t0 = time.perf_counter()
    again = ct_vertebra_models()
    assert time.perf_counter() - t0 < 2.0
    for lv in models:
        np.testing.assert_array_equal(again[lv].mesh.outer, models[lv].mesh.outer)
        np.testing.assert_array_equal(again[lv].pose, models[lv].pose)
