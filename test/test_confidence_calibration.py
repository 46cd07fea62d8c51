# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Calibrated failure detection: the logistic calibration, its threshold, its use by register(), the faults."""
import dataclasses

import numpy as np
import pytest

from xdrr_ros.drr.renderer import MeshDRRRenderer
from xdrr_ros.drr.synthetic import ap_lat_views
from xdrr_ros.evaluation import failure_detection as fd
from xdrr_ros.evaluation.synthetic import synthetic_vertebra, world_pose
from xdrr_ros.geometry.pose import pose_vector_to_matrix
from xdrr_ros.registration import (XRAY_WEIGHT, RegistrationConfig, RegistrationStatus, add_registration_object,
                                   register)
from xdrr_ros.registration.calibration import (FEATURES, SHIPPED_CALIBRATIONS, CalibrationError,
                                               ConfidenceCalibration, fit_calibration, fit_features, isotonic,
                                               load_calibration, ok_threshold, smoothed)
from xdrr_ros.registration.result import classify_calibrated


def _synthetic_fits(n, seed):
    """Features of n fits whose truth is 'good' exactly when the worse view's NCC exceeds 0.8."""
    rng = np.random.default_rng(seed)
    ncc = rng.uniform(0.2, 1.0, (n, 2))
    x = np.array([fit_features(v, v, rng.uniform(-5, 5, 6), False, True, 5.0, 10.0) for v in ncc])
    return x, ncc.min(1) > 0.8


def test_features_have_known_values():
    f = fit_features([0.9, 0.7], [0.95, 0.85], [1.0, -2.5, 0.5, 3.0, -6.0, 1.0], True, False, 5.0, 10.0)
    np.testing.assert_allclose(f, [0.7, 0.8, 0.2, 0.85, 0.5, 0.6, 1.0, 0.0])
    assert len(f) == len(FEATURES)


def test_threshold_keeps_the_allowed_share_of_bad_fits():
    p = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.97, 0.99])
    good = np.array([0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1], bool)  # 10 bad, the best bad at 0.95
    t = ok_threshold(p, good, 0.1)  # one bad fit of ten may pass: midway between 0.9 and the next good, 0.97
    assert t == pytest.approx(0.935) and ((p >= t) & ~good).sum() == 1
    t0 = ok_threshold(p, good, 0.0)  # none may pass: midway between 0.95 and 0.97
    assert t0 == pytest.approx(0.96) and ((p >= t0) & ~good).sum() == 0


def test_isotonic_regression_is_monotone_and_pools_violators():
    kx, kp = isotonic([1, 2, 3, 4, 5, 6], [0, 1, 0, 0, 1, 1])
    assert np.all(np.diff(kp) >= 0) and np.all(np.diff(kx) >= 0)
    np.testing.assert_allclose(np.interp([1, 2.5, 6], kx, kp), [0.0, 1 / 3, 1.0])


def test_pseudo_counts_keep_finite_blocks_off_0_and_1():
    """Laplace's rule on the pooled blocks: 3 bad then 4 good fits -> 1/5 and 5/6, not 0 and 1; a small block
    that would overtake a larger one above it is held level (still non-decreasing)."""
    kx, kp = isotonic([1, 2, 3, 4, 5, 6, 7], [0, 0, 0, 1, 1, 1, 1], pseudo_counts=2.0)
    np.testing.assert_allclose(np.interp([1, 7], kx, kp), [1 / 5, 5 / 6])
    # blocks 0/1, 1/8, 1/1 -> 1/3, 2/10, 2/3: the second is held at the first's 1/3
    _, kp = isotonic(np.arange(10), [0, 1, 0, 0, 0, 0, 0, 0, 0, 1], pseudo_counts=2.0)
    np.testing.assert_allclose(kp, [1 / 3] * 4 + [2 / 3] * 2)
    x, good = _synthetic_fits(400, 0)
    p = fit_calibration(x, good).probability(x)
    assert 0 < p.min() and p.max() < 1


def test_fitted_calibration_separates_and_round_trips():
    x, good = _synthetic_fits(400, 0)
    cal = fit_calibration(x, good, max_false_ok=0.05, provenance={"what": "synthetic"})
    ok = cal.ok(x)
    assert (ok & ~good).sum() <= 0.05 * (~good).sum()
    assert (ok & good).sum() >= 0.8 * good.sum()
    xt, gt = _synthetic_fits(400, 1)  # unseen fits behave alike
    okt = cal.ok(xt)
    assert (okt & ~gt).sum() <= 0.1 * (~gt).sum() and (okt & gt).sum() >= 0.7 * gt.sum()
    p = cal.probability(x)
    assert np.all(np.diff(p[np.argsort(x[:, 3])]) >= -1e-12)  # monotone in the score
    back = ConfidenceCalibration.from_json(cal.to_json())
    np.testing.assert_allclose(back.probability(x), p)
    assert back.score_threshold == cal.score_threshold and back.provenance["what"] == "synthetic"


