# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""CMA-ES registration (paper Eq. 4-5): known answers on a synthetic vertebra, small patches, seeded."""
from dataclasses import replace

import numpy as np
import pytest

from xdrr_ros.anatomy.shape_model import build_shape_model
from xdrr_ros.drr.renderer import MeshDRRRenderer
from xdrr_ros.evaluation.errors import landmark_rms
from xdrr_ros.drr.synthetic import ap_lat_views
from xdrr_ros.evaluation.synthetic import synthetic_vertebra, world_pose
from xdrr_ros.geometry.pose import apply_transform, pose_vector_to_matrix
from xdrr_ros.registration import (COARSE_SUFFIX, Parametrisation, RegistrationConfig, RegistrationResult,
                                   RegistrationStatus, add_registration_object, downsampled_views, register)
from xdrr_ros.registration.result import classify, confidence_from_ncc
from xdrr_ros.similarity import make_metric

SIZE = 48


@pytest.fixture(scope="module")
def scene():
    m = synthetic_vertebra()
    views = ap_lat_views(SIZE, 110.0)
    r = MeshDRRRenderer(views)
    add_registration_object(r, "v", m.mesh, coarse_faces=1500)
    gt = world_pose((3.0, -2.0, 5.0), (1.0, 2.0, -1.0))
    return m, views, r, gt, r.render("v", gt[None])[0]


def test_status_values_match_message_constants():
    assert [int(s) for s in RegistrationStatus] == [0, 1, 2, 3]
    assert [s.name for s in RegistrationStatus] == ["OK", "LOW_CONFIDENCE", "FAILED", "SKIPPED"]
    res = RegistrationResult.skipped(np.eye(4), "no patch")
    assert res.status == RegistrationStatus.SKIPPED and res.to_dict()["status_code"] == 3


def test_classify_rules():
    assert classify(0.99, True, [])[0] == RegistrationStatus.OK
    assert classify(0.99, False, [])[0] == RegistrationStatus.LOW_CONFIDENCE
    assert classify(0.99, True, ["tx"])[0] == RegistrationStatus.LOW_CONFIDENCE
    assert classify(0.5, True, [])[0] == RegistrationStatus.LOW_CONFIDENCE
    assert classify(0.1, True, [])[0] == RegistrationStatus.FAILED
    assert confidence_from_ncc([0.9, 0.95]) == pytest.approx(0.9)
    assert confidence_from_ncc([-0.2, 0.9]) == 0.0


def test_candidate_pose_rotates_about_the_vertebra_frame():
    t0 = world_pose((0, 0, 30), (10, 20, 30))
    p = Parametrisation("rigid").poses(t0, np.array([[0, 0, 0, 5, -7, 9.0]]))[0]
    np.testing.assert_allclose(p[:3, 3], t0[:3, 3])  # a pure rotation keeps the body centre
    np.testing.assert_allclose(p, t0 @ pose_vector_to_matrix([0, 0, 0, 5, -7, 9.0]))
    par = Parametrisation("nonrigid", 3)
    assert par.size == 10 and par.names[6] == "s" and par.identity()[6] == 1.0


