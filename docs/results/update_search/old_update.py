# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Throw-away (2026-12-22): `xdrr` with the update search of before (two stages, to 0.1 mm / 0.2 deg), the baseline
run beside the shipped one (docs/pipeline_experiments.md, "A faster update")."""
import sys

import xdrr_ros.spine.update as up
from xdrr_ros.cli import main
up.UPDATE_SEARCH = {**up.UPDATE_SEARCH, "tol_translation_mm": 0.1, "tol_rotation_deg": 0.2,
                    "stages": (("coarse", 2), ("coarse", 1))}
if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