def test_fits_on_a_bound_or_not_stabilised_never_pass():
    x, good = _synthetic_fits(200, 4)
    cal = fit_calibration(x, good)
    perfect = fit_features([0.99, 0.99], [0.99, 0.99], np.zeros(6), False, True, 5.0, 10.0)
    assert cal.ok(perfect) and cal.why_not_ok(perfect) == ""
    for at_bound, converged, why in ((True, True, "bound"), (False, False, "stabilised")):
        f = fit_features([0.99, 0.99], [0.99, 0.99], np.zeros(6), at_bound, converged, 5.0, 10.0)
        assert not cal.ok(f) and cal.probability(f) == 0.0 and why in cal.why_not_ok(f)
    both = fit_features([0.5, 0.5], [0.5, 0.5], np.zeros(6), True, False, 5.0, 10.0)
    assert cal.why_not_ok(both) == ("calibrated P(error < 2 mm) 0.00: parameter(s) at the search bound; "
                                    "evaluation cap reached before the parameters stabilised; "
                                    f"smoothed NCC 0.500 < {cal.score_threshold:.3f}")


def test_ok_needs_the_probability_floor_just_above_the_threshold():
    """Between the last block with bad fits (P 0.2) and the first all-good one (P 0.98) the probability is
    interpolated: a fit there passes the score threshold but is OK only from P >= 0.9 on, and says why not."""
    cal = ConfidenceCalibration((0.5, 0.9, 0.95, 1.0), (0.2, 0.2, 0.98, 0.98), score_threshold=0.92)

    def fit(score):
        return fit_features([score, score], [score, score], np.zeros(6), False, True, 5.0, 10.0)

    assert cal.probability(fit(0.93)) == pytest.approx(0.2 + 0.6 * 0.78)       # 0.668: above the threshold
    assert not cal.ok(fit(0.93)) and "below P 0.90" in cal.why_not_ok(fit(0.93))
    edge = 0.9 + 0.05 * (0.9 - 0.2) / 0.78                                       # P = 0.9 there
    assert not cal.ok(fit(edge - 1e-4)) and cal.ok(fit(edge + 1e-4)) and cal.ok(fit(0.99))
    assert dataclasses.replace(cal, min_ok_probability=0.0).ok(fit(0.93))       # the threshold alone
    np.testing.assert_array_equal(cal.ok(np.stack([fit(0.93), fit(0.99)])), [False, True])


def test_unusable_calibration_files_say_why(tmp_path):
    with pytest.raises(CalibrationError, match="no confidence calibration"):
        load_calibration(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"features": ["ncc_min"]}')
    with pytest.raises(CalibrationError, match="features"):
        load_calibration(bad)
    bad.write_text("not json")
    with pytest.raises(CalibrationError, match="malformed"):
        load_calibration(bad)


def test_calibrated_status_rules():
    x, good = _synthetic_fits(200, 2)
    cal = fit_calibration(x, good)
    perfect = fit_features([0.99, 0.98], [0.99, 0.98], np.zeros(6), False, True, 5.0, 10.0)
    poor = fit_features([0.5, 0.45], [0.5, 0.45], np.zeros(6), False, True, 5.0, 10.0)
    assert classify_calibrated(cal, perfect, 0.98)[0] == RegistrationStatus.OK
    status, message, p = classify_calibrated(cal, poor, 0.45)
    assert status == RegistrationStatus.LOW_CONFIDENCE and "calibrated P(error < 2 mm)" in message and p < 0.5
    assert f"smoothed NCC 0.450 < {cal.score_threshold:.3f}" in message
    status, message, _ = classify_calibrated(cal, poor, 0.1)
    assert status == RegistrationStatus.FAILED and message.startswith("final similarity too low (confidence 0.10")


