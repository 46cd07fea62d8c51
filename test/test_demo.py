# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""`xdrr demo` (the README's main job) on two vertebrae: translated targets, honest statuses, its outputs."""
import json

from xdrr_ros.cli import main


def test_demo_registers_on_translated_targets_and_reports(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--levels", "L1,T6", "--seed", "3"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert [r["level"] for r in summary["rows"]] == ["T6", "L1"]
    assert summary["targets"].startswith("translator") and "L1" in summary["translator_held_out_levels"]
    assert [r["held_out_of_training"] for r in summary["rows"]] == [False, True]
    for row in summary["rows"]:
        assert row["initial_rms_mm"] > 1.0          # really displaced (±5 mm, ±10° per axis)
        assert row["status"] in ("OK", "LOW_CONFIDENCE", "FAILED")
        assert row["status"] != "OK" or row["fitted_rms_mm"] < 2.0   # never a wrong pose reported OK
    for name in ("xray_pa.png", "xray_lat.png", "overlay_fitted.png", "fitted_vertebrae.json",
                 "patches_target_initial_fitted.png"):
        assert (tmp_path / name).stat().st_size > 0
    out = capsys.readouterr().out
    assert "levels held out of its training: T4, T8, L1" in out and "landmark RMS over 2 vertebrae" in out
