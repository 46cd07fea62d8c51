# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""ament_flake8 on the package, with the project's configuration (setup.cfg: line length 120)."""
import pathlib

from ament_flake8.main import main_with_errors

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_flake8():
    rc, errors = main_with_errors(argv=["--config", str(ROOT / "setup.cfg"), str(ROOT)])
    assert rc == 0, f"Found {len(errors)} code style errors / warnings:\n" + "\n".join(errors)