@pytest.fixture(scope="module")
def scene():
    m = synthetic_vertebra()
    views = ap_lat_views(48, 110.0)
    r = MeshDRRRenderer(views)
    add_registration_object(r, "v", m.mesh)
    gt = world_pose((3.0, -2.0, 5.0), (1.0, 2.0, -1.0))
    init = gt @ pose_vector_to_matrix([2.0, -1.0, 1.5, -4.0, 3.0, 2.0])
    return m, views, r, r.render("v", gt[None])[0], init


def test_smoothing_restores_the_ncc_of_a_correct_fit_on_a_noisy_target(scene):
    m, views, r, target, init = scene
    noisy = target + np.random.default_rng(0).normal(0, 1, target.shape) * target.std(axis=(1, 2), keepdims=True)
    from xdrr_ros.similarity import make_metric

    raw = make_metric("NCC", noisy).score_views(target[None])[0]
    smooth = make_metric("NCC", smoothed(noisy)).score_views(smoothed(target)[None])[0]
    assert raw.max() < 0.75 and smooth.min() > 0.9


def test_register_applies_a_matching_calibration_only(scene):
    """A perfect fit is OK under the raw rule; a calibration that trusts nothing makes it LOW_CONFIDENCE,
    and a calibration for another metric, or for fits with (without) the X-ray target, is not applied to fits
    without (with) one."""
    m, views, r, target, init = scene
    x, good = _synthetic_fits(200, 3)
    distrust = dataclasses.replace(fit_calibration(x, good), score_threshold=1.01)
    kw = {"landmarks_local": m.landmarks_local}
    raw = register(r, "v", views, target, init, RegistrationConfig(seed=1, restarts=0), **kw)
    assert raw.status == RegistrationStatus.OK
    cal = register(r, "v", views, target, init, RegistrationConfig(seed=1, restarts=0, calibration=distrust), **kw)
    assert cal.status == RegistrationStatus.LOW_CONFIDENCE and "calibrated" in cal.message
    np.testing.assert_allclose(cal.pose, raw.pose)  # the calibration judges, it does not change the fit
    other = dataclasses.replace(distrust, metric="NGI")
    res = register(r, "v", views, target, init, RegistrationConfig(seed=1, restarts=0, calibration=other), **kw)
    assert res.status == RegistrationStatus.OK and res.confidence == raw.confidence
    with_xray = dataclasses.replace(distrust, auxiliary_weight=2.0)
    cfg = RegistrationConfig(seed=1, restarts=0, calibration=with_xray, auxiliary_weight=2.0)
    assert register(r, "v", views, target, init, cfg, **kw).status == RegistrationStatus.OK   # no X-ray target
    res = register(r, "v", views, target, init, cfg, auxiliary_targets=target, **kw)
    assert res.status == RegistrationStatus.LOW_CONFIDENCE and "calibrated" in res.message
    cfg = RegistrationConfig(seed=1, restarts=0, calibration=distrust, auxiliary_weight=2.0)
    assert register(r, "v", views, target, init, cfg, auxiliary_targets=target, **kw).status == RegistrationStatus.OK


def test_shipped_calibration_trusts_a_perfect_fit_and_not_a_wrong_one():
    cal = load_calibration()
    # fitted on fits with the X-ray target, as the registration node and the pipeline make them
    assert cal.applies_to("NCC", "rigid", XRAY_WEIGHT) and not cal.applies_to("NCC", "rigid")
    assert SHIPPED_CALIBRATIONS["rigid"].is_file()
    assert cal.provenance["test_variants"] and not set(cal.provenance["test_variants"]) & set(
        cal.provenance["calibration_variants"])
    perfect = fit_features([0.99, 0.99], [0.99, 0.99], [0.5, -0.3, 0.2, 1.0, -1.0, 0.5], False, True, 5.0, 10.0)
    wrong = fit_features([0.35, 0.5], [0.4, 0.55], [7.0, 3.0, -2.0, 12.0, 4.0, 1.0], True, False, 5.0, 10.0)
    assert cal.ok(perfect) and not cal.ok(wrong) and cal.probability(perfect) > cal.probability(wrong)


