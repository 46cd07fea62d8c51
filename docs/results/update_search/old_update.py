import sys
import xdrr_ros.spine.update as up
from xdrr_ros.cli import main
up.UPDATE_SEARCH = {**up.UPDATE_SEARCH, "tol_translation_mm": 0.1, "tol_rotation_deg": 0.2,
                    "stages": (("coarse", 2), ("coarse", 1))}
if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