def test_downsampled_views_sample_block_centres(scene):
    _, views, _, gt, _ = scene
    coarse = downsampled_views(views, 2)
    pt = gt[:3, 3] + np.array([7.0, -3.0, 11.0])
    for v, c in zip(views, coarse):
        assert (c.width, c.height) == (SIZE // 2, SIZE // 2)
        np.testing.assert_allclose(c.project(pt), (v.project(pt) + 0.5) / 2 - 0.5, atol=1e-9)


def test_rigid_recovers_known_pose(scene):
    m, views, r, gt, target = scene
    assert COARSE_SUFFIX and ("v" + COARSE_SUFFIX) in r.object_names
    init = gt @ pose_vector_to_matrix([4.0, -3.0, 2.5, -8.0, 6.0, 7.0])
    res = register(r, "v", views, target, init, RegistrationConfig(seed=1), landmarks_local=m.landmarks_local)
    err = landmark_rms(res.landmarks_world, apply_transform(gt, m.landmarks_local))
    assert err < 0.5, (err, res.message)
    assert res.status == RegistrationStatus.OK, res.message
    assert res.confidence > 0.9 and res.converged
    assert res.evaluations == 10 * res.iterations == 10 * len(res.history)
    assert np.all(np.diff(res.history_best) <= 0)
    assert res.similarity_per_view.shape == (2,)
    assert res.cost == pytest.approx(res.similarity_per_view.sum())
    # the renderer's views are restored
    assert r.views == views


def test_rigid_coarse_to_fine_with_downsampling(scene):
    m, views, r, gt, target = scene
    init = gt @ pose_vector_to_matrix([-3.0, 2.0, 4.0, 5.0, -6.0, 3.0])
    cfg = RegistrationConfig(seed=2, metric="NGI", stages=(("coarse", 2), ("full", 1)), max_evaluations=1500)
    res = register(r, "v", views, target, init, cfg, landmarks_local=m.landmarks_local)
    assert [s["downsample"] for s in res.stages] == [2, 1]
    assert landmark_rms(res.landmarks_world, apply_transform(gt, m.landmarks_local)) < 0.5


def test_downsampled_last_stage_is_judged_at_full_resolution(scene):
    # The last stage runs on 2x2 block-averaged images; the fit is judged (similarity, confidence, the
    # calibration's features) on the full-resolution targets, as the fits the calibrations were made of, and a
    # restart's confidence check too.
    m, views, r, gt, target = scene
    init = gt @ pose_vector_to_matrix([2.0, -2.0, 1.5, 4.0, -3.0, 5.0])
    cfg = RegistrationConfig(seed=4, stages=(("coarse", 2),), restarts=1)
    res = register(r, "v", views, target, init, cfg, landmarks_local=m.landmarks_local)
    assert [s["downsample"] for s in res.stages] == [2]
    full = r.render("v" + COARSE_SUFFIX, res.pose[None])[0]
    ncc = make_metric("NCC", target).score_views(full[None])[0]
    np.testing.assert_allclose(res.ncc_per_view, ncc, rtol=1e-5)
    assert res.confidence == pytest.approx(confidence_from_ncc(ncc), rel=1e-5) and r.views == views
    # 24 px over 110 mm: ~4.6 mm per pixel, so sub-pixel but not sub-millimetre
    assert landmark_rms(res.landmarks_world, apply_transform(gt, m.landmarks_local)) < 3.0


U_TRUE = np.array([1.2, -0.8, 0.6])


def _shaped_scene():
    """(shape model (3 modes), views, renderer, true pose, target) of the synthetic vertebra deformed by U_TRUE."""
    m = synthetic_vertebra()
    sm = build_shape_model("L1", m.mesh, m.landmarks_local, n_samples=300, seed=0).truncated(3)
    views = ap_lat_views(SIZE, 110.0)
    r = MeshDRRRenderer(views)
    r.add_object("v", m.mesh, modes=sm.modes)
    gt = world_pose((2.0, 1.0, -3.0), (0.5, -1.0, 1.0))
    return sm, views, r, gt, r.render("v", gt[None], U_TRUE[None])[0]


def test_nonrigid_recovers_known_shape():
    sm, views, r, gt, target = _shaped_scene()
    init = gt @ pose_vector_to_matrix([1.5, -1.0, 1.0, 2.0, -3.0, 2.0])
    res = register(r, "v", views, target, init, RegistrationConfig(mode="nonrigid", seed=0, max_evaluations=3000),
                   shape_model=sm)
    fitted = apply_transform(res.pose, sm.outer(res.shape_coefficients))
    truth = apply_transform(gt, sm.outer(U_TRUE))
    assert np.linalg.norm(fitted - truth, axis=1).mean() < 0.3, res.shape_coefficients
    assert res.landmarks_world.shape == (4, 3)
    assert res.status != RegistrationStatus.FAILED


def test_nonrigid_shape_search_stays_within_its_bound():
    """``shape_bound_sd`` bounds every shape coefficient (the pipeline searches +-1 SD): a target whose shape lies
    beyond the bound is fitted within it, where the default bound (3 SD) lets the fit go past it."""
    sm, views, r, gt, target = _shaped_scene()
    cfg = RegistrationConfig(mode="nonrigid", seed=0, max_evaluations=1500, restarts=0)
    free = register(r, "v", views, target, gt, cfg, shape_model=sm).shape_coefficients
    u = register(r, "v", views, target, gt, replace(cfg, shape_bound_sd=0.5), shape_model=sm).shape_coefficients
    assert np.abs(free).max() > 0.5, free
    assert np.all(np.abs(u) <= 0.5 + 1e-9) and u[0] > 0 > u[1], u   # towards the true 1.2 / -0.8, bounded


def test_rigid_fit_at_a_fixed_shape_follows_that_shape():
    """A warm start's rigid fit at the last fitted shape (``fixed_shape``, through the registrar): the pose is
    recovered and the fitted landmarks are that shape's; the same fit at the mean shape leaves the shape's
    effect on the landmarks as error."""
    from xdrr_ros.registration import VertebraRegistrar

    sm, views, _, gt, target = _shaped_scene()
    reg = VertebraRegistrar(RegistrationConfig(seed=2, restarts=0, coarse_faces=0))
    reg.add_model("L1", sm.mesh(), sm.landmarks(), shape_model=sm)
    init = gt @ pose_vector_to_matrix([1.5, -1.0, 1.0, 2.0, -2.0, 1.5])
    truth = apply_transform(gt, sm.landmarks(U_TRUE))
    fixed = reg.register("L1", views, target, init, fixed_shape=tuple(U_TRUE))
    mean = reg.register("L1", views, target, init)
    np.testing.assert_array_equal(fixed.shape_coefficients, U_TRUE)
    assert fixed.parameter_names == ("tx", "ty", "tz", "rx", "ry", "rz")
    assert landmark_rms(fixed.landmarks_world, truth) < 0.25   # 2.3 mm pixels
    assert landmark_rms(mean.landmarks_world, truth) > 3 * landmark_rms(fixed.landmarks_world, truth), \
        landmark_rms(mean.landmarks_world, truth)
    assert len(mean.shape_coefficients) == 0
    one = Parametrisation("scale", 3, (0.5,))      # missing trailing coefficients are 0
    np.testing.assert_array_equal(one.shape_coefficients(np.zeros((2, 7))), [[0.5, 0, 0]] * 2)


def test_fixed_shape_the_model_cannot_take_fails(scene):
    """A fixed shape without a shape model, with more coefficients than modes or non-finite ones is unusable
    input (FAILED, saying why); a non-rigid fit with a fixed shape is a wrong configuration (raises)."""
    m, views, r, gt, target = scene
    sm, sviews, sr, sgt, starget = _shaped_scene()
    cases = [(r, views, target, gt, (1.0,), None, "needs a shape model"),
             (sr, sviews, starget, sgt, (0.1, 0.2, 0.3, 0.4), sm, "4 coefficients does not fit"),
             (sr, sviews, starget, sgt, (np.nan,), sm, "non-finite")]
    for renderer, vs, tg, pose, u, model, why in cases:
        res = register(renderer, "v", vs, tg, pose, RegistrationConfig(fixed_shape=u), shape_model=model)
        assert res.status == RegistrationStatus.FAILED and why in res.message, res.message
    with pytest.raises(ValueError, match="no fixed_shape"):
        register(sr, "v", sviews, starget, sgt, RegistrationConfig(mode="nonrigid", fixed_shape=(0.1,)),
                 shape_model=sm)


def test_blank_target_fails(scene):
    m, views, r, gt, target = scene
    res = register(r, "v", views, np.zeros_like(target), gt)
    assert res.status == RegistrationStatus.FAILED and "blank" in res.message
    np.testing.assert_array_equal(res.pose, gt)
    bad = target.copy()
    bad[0, 0, 0] = np.nan
    assert register(r, "v", views, bad, gt).status == RegistrationStatus.FAILED


def test_model_outside_the_patch_fails(scene):
    m, views, r, gt, target = scene
    far = gt.copy()
    far[:3, 3] += [0.0, 0.0, 300.0]
    res = register(r, "v", views, target, far)
    assert res.status == RegistrationStatus.FAILED and "does not project" in res.message


@pytest.mark.parametrize("kind", ["noise", "elsewhere"])
def test_wrong_target_is_not_ok(scene, kind):
    m, views, r, gt, target = scene
    if kind == "noise":
        wrong = np.random.default_rng(5).random(target.shape).astype(np.float32)
    else:  # the same vertebra 25 mm away (out of the search bounds), superimposed on nothing
        wrong = r.render("v", (gt @ pose_vector_to_matrix([0, 0, 25.0, 0, 0, 0]))[None])[0]
    res = register(r, "v", views, wrong, gt, RegistrationConfig(seed=3, max_evaluations=400))
    assert res.status in (RegistrationStatus.FAILED, RegistrationStatus.LOW_CONFIDENCE), res.message


def test_registrar_rigid_and_unknown_level(scene):
    from xdrr_ros.registration import VertebraRegistrar

    m, views, _, gt, target = scene
    reg = VertebraRegistrar(RegistrationConfig(seed=4))
    sm = build_shape_model("L1", m.mesh, m.landmarks_local, n_samples=200, seed=0).truncated(2)
    reg.add_model("L1", m.mesh, m.landmarks_local, shape_model=sm)
    assert reg.levels == ("L1",)
    res = reg.register("L1", views, target, gt @ pose_vector_to_matrix([2.0, -2.0, 1.0, 4.0, 3.0, -5.0]))
    assert landmark_rms(res.landmarks_world, apply_transform(gt, m.landmarks_local)) < 0.5
    assert reg.register("T3", views, target, gt).status == RegistrationStatus.SKIPPED
    assert {"L1", "L1" + COARSE_SUFFIX} <= set(reg.renderer.object_names)
    reg.remove_model("L1")
    assert reg.levels == () and not {"L1", "L1" + COARSE_SUFFIX} & set(reg.renderer.object_names)
    assert reg.register("L1", views, target, gt).status == RegistrationStatus.SKIPPED


def test_scale_mode_recovers_uniform_scale(scene):
    m, views, r, gt, _ = scene
    truth = gt @ pose_vector_to_matrix([0, 0, 0, 0, 0, 0, 1.05])
    target = r.render("v", truth[None])[0]
    init = gt @ pose_vector_to_matrix([2.0, 1.0, -2.0, 3.0, -4.0, 2.0])
    res = register(r, "v", views, target, init, RegistrationConfig(mode="scale", seed=5))
    assert res.scale == pytest.approx(1.05, abs=0.01)
    assert res.parameter_names[6] == "s" and len(res.parameters) == 7


def test_geometry_behind_the_source_fails_cleanly(scene):
    m, views, r, gt, target = scene
    behind = gt.copy()
    behind[:3, 3] = views[0].source_position  # the vertebra sits on the AP source
    res = register(r, "v", views, target, behind)
    assert res.status == RegistrationStatus.FAILED
    assert r.views == views


def test_auxiliary_target_steers_the_fit_by_its_weight(scene):
    """A second target per view (the X-ray patch's role) at another pose: weight 0 ignores it; a heavy weight
    pulls the fit onto it; a non-finite auxiliary target fails with its reason."""
    m, views, r, gt, target = scene
    other = gt @ pose_vector_to_matrix([3.0, 0.0, -2.0, 0.0, 0.0, 0.0])
    aux = r.render("v", other[None])[0]
    init = gt @ pose_vector_to_matrix([1.5, 1.0, -1.0, 3.0, -2.0, 2.0])
    truth, moved = (apply_transform(p, m.landmarks_local) for p in (gt, other))
    plain = register(r, "v", views, target, init, RegistrationConfig(seed=3), landmarks_local=m.landmarks_local,
                     auxiliary_targets=aux)
    assert landmark_rms(plain.landmarks_world, truth) < 0.5
    pulled = register(r, "v", views, target, init, RegistrationConfig(seed=3, auxiliary_weight=10.0),
                      landmarks_local=m.landmarks_local, auxiliary_targets=aux)
    assert landmark_rms(pulled.landmarks_world, moved) < 1.0 < landmark_rms(pulled.landmarks_world, truth)
    bad = aux.copy()
    bad[1, 3, 3] = np.inf
    failed = register(r, "v", views, target, init, RegistrationConfig(auxiliary_weight=1.0), auxiliary_targets=bad)
    assert failed.status == RegistrationStatus.FAILED and "auxiliary target of view 1" in failed.message