def test_the_pipeline_has_its_own_non_rigid_calibration():
    from xdrr_ros.evaluation.pipeline import pipeline_config

    cal = load_calibration(mode="nonrigid")
    shipped = SHIPPED_CALIBRATIONS
    assert shipped["nonrigid"].is_file() and shipped["nonrigid"] != shipped["rigid"]
    assert cal.applies_to("NCC", "nonrigid", XRAY_WEIGHT) and not cal.applies_to("NCC", "rigid", XRAY_WEIGHT)
    assert not load_calibration().applies_to("NCC", "nonrigid", XRAY_WEIGHT)
    assert not cal.applies_to("NCC", "nonrigid")       # fits without the X-ray target keep the raw rule
    assert "--mode nonrigid" in cal.provenance["command"] and not set(cal.provenance["test_variants"]) & set(
        cal.provenance["calibration_variants"])
    perfect = fit_features([0.99, 0.99], [0.998, 0.997], [0.5, -0.3, 0.2, 1.0, -1.0, 0.5], False, True, 6.0, 11.0)
    wrong = fit_features([0.6, 0.7], [0.7, 0.75], [7.0, 3.0, -2.0, 12.0, 4.0, 1.0], True, True, 6.0, 11.0)
    assert cal.ok(perfect) and not cal.ok(wrong)
    cfg = pipeline_config()
    assert cfg.mode == "nonrigid" and cfg.calibration == cal
    assert cfg.auxiliary_weight == XRAY_WEIGHT == cal.auxiliary_weight   # the pipeline's fits are the calibrated ones
    # the shipped non-rigid calibration was fitted on fits of this search
    assert cfg.shape_bound_sd == 1.0 and pipeline_config(shape_bound_sd=3.0).shape_bound_sd == 3.0
    assert pipeline_config(calibrated=False).calibration is None and pipeline_config("NGI").calibration is None
    with pytest.raises(CalibrationError, match="no calibration is shipped for mode 'scale'"):
        load_calibration(mode="scale")


def test_faults_change_the_target_as_documented():
    rng = np.random.default_rng(0)
    images = rng.uniform(0, 10, (2, 8, 8)).astype(np.float32)
    xray = -images
    crop = (["pa", "lat"], images, xray)
    assert fd.faulty_target("none", crop, rng) is crop
    _, swapped, swapped_xray = fd.faulty_target("wrong_view", crop, rng)
    np.testing.assert_array_equal(swapped, images[::-1])
    np.testing.assert_array_equal(swapped_xray, xray[::-1])      # the views' radiographs are swapped too
    assert not fd.faulty_target("blank", crop, rng)[1].any()
    sat = fd.faulty_target("saturated", crop, rng)[1]
    np.testing.assert_allclose(sat.max(axis=(1, 2)), 0.4 * images.max(axis=(1, 2)), rtol=1e-6)
    noisy = fd.faulty_target("noise", crop, rng)[1]
    assert 0.7 < (noisy - images).std() / images.std() < 1.3
    for fault in ("blank", "saturated", "noise"):      # faults of the translated target: the X-ray patch stays
        assert fd.faulty_target(fault, crop, rng)[2] is xray
    neighbour, other = ("n", 1, 2), images + 100.0
    assert fd.faulty_target("wrong_vertebra", crop, rng, neighbour=neighbour) is neighbour
    moved = ("s", other, other - 50.0)
    views, shifted, shifted_xray = fd.faulty_target("shifted_10mm", crop, rng, shifted=moved)
    assert views == ["pa", "lat"]                          # the unshifted crop's geometry
    np.testing.assert_array_equal(shifted[0], other[0])  # the first view's patch is the shifted crop's
    np.testing.assert_array_equal(shifted[1], images[1])
    np.testing.assert_array_equal(shifted_xray, np.stack([other[0] - 50.0, xray[1]]))
    assert fd.faulty_target("initial_10mm", crop, rng, shifted=moved) is moved
    with pytest.raises(ValueError):
        fd.faulty_target("gremlins", crop, rng)


def test_fault_inputs_crop_only_what_the_faults_need_and_deliver_them():
    """``_fault_inputs`` crops the neighbour and the 10 mm-shifted models only when a fault asks for them, and
    ``with_fault`` hands each fault its own crop (the neighbour's for wrong_vertebra, the shifted one's first view
    for shifted_10mm, all of it for initial_10mm, whose registration starts at the shifted model)."""
    from dataclasses import dataclass

    @dataclass
    class Model:
        pose: np.ndarray

    def crop(models, label):
        z = float(models[label].pose[2, 3])
        return [label, z], np.full((2, 2, 2), z, np.float32), None

    rng = np.random.default_rng(0)
    init, near = Model(np.eye(4)), Model(np.eye(4))
    near.pose[2, 3] = 30.0
    moved = fd._shifted(init, fd.SHIFT_MM)
    args = (({"T8": init}, "T8"), ({"T7": near}, "T7"), ({"T8": moved}, "T8"))
    none_only = fd._fault_inputs(crop, ["none"], *args)
    assert none_only.neighbour is None and none_only.shifted is None
    inputs = fd._fault_inputs(crop, ["wrong_vertebra", "initial_10mm"], *args)
    views, images, _ = inputs.with_fault("wrong_vertebra", rng)
    assert views == ["T7", 30.0] and np.all(images == 30.0)
    views, images, _ = inputs.with_fault("shifted_10mm", rng)
    assert views == ["T8", 0.0] and np.all(images[0] == fd.SHIFT_MM) and np.all(images[1] == 0.0)
    views, images, _ = inputs.with_fault("initial_10mm", rng)
    assert views == ["T8", fd.SHIFT_MM] and np.all(images == fd.SHIFT_MM)
    assert fd._start("initial_10mm", init, moved)[2, 3] == fd.SHIFT_MM and fd._start("none", init, moved)[2, 3] == 0


