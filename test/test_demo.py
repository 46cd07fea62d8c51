# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""`xdrr demo` (the README's main job) on one vertebra: it recovers the displaced pose and writes its outputs."""
import json

from xdrr_ros.cli import main


def test_demo_registers_and_reports(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--levels", "L1,T8", "--patch-size", "64", "--seed", "3"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert [r["level"] for r in summary["rows"]] == ["T8", "L1"]
    for row in summary["rows"]:
        assert row["initial_rms_mm"] > 1.0          # really displaced (±5 mm, ±10° per axis)
        assert row["fitted_rms_mm"] < 0.5 and row["status"] == "OK"
    assert "oracle" in summary["targets"]
    for name in ("xray_pa.png", "xray_lat.png", "overlay_fitted.png", "fitted_vertebrae.json",
                 "patches_target_initial_fitted.png"):
        assert (tmp_path / name).stat().st_size > 0
    out = capsys.readouterr().out
    assert "oracle stand-in" in out and "landmark RMS over 2 vertebrae" in out
