# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Anatomical shape variation of phantom vertebrae: inverse, re-framing, independence from the shape model."""
import numpy as np

from xdrr_ros.anatomy.vertebra import VertebraModel
from xdrr_ros.drr.synthetic import sphere_mesh
from xdrr_ros.geometry.pose import apply_transform
from xdrr_ros.geometry.vertebra_frame import vertebra_frame
from xdrr_ros.phantom.shape_variation import deform_model, identity_variation, random_shape_variation

LANDMARKS = np.array([[-22.0, 10.0, 0.0], [-22.0, -10.0, 0.0], [0.0, 0.0, 11.0], [0.0, 0.0, -11.0]])


def _model():
    pose = np.eye(4)
    pose[:3, 3] = [5.0, -3.0, 200.0]
    return VertebraModel("T8", sphere_mesh(radius=15.0, cortex=1.0, subdivisions=3), LANDMARKS, pose)


def test_inverse_undoes_the_field():
    m = _model()
    var = random_shape_variation(m.mesh.outer, np.random.default_rng(0))
    pts = np.random.default_rng(1).uniform(-25, 25, (500, 3))
    np.testing.assert_allclose(var.inverse(var(pts)), pts, atol=1e-3)
    assert np.abs(var(pts) - pts).max() > 0.5                    # not the identity


def test_deformed_model_is_in_its_own_frame_and_moves_the_surface():
    m = _model()
    var = random_shape_variation(m.mesh.outer, np.random.default_rng(2), amplitude=1.5)
    d, frame = deform_model(m, var)
    np.testing.assert_allclose(vertebra_frame(d.landmarks_local), np.eye(4), atol=1e-9)
    # world positions: deformed local points through the old pose = new mesh through the new pose
    np.testing.assert_allclose(apply_transform(d.pose, d.mesh.outer), apply_transform(m.pose, var(m.mesh.outer)),
                               atol=1e-9)
    dist = np.linalg.norm(d.mesh_world().outer - m.mesh_world().outer, axis=1)
    assert 0.3 < dist.mean() < 4.0
    same, _ = deform_model(m, identity_variation())
    np.testing.assert_allclose(same.mesh_world().outer, m.mesh_world().outer, atol=1e-9)


def test_seeded():
    m = _model()
    a = random_shape_variation(m.mesh.outer, np.random.default_rng(7))
    b = random_shape_variation(m.mesh.outer, np.random.default_rng(7))
    np.testing.assert_array_equal(a(m.mesh.outer), b(m.mesh.outer))
