# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Spine model: clinical measures, robust fit / regularisation, initialisation and triangulation, with
known answers (seeded)."""
import numpy as np
import pytest

from xdrr_ros.anatomy.vertebra import VertebraModel
from xdrr_ros.drr.synthetic import ap_lat_views
from xdrr_ros.evaluation.synthetic import synthetic_vertebra
from xdrr_ros.geometry.pose import apply_transform, pose_vector_to_matrix
from xdrr_ros.spine import (centres_from_picks, clinical_measures, cobb_angles, confidence_weight, regularise,
                            spine_statistics, triangulate)
from xdrr_ros.spine.regularisation import expected_landmark_rms_mm
from xdrr_ros.spine.synthetic import synthetic_spine
from xdrr_ros.spine.update import moved_models

LEVELS = [f"T{i}" for i in range(1, 13)] + ["L1", "L2"]


def _deformity(cobb, apex="T8", half_span=2):
    """Frontal tilts (phantom profile: end vertebrae apex -+ half_span at -+ cobb / 2, zero from 2 spans)."""
    a = LEVELS.index(apex)
    out = []
    for i in range(len(LEVELS)):
        ds = i - a
        out.append(0.5 * cobb * np.sin(np.pi * -ds / (2 * half_span)) if abs(ds) <= 2 * half_span else 0.0)
    return out


def test_synthetic_spine_gives_back_cobb_kyphosis_lordosis_and_avr():
    rng = np.random.default_rng(4)
    frontal = _deformity(38.0)                                   # Cobb 38 between T6 and T10
    kyph = 42.0                                                  # T1 -> T12 sagittal tilt goes +21 -> -21
    sagittal = list(np.linspace(kyph / 2, -kyph / 2, 12)) + [-15.0, -3.0]   # lordosis L1-L2 = 12
    axial = rng.uniform(-15, 15, len(LEVELS))
    m = clinical_measures(synthetic_spine(LEVELS, frontal, sagittal, axial))
    main = m.cobb_angles[0]
    assert main.angle_deg == pytest.approx(38.0, abs=0.5)
    assert (main.superior_end_vertebra, main.inferior_end_vertebra) == ("T6", "T10")
    assert m.kyphosis_t1_t12 == pytest.approx(kyph, abs=0.5)
    assert m.kyphosis_t4_t12 == pytest.approx(sagittal[3] - sagittal[11], abs=0.5)
    assert m.lordosis == pytest.approx(12.0, abs=0.5) and m.lordosis_levels == ("L1", "L2")
    np.testing.assert_allclose([m.axial_rotation[lv] for lv in LEVELS], axial, atol=0.5)
    fields = m.message_fields()                                  # the message's radians
    assert fields["kyphosis_t1_t12"] == pytest.approx(np.deg2rad(m.kyphosis_t1_t12))
    assert fields["axial_rotation_labels"] == LEVELS and fields["cobb_angles"][0][1:] == ("T6", "T10", "coronal")


def test_cobb_end_vertebrae_ignore_small_wiggles_and_find_two_curves():
    tilt = {"T1": 0.0, "T2": 1.0, "T3": 0.5, "T4": 10.0, "T5": 20.0, "T6": 5.0, "T7": -10.0, "T8": -12.0,
            "T9": -11.0, "T10": 3.0}
    curves = cobb_angles(tilt, min_cobb_deg=5.0)
    assert [(c.superior_end_vertebra, c.inferior_end_vertebra) for c in curves] == [
        ("T5", "T8"), ("T1", "T5"), ("T8", "T10")]
    assert curves[0].angle_deg == pytest.approx(32.0)
    assert cobb_angles({"T1": 0.0, "T2": 2.0, "T3": 1.0}) == []


def _chain(n=8, seed=0):
    """A synthetic spine of n synthetic vertebrae (poses with a curve) and its statistics (its own poses as
    the template: the truth sits at the prior's mean)."""
    labels = LEVELS[:n]
    rng = np.random.default_rng(seed)
    poses = synthetic_spine(labels, rng.uniform(-6, 6, n), np.linspace(10, -10, n), rng.uniform(-5, 5, n))
    v = synthetic_vertebra()
    models = {lv: VertebraModel(lv, v.mesh, v.landmarks_local, poses[lv]) for lv in labels}
    return models, spine_statistics(models)


def test_low_confidence_outlier_is_pulled_to_its_neighbours_confident_ones_barely_move():
    truth, stats = _chain()
    rng = np.random.default_rng(1)
    observed, weights = {}, {}
    for lv, m in truth.items():
        pose = m.pose.copy()
        pose[:3, 3] += rng.normal(0, 0.2, 3)                      # small registration noise
        observed[lv] = VertebraModel(lv, m.mesh, m.landmarks_local, pose)
        weights[lv] = confidence_weight(0, 0.97)                  # OK
    bad = "T5"
    observed[bad].pose[:3, 3] += [10.0, 0.0, 0.0]                 # displaced by 10 mm
    weights[bad] = confidence_weight(1, 0.5)                      # LOW_CONFIDENCE
    prediction = stats.predict({lv: observed[lv].pose for lv in truth if lv != bad}, bad)
    reg = regularise(stats, observed, weights)

    def rms(a, b):
        return float(np.sqrt(((a - b) ** 2).sum(-1).mean()))

    back = rms(reg.models[bad].landmarks_world(), truth[bad].landmarks_world())
    assert back < 2.0, back            # from 10 mm (1.4 mm measured): the pull of its small data weight
    assert rms(reg.models[bad].pose[:3, 3][None], prediction[:3, 3][None]) < 2.0
    assert reg.corrected == [bad] and reg.correction_mm[bad] > 8.0
    for lv in truth:
        if lv != bad:
            assert reg.correction_mm[lv] < 0.3, (lv, reg.correction_mm[lv])


def test_a_scoliotic_curve_seen_with_low_confidence_is_not_drawn_flatter():
    """Exact but low-confidence registrations (NCC 0.8: weight 0.03) and exact detections of a 50 deg curve,
    regularised with the statistics of an upright template: the shipped SD scale (3 x lateral bending) keeps
    the Cobb angle within 1 deg; the healthy SDs flatten it by more than 3 deg (what the pipeline showed)."""
    v = synthetic_vertebra()
    sagittal = np.linspace(20, -20, len(LEVELS))
    template = synthetic_spine(LEVELS, np.zeros(len(LEVELS)), sagittal, np.zeros(len(LEVELS)))
    stats = spine_statistics({lv: VertebraModel(lv, v.mesh, v.landmarks_local, p) for lv, p in template.items()})
    truth = {lv: VertebraModel(lv, v.mesh, v.landmarks_local, p)
             for lv, p in synthetic_spine(LEVELS, _deformity(50.0, "T8", 4), sagittal, np.zeros(len(LEVELS))).items()}
    assert clinical_measures({lv: m.pose for lv, m in truth.items()}).main_cobb_deg == pytest.approx(50.0, abs=0.5)
    weights = {lv: confidence_weight(1, 0.8) for lv in truth}
    centres = {lv: m.pose[:3, 3] for lv, m in truth.items()}

    def cobb(**kw):
        reg = regularise(stats, truth, weights, centres=centres, **kw)
        return clinical_measures({lv: m.pose for lv, m in reg.models.items()}).main_cobb_deg

    assert cobb() == pytest.approx(50.0, abs=1.0)                # 49.5 measured
    assert cobb(prior_sd_scale=1.0) < 47.0                       # 46.3 measured


def test_detections_hold_a_low_confidence_spine_and_do_not_move_a_confident_one():
    """The body-centre detections as a second observation: registrations that all drifted 6 mm together
    with low confidence (their neighbours agree, so the prior cannot tell) come back towards the
    detections; confident registrations are barely moved by detections 4 mm off."""
    truth, stats = _chain()
    rng = np.random.default_rng(2)
    drift = np.array([6.0, 0.0, 0.0])
    centres = {lv: m.pose[:3, 3] + rng.normal(0, 2.0, 3) for lv, m in truth.items()}   # the detector's SD

    def moved(shift, status, conf, detections):
        obs = {lv: VertebraModel(lv, m.mesh, m.landmarks_local, m.pose.copy()) for lv, m in truth.items()}
        for m in obs.values():
            m.pose[:3, 3] += shift
        reg = regularise(stats, obs, {lv: confidence_weight(status, conf) for lv in obs}, centres=detections)
        return np.mean([np.linalg.norm(reg.models[lv].pose[:3, 3] - truth[lv].pose[:3, 3]) for lv in obs])

    assert moved(drift, 1, 0.4, None) > 5.5                  # without detections: the drift stays
    assert moved(drift, 1, 0.4, centres) < 2.0               # with them: back within the detection noise (1.5)
    wrong = {lv: truth[lv].pose[:3, 3] + [0.0, 4.0, 0.0] for lv in truth}
    assert moved(np.zeros(3), 0, 0.97, wrong) < 0.3          # confident: the detections barely pull


def test_global_motion_is_recovered_from_the_registrations_despite_a_wrong_one():
    """The spine's global motion between two pairs: a weighted rigid fit of the last landmarks onto the new
    registrations, with one vertebra 15 mm off at full confidence and one of zero weight anywhere."""
    from xdrr_ros.spine.update import global_motion

    last, _ = _chain()
    centre = np.mean([m.pose[:3, 3] for m in last.values()], axis=0)
    motion = pose_vector_to_matrix([2.0, -1.5, 1.0, 1.5, -1.0, 2.0])
    motion[:3, 3] += centre - motion[:3, :3] @ centre                       # about the spine's centre
    new = moved_models(last, motion)
    new["T3"].pose[:3, 3] += [15.0, 0.0, 0.0]
    new["T6"].pose[:3, 3] += [0.0, 40.0, 0.0]
    weights = {lv: 1.0 for lv in new} | {"T6": 0.0}
    g = global_motion(last, new, weights)
    ref = np.array([m.landmarks_world() for lv, m in last.items() if lv not in ("T3", "T6")]).reshape(-1, 3)
    off = np.linalg.norm(apply_transform(g, ref) - apply_transform(motion, ref), axis=1)
    assert off.max() < 0.3, off.max()         # the outlier hardly pulls (Cauchy weight)
    assert np.allclose(global_motion(last, new, {lv: 0.0 for lv in new}), np.eye(4))


def test_detected_motion_moves_the_last_spine_onto_new_detections_without_a_twist_about_its_axis():
    """An update's warm start from body-centre detections of the new pair: the last result moved by their rigid
    fit. A motion of 2 mm and 1.5 deg about the spine's centre (axes across the spine), detections with 1 mm
    noise and one 25 mm off, is recovered to 0.5 mm on average (< 1 mm at every vertebra) from 4 mm; a twist
    about the spine's own axis, which centres of a nearly straight spine do not determine, is left out (a full
    rigid fit of noisy centres invents one)."""
    from scipy.spatial.transform import Rotation

    from xdrr_ros.geometry.vertebra_frame import body_centre
    from xdrr_ros.spine.update import _robust_rigid, detected_motion

    last, _ = _chain(14)
    centre = np.mean([m.pose[:3, 3] for m in last.values()], axis=0)
    motion = pose_vector_to_matrix([2.0, -1.0, 1.0, 1.5, -1.0, 0.0])        # mm, then deg about x, y (no twist)
    motion[:3, 3] += centre - motion[:3, :3] @ centre
    truth = moved_models(last, motion)
    rng = np.random.default_rng(5)
    centres = {lv: body_centre(m.landmarks_world()) + rng.normal(0.0, 1.0, 3) for lv, m in truth.items()}
    centres["T9"] = centres["T9"] + [25.0, 0.0, 0.0]
    moved = moved_models(last, detected_motion(last, centres))
    off = [np.linalg.norm(moved[lv].landmarks_world() - truth[lv].landmarks_world(), axis=1).mean() for lv in truth]
    before = [np.linalg.norm(last[lv].landmarks_world() - truth[lv].landmarks_world(), axis=1).mean() for lv in truth]
    # measured: 0.52 mm on average, 0.94 mm at worst (the ends: the rotation's error), from 4.0 (2.7-5.9) mm
    assert np.mean(off) < 0.6 and max(off) < 1.0 and min(before) > 2.5, (off, before)

    noisy = {lv: body_centre(m.landmarks_world()) + rng.normal(0.0, 2.0, 3) for lv, m in last.items()}
    g = detected_motion(last, noisy)
    a = np.array([body_centre(m.landmarks_world()) for m in last.values()])
    axis = np.linalg.svd(a - a.mean(0))[2][0]

    def twist_deg(m):
        return float(np.degrees(Rotation.from_matrix(m[:3, :3]).as_rotvec() @ axis))

    full = _robust_rigid(a[:, None], np.array([noisy[lv] for lv in last])[:, None], np.ones(len(a)), 4.0, 10)
    assert abs(twist_deg(g)) < 1e-6 and abs(twist_deg(full)) > 2.0, twist_deg(full)   # measured: 0 and -5.7 deg
    assert np.allclose(detected_motion(last, {"T1": a[0], "T2": a[1]}), np.eye(4))     # too few to fit


def test_update_holds_poor_registrations_near_the_moved_last_result_and_follows_confident_ones():
    """The update's regularisation with the last result moved by the global motion as a prediction: poor
    registrations (all 14 low confidence, each 4 mm off at random) end much nearer the truth than without
    the prediction; a confident registration of a vertebra that really moved 2 mm against the others is
    followed, not pulled back to the prediction."""
    from xdrr_ros.spine.update import regularise_update

    last, stats = _chain(14)
    motion = pose_vector_to_matrix([1.5, 1.0, -2.0, 1.0, 1.0, -1.0])
    truth = moved_models(last, motion)
    rng = np.random.default_rng(3)

    def update(new, weights, with_prediction=True):
        if with_prediction:
            return regularise_update(stats, last, new, weights, motion_prior_sd_mm=1.5)
        return regularise(stats, new, weights)

    def error(reg, lv):
        return float(np.linalg.norm(reg.models[lv].landmarks_world() - truth[lv].landmarks_world(), axis=1).mean())

    poor = moved_models(last, motion)
    for m in poor.values():
        m.pose[:3, 3] += rng.normal(0.0, 4.0 / np.sqrt(3.0), 3)
    weights = {lv: confidence_weight(1, 0.6) for lv in poor}
    held, free = update(poor, weights), update(poor, weights, with_prediction=False)
    own = np.mean([np.linalg.norm(poor[lv].landmarks_world() - truth[lv].landmarks_world(), axis=1).mean()
                   for lv in truth])
    e_held, e_free = (np.mean([error(r, lv) for lv in truth]) for r in (held, free))
    # measured: registrations 4.0 mm, without the prediction 2.6 mm, with it 1.7 mm (the global motion's own
    # error from 14 poor registrations)
    assert e_held < 0.5 * own and e_held < 0.75 * e_free, (own, e_free, e_held)
    assert held.weights == free.weights == weights                 # the registrations' own weights are reported
    with pytest.raises(ValueError, match="SD"):
        regularise(stats, poor, weights, predicted={lv: m.landmarks_world() for lv, m in last.items()})

    truth["T4"].pose[:3, 3] += [0.0, 2.0, 0.0]                     # T4 moved against the others
    exact = moved_models(truth, np.eye(4))
    reg = update(exact, {lv: confidence_weight(0, 0.97) for lv in exact})
    assert error(reg, "T4") < 0.3 and max(reg.correction_mm.values()) < 0.3, reg.correction_mm


def test_confidence_weights_are_inverse_error_variances_of_the_calibration():
    # the table's ends: (sqrt(3) 0.5 mm / r)^2 with r = 0.79 mm (the confident bin: 1.2, capped at 1) and
    # 8.38 mm (the worst)
    assert confidence_weight(0, 0.99) == 1.0 and confidence_weight(0, 0.955) < 1.0
    assert confidence_weight(1, 0.74) == pytest.approx(3 * 0.25 / 8.38 ** 2) == confidence_weight(1, 0.2)
    assert expected_landmark_rms_mm(0.87) == pytest.approx(2.84)
    mid = expected_landmark_rms_mm(0.5 * (0.87 + 0.93))                  # log-linear between table rows
    assert mid == pytest.approx(np.sqrt(2.84 * 1.59))
    grid = [confidence_weight(1, c) for c in np.linspace(0.5, 1.0, 26)]
    assert all(b >= a for a, b in zip(grid, grid[1:]))                  # more confident, never less weight
    assert confidence_weight(2, 0.9) == pytest.approx(1e-3) and confidence_weight(3, 0.9) == 0.0


def test_a_registration_weighs_by_its_ncc_not_by_its_calibrated_confidence():
    from xdrr_ros.registration.result import RegistrationResult, RegistrationStatus
    from xdrr_ros.spine import result_weight

    res = RegistrationResult(RegistrationStatus.LOW_CONFIDENCE, "", np.eye(4), np.eye(4), confidence=0.02,
                             ncc_per_view=np.array([0.97, 0.93]))
    assert result_weight(res) == pytest.approx(confidence_weight(1, 0.93))
    failed = RegistrationResult(RegistrationStatus.FAILED, "", np.eye(4), np.eye(4), ncc_per_view=np.array([0.9, 0.9]))
    assert result_weight(failed) == pytest.approx(1e-3)


def test_triangulation_recovers_points_and_reports_residuals():
    views = ap_lat_views(512, 200.0)
    rng = np.random.default_rng(2)
    pts = rng.uniform(-40, 40, (5, 3))
    picks = [v.project(pts) for v in views]
    tri = triangulate(views, picks)
    np.testing.assert_allclose(tri.points, pts, atol=1e-6)
    assert np.all(tri.residual_px < 1e-6) and np.all(tri.ray_gap_mm < 1e-6)
    off = [picks[0], picks[1] + [0.0, 3.0]]                       # v disagrees by 3 px in the lateral view
    tri = triangulate(views, off)
    assert np.all(tri.residual_px > 0.5) and np.all(tri.ray_gap_mm > 0.5)


def test_centres_from_picks_by_label():
    views = ap_lat_views(512, 200.0)
    pts = {"T1": np.array([1.0, 2.0, 30.0]), "T2": np.array([-3.0, 1.0, 5.0])}
    centres, quality = centres_from_picks(views, {lv: (views[0].project(p), views[1].project(p))
                                                  for lv, p in pts.items()})
    for lv, p in pts.items():
        np.testing.assert_allclose(centres[lv], p, atol=1e-6)
        assert quality[lv][0] < 1e-6 and quality[lv][1] < 1e-6