def test_rates_count_detections_and_false_alarms():
    rows = [{"good": g, "status": s, "condition": "oracle", "fault": "none", "features": [0.0] * len(FEATURES)}
            for g, s in [(True, "OK"), (True, "LOW_CONFIDENCE"), (False, "FAILED"), (False, "OK"),
                         (False, "LOW_CONFIDENCE")]]
    r = fd.rates(rows)
    assert (r["n_good"], r["n_bad"], r["detected"], r["false_alarms"], r["ok_above_2mm"]) == (2, 3, 2, 1, 1)
    assert r["detection_rate"] == pytest.approx(2 / 3) and r["false_alarm_rate"] == pytest.approx(0.5)


def test_a_refit_from_stored_cases_reproduces_the_shipped_calibration(tmp_path, monkeypatch):
    """``xdrr evaluate failures --from-cases`` refits from the cases alone: no translator is loaded, the
    weights' stamps and the wall time are those of the run that made the cases, and the shipped calibration
    (itself refit from these cases) comes back."""
    import json
    import pathlib

    import xdrr_ros.translation.translator as translator
    from xdrr_ros.cli import main

    monkeypatch.setattr(translator, "Translator", lambda *a, **k: pytest.fail("a refit loaded the translator"))
    cases = pathlib.Path(__file__).resolve().parents[1] / "docs" / "results" / "failure_detection.json"
    out = tmp_path / "refit.json"
    assert main(["evaluate", "failures", "--from-cases", str(cases), "--json", str(out),
                 "--write-calibration", str(tmp_path / "cal.json")]) == 0
    earlier, doc = json.loads(cases.read_text()), json.loads(out.read_text())
    assert doc["wall_seconds"] == earlier["wall_seconds"] and doc["refit_wall_seconds"] < doc["wall_seconds"]
    refit, shipped = ConfidenceCalibration.from_json((tmp_path / "cal.json").read_text()), load_calibration()
    assert refit.provenance["translator_weights_exported"] == shipped.provenance["translator_weights_exported"]
    assert refit.score_threshold == shipped.score_threshold
    np.testing.assert_array_equal(refit.knots_probability, shipped.knots_probability)


def test_a_refit_takes_the_xray_weight_its_cases_were_made_with():
    from xdrr_ros.evaluation.failure_detection_cli import _recorded_xray_weight

    assert _recorded_xray_weight({"auxiliary_weight": 2.0, "provenance": {}}) == 2.0
    command = "xdrr evaluate failures --xray-weight 1.5 --seed 0"   # a run made before the field
    assert _recorded_xray_weight({"provenance": {"command": command}}) == 1.5
    assert _recorded_xray_weight({"provenance": {"command": "xdrr evaluate failures --seed 0"}}) == 0.0


def test_of_several_calibrations_the_one_for_the_fits_mode_applies():
    """``RegistrationConfig.calibration`` may hold several: each fit is judged by the one fitted for its
    metric and mode (a nonrigid node's rigid warm starts by the rigid one), none applying: the raw rule."""
    from xdrr_ros.registration.calibration import applicable

    rigid, nonrigid = (ConfidenceCalibration((0.0, 1.0), (0.0, 1.0), 0.5, mode=m) for m in ("rigid", "nonrigid"))
    assert applicable((rigid, nonrigid), "NCC", "nonrigid") is nonrigid
    assert applicable((rigid, nonrigid), "ncc", "rigid") is rigid
    assert applicable((rigid, nonrigid), "NCC", "scale") is None and applicable(rigid, "NGI", "rigid") is None
    assert applicable(rigid, "NCC", "rigid") is rigid and applicable(None, "NCC", "rigid") is None
