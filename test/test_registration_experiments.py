# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Table II experiment and register benchmark plumbing on the synthetic stand-in (tiny, seeded)."""
import json

import numpy as np

from xdrr_ros.cli import main
from xdrr_ros.geometry.patch import patch_views
from xdrr_ros.evaluation.cases import synthetic_case
from xdrr_ros.evaluation.errors import random_starts
from xdrr_ros.evaluation.plots import plot_convergence, plot_table
from xdrr_ros.evaluation.separation import CONDITIONS, run_separation


def test_random_starts_are_seeded_and_in_range():
    a, b = random_starts(50, 4), random_starts(50, 4)
    np.testing.assert_array_equal(a, b)
    assert np.all(np.abs(a[:, :3]) <= 5) and np.all(np.abs(a[:, 3:]) <= 10)
    assert np.abs(a[:, 3:]).max() > 8  # uses the range


def test_patch_views_centre_the_point():
    case = synthetic_case(["T8"])
    c = case.vertebrae["T8"].pose[:3, 3]
    for v in patch_views(case.views, c, 40, 90.0):
        np.testing.assert_allclose(v.project(c), [19.5, 19.5], atol=1e-9)


def test_separation_document(tmp_path):
    case = synthetic_case(["T8"])
    doc = run_separation(case, ["T8"], ["NCC"], trials=1, seed=0, patch_size=32, progress=lambda *_: None)
    assert {(r["condition"], r["metric"], r["level"]) for r in doc["rows"]} == {(c, "NCC", "T8") for c in CONDITIONS}
    for r in doc["rows"]:
        assert set(r) >= {"rms_mm", "success_rate", "median_seconds", "trials"} and r["trials"] == 1
    assert set(doc["mean_rms_mm"]) == set(CONDITIONS)
    assert doc["mean_rms_mm"]["isolated"]["NCC"] < 2.0
    plot_table(doc, tmp_path / "t.png")
    plot_convergence(doc["convergence_examples"], tmp_path / "c.png")
    assert (tmp_path / "t.png").stat().st_size > 0 and (tmp_path / "c.png").stat().st_size > 0


def test_bench_register_cli(tmp_path):
    out = tmp_path / "b.json"
    assert main(["bench", "register", "--synthetic", "--trials", "1", "--nonrigid-trials", "0", "--patch-size",
                 "32", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["median_seconds_rigid"] > 0 and doc["patch_size"] == 32 and doc["counts"]["rigid"] == 1
