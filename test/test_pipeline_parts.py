# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Pipeline experiment parts: the spine registrar across worker processes, the summary's JSON fields and the
report command (stub runner); known answers."""
import argparse
import json

import numpy as np
import pytest

from xdrr_ros.drr.renderer import MeshDRRRenderer
from xdrr_ros.drr.synthetic import ap_lat_views
from xdrr_ros.evaluation.pipeline import landmark_stats, summarise
from xdrr_ros.evaluation.synthetic import synthetic_vertebra, world_pose
from xdrr_ros.geometry.pose import pose_vector_to_matrix
from xdrr_ros.registration import RegistrationConfig
from xdrr_ros.registration.spine_registrar import SpineRegistrar


def test_spine_registrar_gives_the_same_results_in_workers():
    m = synthetic_vertebra()
    views = ap_lat_views(40, 110.0)
    gt = {"T1": world_pose((0.0, 0.0, 0.0), (0, 0, 0)), "T2": world_pose((1.0, -1.0, 0.5), (2.0, 0, -1.0))}
    r = MeshDRRRenderer(views)
    r.add_object("v", m.mesh)
    tasks = [(lv, views, r.render("v", p[None])[0], p @ pose_vector_to_matrix([1.5, -1.0, 1.0, 3.0, -2.0, 2.0]))
             for lv, p in gt.items()]
    models = {lv: (m.mesh, m.landmarks_local, None) for lv in gt}
    cfg = RegistrationConfig(max_evaluations=300, restarts=0)
    with SpineRegistrar(cfg, models, workers=1) as serial:
        a = serial.register_all(tasks)
    with SpineRegistrar(cfg, models, workers=2) as pool:
        b = pool.register_all(tasks)
    assert list(a) == list(b) == ["T1", "T2"]
    for lv in gt:
        np.testing.assert_allclose(a[lv].pose, b[lv].pose, atol=1e-5)
        assert a[lv].evaluations == b[lv].evaluations


def test_spine_registrar_gives_each_task_its_own_auxiliary_targets():
    """A second target goes with its own task only: T2's, drawn 4 mm off and weighted 10, pulls T2's fit
    there; T1, without one, registers on its target alone."""
    m = synthetic_vertebra()
    views = ap_lat_views(64, 110.0)
    gt = world_pose((0.0, 0.0, 0.0), (0, 0, 0))
    off = gt @ pose_vector_to_matrix([4.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    r = MeshDRRRenderer(views)
    r.add_object("v", m.mesh)
    target, elsewhere = r.render("v", gt[None])[0], r.render("v", off[None])[0]
    start = gt @ pose_vector_to_matrix([2.0, -1.0, 1.0, 2.0, -2.0, 2.0])
    cfg = RegistrationConfig(max_evaluations=600, restarts=0, auxiliary_metric="NCC", auxiliary_weight=10.0)
    with SpineRegistrar(cfg, {lv: (m.mesh, m.landmarks_local, None) for lv in ("T1", "T2")}) as reg:
        res = reg.register_all([(lv, views, target, start) for lv in ("T1", "T2")], auxiliary_targets={"T2": elsewhere})
    assert np.linalg.norm(res["T1"].pose[:3, 3] - gt[:3, 3]) < 1.0
    assert np.linalg.norm(res["T2"].pose[:3, 3] - off[:3, 3]) < 1.0


def test_spine_registrar_workers_that_cannot_start_fail_the_constructor_at_once():
    import time

    from xdrr_ros.anatomy.vertebra import TwoLayerMesh

    m = synthetic_vertebra()
    broken = TwoLayerMesh(np.full_like(m.mesh.outer, np.nan), m.mesh.inner, m.mesh.faces)   # rejected by the renderer
    t = time.perf_counter()
    with pytest.raises(RuntimeError, match="did not start"):
        SpineRegistrar(RegistrationConfig(), {"T1": (broken, m.landmarks_local, None)}, workers=2)
    assert time.perf_counter() - t < 60.0        # not the 300 s start timeout


def test_landmark_stats_known_answer():
    s = landmark_stats([1.0, 2.0, 3.0, 0.0])
    assert s["landmark_mean_mm"] == pytest.approx(1.5) and s["share_below_1_5mm"] == pytest.approx(0.5)
    assert s["landmark_rms_mm"] == pytest.approx(np.sqrt(14 / 4))
    assert s["landmark_sd_mm"] == pytest.approx(np.std([1, 2, 3, 0]))


def _fake_variant(seed, err):
    rows = [{"level": lv, "status": "OK", "initial_landmark_mm": [2 * err] * 4, "registered_landmark_mm": [err] * 4,
             "final_landmark_mm": [err] * 4} for lv in ("T1", "T7", "L1")]
    clin = {"cobb": 1.0, "avr": 2.0, "avr_per_level": {"T1": 2.0}, "kyphosis_t1_t12": 3.0, "kyphosis_t4_t12": 4.0,
            "lordosis_l1_l2": 5.0}
    return {"seed": seed, "rows": rows, "clinical": {s: clin for s in ("initial", "registered", "final")},
            "seconds": {"translation": 1.0, "total": 3.0}, "corrected": []}


def test_summary_has_the_issue_fields():
    doc = summarise([_fake_variant(1, 1.0), _fake_variant(2, 2.0)], n_levels=3)
    for stage in ("initial", "final"):
        assert set(doc[stage]) >= {"landmark_mean_mm", "landmark_sd_mm", "landmark_rms_mm", "share_below_1_5mm"}
    assert doc["final"]["landmark_mean_mm"] == pytest.approx(1.5) and doc["initial"]["landmark_mean_mm"] == 3.0
    assert doc["cobb_error_deg"] == 1.0 and doc["avr_error_deg"] == 2.0 and doc["kyphosis_error_deg"] == 3.0
    assert doc["seconds_total"] == 3.0 and doc["seconds_per_vertebra"] == pytest.approx(1.0)
    assert doc["table_iv"]["final"]["pedicle_centres"]["T7-T12"]["n"] == 4
    split = doc["by_translator_split"]                     # L1 is held out of the shipped translator's training
    assert split["held_out"] == ["L1", "T4", "T8"] and split["held_out_levels"]["final"]["n"] == 8
    assert split["training_levels"]["initial"]["landmark_mean_mm"] == pytest.approx(3.0)
    other = summarise([_fake_variant(1, 1.0)], n_levels=3, held_out_levels=("T1", "T7"))["by_translator_split"]
    assert other["held_out_levels"]["final"]["n"] == 8 and other["training_levels"]["final"]["n"] == 4


def test_report_runs_each_command_and_writes_markdown(tmp_path):
    calls = []

    def runner(argv):
        calls.append(argv)
        path = argv[argv.index("--json") + 1]
        with open(path, "w") as f:
            json.dump({"landmark_mean_mm": 0.5, "seconds_per_update": 1.25}, f)
        return 0

    from xdrr_ros.evaluation.report import run

    run(argparse.Namespace(seed=3, out=str(tmp_path), full=False, only="update"), runner=runner)
    assert calls == [["evaluate", "update", "--updates", "1", "--seed", "3", "--json", str(tmp_path / "update.json")]]
    text = (tmp_path / "report.md").read_text()
    assert "| landmark_mean_mm | 0.5 |" in text and "| seconds_per_update | 1.25 |" in text
    assert "`xdrr evaluate update --updates 1 --seed 3 --json OUT/update.json`" in text
    assert "Made by `xdrr evaluate all --seed 3 --out OUT --only update` from " in text


def test_report_reads_nested_figures():
    from xdrr_ros.evaluation.report import lookup, section

    doc = {"mean_rms_mm": {"isolated": {"NCC": 0.0812, "NMI": 0.07}}, "pa": {"heldout": {"ssim_mean": 0.6275}}}
    assert lookup(doc, "pa.heldout.ssim_mean") == 0.6275 and lookup(doc, "pa.train.ssim_mean") is None
    text = section("table2", "xdrr evaluate separation", doc, "paper", [])
    assert "| mean_rms_mm.isolated | NCC 0.0812, NMI 0.07 |" in text


def _moved_spine_update(levels, dv, detection_sd_mm=None):
    """CT vertebrae ``levels`` (the last result) moved together by ``dv`` (mm, deg) about their centre, their
    DRRs in 128 px patches of 0.6 mm pixels as targets, through update_spine -> (motion 4x4, last, new
    models, results, seconds). With ``detection_sd_mm``: body-centre detections of the moved vertebrae (that
    SD, seeded) move the last result first and go to the regularisation (``xdrr evaluate update --detections``)."""
    from xdrr_ros.geometry.patch import patch_views
    from xdrr_ros.phantom.models import ct_vertebra_models
    from xdrr_ros.spine import simulate_centre_detections, spine_statistics
    from xdrr_ros.spine.update import detected_motion, moved_models, update_spine

    ct = ct_vertebra_models()
    last = {lv: ct[lv] for lv in levels}
    centre = np.mean([ct[lv].pose[:3, 3] for lv in levels], axis=0)
    shift, unshift = np.eye(4), np.eye(4)
    shift[:3, 3], unshift[:3, 3] = centre, -centre
    motion = shift @ pose_vector_to_matrix(dv) @ unshift
    full = ap_lat_views(512, 300.0, isocentre=centre)
    r = MeshDRRRenderer()
    targets = {}
    for lv in levels:
        r.add_object(lv, ct[lv].mesh)
        pv = patch_views(full, ct[lv].pose[:3, 3], 128, 80.0)
        r.set_views(pv)
        targets[lv] = (pv, r.render(lv, (motion @ ct[lv].pose)[None])[0])
    models = {lv: (ct[lv].mesh, ct[lv].landmarks_local, None) for lv in levels}
    start, centres = last, None
    if detection_sd_mm is not None:
        centres = simulate_centre_detections(moved_models(last, motion), detection_sd_mm, seed=3)
        start = moved_models(last, detected_motion(last, centres))
    with SpineRegistrar(RegistrationConfig(), models) as reg:
        new, results, _, sec = update_spine(spine_statistics(last), reg, start, targets, centres=centres)
    return motion, last, new, results, sec


def test_update_spine_follows_a_small_motion():
    """Three CT vertebrae moved together (1-2 mm, 1-1.5 deg about the spine's centre): the update's search
    (rigid, from the last poses, coarse mesh, 2 x 2 averaged patches of 0.6 mm pixels) follows them."""
    levels = ["T7", "T8", "T9"]
    motion, last, new, _, sec = _moved_spine_update(levels, [1.5, -1.0, 2.0, 1.0, -1.5, 1.0])
    for lv in levels:
        truth = (motion[:3, :3] @ last[lv].landmarks_world().T).T + motion[:3, 3]
        assert np.linalg.norm(new[lv].landmarks_world() - truth, axis=1).mean() < 0.5, lv
    assert set(sec) == {"registration", "regularisation"}


def test_update_beyond_its_search_says_so():
    """A motion of 9 mm along one world axis, beyond the update's +-6 mm bound: the fits stop at the bound of a
    translation (in the vertebra's own frame) and none is reported OK."""
    from xdrr_ros.registration import RegistrationStatus

    _, _, _, results, _ = _moved_spine_update(["T8", "T9"], [0.0, 9.0, 0.0, 0.0, 0.0, 0.0])
    for lv, res in results.items():
        assert res.status != RegistrationStatus.OK, (lv, res.message)
        assert {"tx", "ty", "tz"} & set(res.at_bound), (lv, res.at_bound, res.message)


def test_update_with_detections_of_the_new_pair_follows_a_motion_beyond_its_search():
    """The same 9 mm motion with body-centre detections of the new pair (0.5 mm SD): the last result is moved by
    their detected motion first, so the update's +-6 mm search starts near the vertebrae and follows them (measured:
    0.19-0.34 mm, all OK; without the detections every fit stops at its bound, the test above)."""
    from xdrr_ros.registration import RegistrationStatus

    levels = ["T7", "T8", "T9"]
    motion, last, new, results, _ = _moved_spine_update(levels, [0.0, 9.0, 0.0, 0.0, 0.0, 0.0], detection_sd_mm=0.5)
    for lv in levels:
        truth = (motion[:3, :3] @ last[lv].landmarks_world().T).T + motion[:3, 3]
        assert np.linalg.norm(new[lv].landmarks_world() - truth, axis=1).mean() < 0.5, lv
        assert results[lv].status != RegistrationStatus.FAILED and not results[lv].at_bound, (lv, results[lv].message)


def test_update_spine_holds_each_vertebra_at_its_last_fitted_shape():
    """Every vertebra is re-registered from its last pose with the update's search at its own last shape
    coefficients held fixed (a vertebra without them: the model as added); the new models keep that shape;
    the X-ray patches are handed on to the registrar."""
    from xdrr_ros.phantom.models import ct_vertebra_models
    from xdrr_ros.registration import RegistrationResult
    from xdrr_ros.spine import spine_statistics
    from xdrr_ros.spine.update import UPDATE_SEARCH, update_spine

    ct = ct_vertebra_models()
    last = {lv: ct[lv] for lv in ("T7", "T8")}
    last["T7"] = type(ct["T7"])("T7", ct["T7"].mesh, ct["T7"].landmarks_local, ct["T7"].pose, np.array([0.5, -1.0]))
    calls = []

    class Recorder:
        def register_all(self, tasks, task_overrides=None, auxiliary_targets=None, **overrides):
            calls.append((tasks, task_overrides, overrides, auxiliary_targets))
            return {lv: RegistrationResult.skipped(pose, "recorded") for lv, _, _, pose in tasks}

    targets = {lv: ([], np.zeros((2, 4, 4))) for lv in last}
    new, _, _, _ = update_spine(spine_statistics(ct), Recorder(), last, targets, seed=7)
    (tasks, per_task, overrides, aux), = calls
    assert [t[0] for t in tasks] == ["T7", "T8"] and overrides == {"seed": 7} and aux is None
    assert per_task["T7"] == {**UPDATE_SEARCH, "fixed_shape": (0.5, -1.0)}
    assert per_task["T8"] == {**UPDATE_SEARCH, "fixed_shape": ()}
    np.testing.assert_array_equal(new["T7"].shape_coefficients, [0.5, -1.0])
    xray = {"T8": np.ones((2, 4, 4), np.float32)}
    update_spine(spine_statistics(ct), Recorder(), last, targets, seed=7, auxiliary_targets=xray)
    assert calls[-1][3] is xray


def test_registration_targets_crop_about_the_models_translated_or_oracle():
    """Oracle targets: the true mesh's DRR in crops centred on the models; translated targets: the
    translator's middle channel in its own crops (the same transform the registration's patch views use)."""
    from types import SimpleNamespace

    from xdrr_ros.evaluation.pipeline import registration_targets
    from xdrr_ros.phantom.models import ct_vertebra_models
    from xdrr_ros.translation.translator import Translator

    ct = ct_vertebra_models()
    truth = {lv: ct[lv] for lv in ("T7", "T8")}
    centre = np.mean([m.pose[:3, 3] for m in truth.values()], axis=0)
    views = dict(zip(("pa", "lat"), ap_lat_views(512, 300.0, isocentre=centre)))
    oracle, aux = registration_targets(SimpleNamespace(translator=None), truth, views, None, truth)
    assert aux is None
    for lv, (pviews, images) in oracle.items():
        for pv, image in zip(pviews, images):
            np.testing.assert_allclose(pv.project(truth[lv].pose[:3, 3]), [63.5, 63.5], atol=1e-6)
            r = MeshDRRRenderer([pv])
            r.add_object(lv, truth[lv].mesh)
            np.testing.assert_allclose(image, r.render(lv, truth[lv].pose[None])[0, 0], atol=1e-5)
    translator = Translator()
    displays = {n: np.random.default_rng(3).uniform(0.0, 1.0, (512, 512)).astype(np.float32) for n in views}
    translated, _ = registration_targets(_setup(translator, 0.0), truth, views, displays, truth)
    for lv, (pviews, images) in translated.items():
        for k, n in enumerate(views):
            a = translator.crop_transform(views[n], truth[lv])
            np.testing.assert_allclose(pviews[k].p, views[n].with_patch_transform(a, 128, 128).p)
            # one patch, its neighbour a prior-guided translator's prior: the batch's answer (float order aside)
            want = translator.translate(displays[n], n, views[n], truth, labels=[lv])[lv].image[1]
            np.testing.assert_allclose(images[k], want, atol=1e-3)
    # the failure experiment's oracle condition: the true DRR in the translator's own crops
    from xdrr_ros.evaluation.failure_detection import _crops
    from xdrr_ros.evaluation.pipeline import xray_patches

    r = MeshDRRRenderer()
    for lv in truth:
        pviews, images, xray = _crops("oracle", translator, r, displays, views, truth, truth, [lv], True)[lv]
        np.testing.assert_array_equal(xray, xray_patches(translator, displays, views, {lv: truth[lv]})[lv])
        for k, pv in enumerate(pviews):
            np.testing.assert_allclose(pv.p, translated[lv][0][k].p)
            r.set_views([pv])
            r.add_object("check", truth[lv].mesh)
            np.testing.assert_allclose(images[k], r.render("check", truth[lv].pose[None])[0, 0], atol=1e-5)
            r.remove_object("check")


def test_weight_calibration_bins_by_confidence():
    from xdrr_ros.evaluation.weight_calibration import binned_rms

    samples = [(0.60, 3.0), (0.65, 4.0), (0.99, 1.0), (1.0, 1.0), (0.85, 2.0)]
    rows = binned_rms(samples, edges=(0.0, 0.7, 0.9, 1.0))
    assert rows[0] == pytest.approx((0.625, 2, np.sqrt((9.0 + 16.0) / 2)))
    assert rows[1] == pytest.approx((0.85, 1, 2.0))
    assert rows[2] == pytest.approx((0.995, 2, 1.0))          # confidence 1.0 falls in the last bin
    assert len(binned_rms(samples, edges=(0.0, 0.5, 0.7, 1.0))) == 2   # empty bins give no row


def test_load_case_gives_the_truth_of_the_requested_levels_only():
    from xdrr_ros.evaluation.pipeline import load_case

    truth, views, displays = load_case(1100, ["T5", "T6"], with_xray=False)
    assert list(truth) == ["T5", "T6"] and all(truth[lv].label == lv for lv in truth)
    assert sorted(views) == ["lat", "pa"] and displays is None
    gap = np.linalg.norm(truth["T5"].pose[:3, 3] - truth["T6"].pose[:3, 3])
    assert 15.0 < gap < 35.0                       # neighbouring thoracic body centres, mm


@pytest.mark.parametrize("flags, case", [(["--seed", "1"], 1100), (["--seed", "1", "--validation"], 200)])
def test_the_update_runs_on_the_evaluation_variant_or_the_first_validation_one(monkeypatch, tmp_path, flags, case):
    """``xdrr evaluate update --validation`` takes the translator's first validation variant, never the
    evaluation variant of ``--seed`` (stopped once the case is chosen)."""
    from types import SimpleNamespace

    from xdrr_ros import cli
    from xdrr_ros.evaluation import pipeline

    chosen = []

    class Chosen(Exception):
        pass

    def load_case(seed, *args, **kwargs):
        chosen.append(seed)
        raise Chosen

    monkeypatch.setattr(pipeline, "build_setup", lambda *a, **k: SimpleNamespace(templates={}, registrar=None))
    monkeypatch.setattr(pipeline, "load_case", load_case)
    with pytest.raises(Chosen):
        cli.main(["evaluate", "update", "--targets", "oracle", "--json", str(tmp_path / "u.json"), *flags])
    assert chosen == [case]


def test_the_update_with_detections_crops_and_starts_about_the_last_result_moved_onto_them(monkeypatch):
    """``xdrr evaluate update --detections``' step: the new pair's body centres (here the last result's, 5 mm
    along x) move the last result before the crops, and the update starts from it and regularises with them;
    without detections the last result is used as it is."""
    from types import SimpleNamespace

    from xdrr_ros.anatomy.vertebra import VertebraModel
    from xdrr_ros.evaluation import pipeline
    from xdrr_ros.evaluation.update import update_once
    from xdrr_ros.geometry.vertebra_frame import body_centre
    from xdrr_ros.spine import update

    v = synthetic_vertebra()
    poses = [pose_vector_to_matrix([0.0, 2.0 * i, 30.0 * i, 2.0 * i, 0.0, 0.0]) for i in range(4)]
    last = {lv: VertebraModel(lv, v.mesh, v.landmarks_local, p) for lv, p in zip(["T7", "T8", "T9", "T10"], poses)}
    seen = {}

    def targets(setup, truth, views, displays, models):
        seen["cropped"] = models
        return {}, None

    def update_spine(stats, registrar, start, targets, seed, auxiliary_targets=None, centres=None):
        seen["start"], seen["centres"] = start, centres
        return start, {}, None, {"registration": 0.0, "regularisation": 0.0}

    monkeypatch.setattr(pipeline, "registration_targets", targets)
    monkeypatch.setattr(update, "update_spine", update_spine)
    setup, data = SimpleNamespace(stats=None, registrar=None), SimpleNamespace(models={}, views={})
    centres = {lv: body_centre(m.landmarks_world()) + [5.0, 0.0, 0.0] for lv, m in last.items()}
    update_once(setup, last, data, None, 1, centres)
    assert seen["cropped"] is seen["start"] and seen["centres"] is centres
    for lv, m in last.items():
        np.testing.assert_allclose(seen["start"][lv].landmarks_world(), m.landmarks_world() + [5.0, 0.0, 0.0],
                                   atol=1e-6)
    update_once(setup, last, data, None, 1)
    assert seen["cropped"] is last and seen["start"] is last and seen["centres"] is None


class _DiesWhenUnpickled:
    """Unpickled in a worker, it ends the worker's process (a worker dying before its initializer runs)."""

    def __reduce__(self):
        import os

        return os._exit, (3,)


def test_spine_registrar_workers_that_die_at_start_fail_the_constructor_at_once():
    import time

    m = synthetic_vertebra()
    t = time.perf_counter()
    with pytest.raises(RuntimeError, match="did not start"):
        SpineRegistrar(_DiesWhenUnpickled(), {"T1": (m.mesh, m.landmarks_local, None)}, workers=2)
    assert time.perf_counter() - t < 60.0        # not the 300 s start timeout


_OWNER = """
import sys, time
from xdrr_ros.evaluation.synthetic import synthetic_vertebra
from xdrr_ros.registration import RegistrationConfig
from xdrr_ros.registration.spine_registrar import SpineRegistrar

if __name__ == "__main__":
    m = synthetic_vertebra()
    reg = SpineRegistrar(RegistrationConfig(), {"T1": (m.mesh, m.landmarks_local, None)}, workers=2)
    print(" ".join(str(p) for p in reg._pool._processes), flush=True)
    time.sleep(600)
"""


def test_spine_registrar_workers_end_when_their_owner_is_killed(tmp_path):
    """A process holding worker processes (a registration node) killed with SIGKILL leaves no workers behind."""
    import os
    import pathlib
    import signal
    import subprocess
    import sys
    import time

    script = tmp_path / "owner.py"
    script.write_text(_OWNER)
    root = pathlib.Path(__file__).resolve().parents[1]
    owner = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True,
                             env={**os.environ, "PYTHONPATH": str(root)})
    try:
        workers = [int(p) for p in owner.stdout.readline().split()]
        assert len(workers) == 2 and all(_alive(p) for p in workers)
    finally:
        owner.send_signal(signal.SIGKILL)
        owner.wait()
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and any(_alive(p) for p in workers):
        time.sleep(0.2)
    assert not any(_alive(p) for p in workers)


def _alive(pid):
    """True while ``pid`` runs (not a zombie)."""
    import pathlib

    try:
        return pathlib.Path(f"/proc/{pid}/stat").read_text().split(") ")[1][0] != "Z"
    except (OSError, IndexError):
        return False


def test_xray_patches_are_the_radiograph_in_the_translators_crops():
    """The auxiliary targets: a bright spot at a vertebra's projected body centre lands where that vertebra's
    patch view projects it, bright (bone bright) on a background below the patch mean."""
    from xdrr_ros.evaluation.pipeline import xray_patches
    from xdrr_ros.phantom.models import ct_vertebra_models
    from xdrr_ros.translation.translator import Translator

    ct = ct_vertebra_models()
    models = {lv: ct[lv] for lv in ("T7", "T8")}
    centre = models["T8"].pose[:3, 3]
    views = dict(zip(("pa", "lat"), ap_lat_views(512, 300.0, isocentre=centre)))
    yy, xx = np.mgrid[0:512, 0:512]
    displays = {}
    for n, v in views.items():
        u, w = v.project(centre)
        displays[n] = np.exp(-((xx - u) ** 2 + (yy - w) ** 2) / (2 * 3.0 ** 2)).astype(np.float32)
    translator = Translator()
    patches = xray_patches(translator, displays, views, models)
    assert set(patches) == set(models) and patches["T8"].shape == (2, 128, 128)
    for k, n in enumerate(views):
        patch = patches["T8"][k]
        pv = views[n].with_patch_transform(translator.crop_transform(views[n], models["T8"]), 128, 128)
        rows, cols = np.nonzero(patch >= patch.max() - 1e-6)     # the spot, clipped at the top of the z-score
        np.testing.assert_allclose((cols.mean(), rows.mean()), pv.project(centre), atol=1.0)
        assert np.median(patch) < 0 < patch.max()         # bone bright: the spot above the mean, the rest below


def _setup(translator, auxiliary_weight):
    """The parts of a PipelineSetup that :func:`registration_targets` reads."""
    from types import SimpleNamespace

    return SimpleNamespace(translator=translator, registrar=SimpleNamespace(config=RegistrationConfig(
        auxiliary_weight=auxiliary_weight)))


def test_auxiliary_targets_only_when_the_registrar_weighs_them():
    """The pipeline's and the update's X-ray targets: None without a translator (oracle targets) or at weight
    0; with both, each model's X-ray patches, from the translation's own crops (:func:`xray_patches` crops
    them alike), and the translated targets are the same either way."""
    from xdrr_ros.evaluation.pipeline import registration_targets, xray_patches
    from xdrr_ros.phantom.models import ct_vertebra_models
    from xdrr_ros.translation.translator import Translator

    models = {lv: ct_vertebra_models()[lv] for lv in ("T8", "T9")}
    views = dict(zip(("pa", "lat"), ap_lat_views(512, 300.0, isocentre=models["T8"].pose[:3, 3])))
    displays = {n: np.random.default_rng(4).random((512, 512)).astype(np.float32) for n in views}
    translator = Translator()

    assert registration_targets(_setup(None, 2.0), models, views, displays, models)[1] is None
    plain, none = registration_targets(_setup(translator, 0.0), models, views, displays, models)
    targets, got = registration_targets(_setup(translator, 2.0), models, views, displays, models)
    assert none is None and set(got) == set(models)
    want = xray_patches(translator, displays, views, models)
    for lv in models:
        np.testing.assert_array_equal(got[lv], want[lv])
        np.testing.assert_array_equal(targets[lv][1], plain[lv][1])
