# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Initialisation from body centres on the real CT, and non-rigid registration of a mean-shape model onto a
shape-varied vertebra's DRR (known answers, seeded)."""
import numpy as np
import pytest

from xdrr_ros.anatomy.shape_model import build_shape_model
from xdrr_ros.drr.renderer import MeshDRRRenderer
from xdrr_ros.drr.synthetic import ap_lat_views
from xdrr_ros.evaluation.synthetic import synthetic_vertebra, world_pose
from xdrr_ros.geometry.pose import apply_transform, pose_vector_to_matrix
from xdrr_ros.geometry.vertebra_frame import body_centre
from xdrr_ros.phantom.shape_variation import deform_model, random_shape_variation
from xdrr_ros.registration import RegistrationConfig, register
from xdrr_ros.registration.optimiser import add_registration_object
from xdrr_ros.spine import initial_models, simulate_centre_detections, spine_statistics


@pytest.fixture(scope="module")
def ct():
    from xdrr_ros.phantom.models import ct_vertebra_models

    templates = ct_vertebra_models()
    return templates, spine_statistics(templates)


def _landmark_errors(models, truth):
    return np.concatenate([np.linalg.norm(models[lv].landmarks_world() - truth[lv].landmarks_world(), axis=1)
                           for lv in models])


def test_initialisation_from_exact_ct_centres_lands_on_the_ground_truth(ct):
    templates, stats = ct
    centres = {lv: body_centre(m.landmarks_world()) for lv, m in templates.items()}
    models = initial_models(centres, stats, templates, sigma_mm=0.5)
    assert list(models) == list(stats.levels)
    assert _landmark_errors(models, templates).max() < 0.2
    for lv, m in models.items():       # the level's mean shape (the template), not some other mesh
        assert m.mesh is templates[lv].mesh


def test_initialisation_from_noisy_centres_of_a_curved_variant(ct):
    from xdrr_ros.phantom.variants import make_variant

    templates, stats = ct
    variant = make_variant(seed=3, cobb_deg=30.0, warp=False, shape_variation=0.0)
    exact = {lv: body_centre(m.landmarks_world()) for lv, m in variant.models.items()}
    err_exact = _landmark_errors(initial_models(exact, stats, templates, sigma_mm=0.5), variant.models)
    det = simulate_centre_detections(variant.models, 2.0, seed=3)
    err_noisy = _landmark_errors(initial_models(det, stats, templates, sigma_mm=2.0), variant.models)
    assert err_exact.mean() < 1.5, err_exact.mean()
    assert err_exact.mean() < err_noisy.mean() < 4.0, err_noisy.mean()


def test_nonrigid_registration_of_the_mean_shape_reduces_the_surface_error():
    template = synthetic_vertebra()
    truth_model, _ = deform_model(template, random_shape_variation(template.mesh.outer, np.random.default_rng(5),
                                                                   amplitude=1.5))
    gt = world_pose((2.0, 1.0, -3.0), (0.5, -1.0, 1.0))
    views = ap_lat_views(64, 110.0)
    r = MeshDRRRenderer(views)
    r.add_object("truth", truth_model.mesh)
    target = r.render("truth", gt[None])[0]                  # the deformed vertebra's DRR (both views)
    sm = build_shape_model("L1", template.mesh, template.landmarks_local, n_samples=300, seed=0)
    add_registration_object(r, "mean", template.mesh, modes=sm.modes)
    start = gt @ pose_vector_to_matrix([1.0, -1.0, 1.0, 2.0, -2.0, 2.0])
    truth_world = apply_transform(gt, truth_model.mesh.outer)

    def surface_error(pose, u):
        return float(np.linalg.norm(apply_transform(pose, sm.outer(u)) - truth_world, axis=1).mean())

    rigid = register(r, "mean", views, target, start, RegistrationConfig(seed=0))
    res = register(r, "mean", views, target, start, RegistrationConfig(mode="nonrigid", seed=0), shape_model=sm)
    before, after_rigid = surface_error(start, None), surface_error(rigid.pose, None)
    after = surface_error(res.pose, res.shape_coefficients)
    assert after < after_rigid < before, (before, after_rigid, after)
    assert after < 0.8 * after_rigid
