# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""ament_pep257 (pydocstyle, ament's convention) on the package.

Beyond ament's own ignores, the project's docstring style is allowed: a summary that may run over several
lines and need not be imperative or end with a period (D205, D400, D401, D415), closing quotes on the last
text line (D209), summary on the first line (D213), argument names in the summary (D402, D403)."""
import pathlib

from ament_pep257.main import main

ROOT = pathlib.Path(__file__).resolve().parents[1]
PROJECT_STYLE = ["D205", "D209", "D213", "D400", "D401", "D402", "D403", "D415"]


def test_pep257():
    rc = main(argv=["--add-ignore", *PROJECT_STYLE,
                    str(ROOT / "xdrr_ros"), str(ROOT / "test"), str(ROOT / "bench"), str(ROOT / "setup.py")])
    assert rc == 0, "Found code style errors / warnings"
