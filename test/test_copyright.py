# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Every source file carries the project's copyright line (what ament_copyright checks in ROS packages; its
PyPI wheel does not exist, so the check is done here)."""
import pathlib
import subprocess


ROOT = pathlib.Path(__file__).resolve().parents[1]
NOTICE = "Copyright 2026 xdrr_ros authors. Apache-2.0."
SOURCE_SUFFIXES = {".py", ".c", ".h", ".sh", ".cmake"}
SOURCE_NAMES = {"Makefile", "CMakeLists.txt", "run"}


def _source_files():
    listed = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                            capture_output=True, text=True)
    if listed.returncode != 0:                       # not a git checkout (an installed copy): walk the tree
        names = [str(p.relative_to(ROOT)) for p in ROOT.rglob("*") if p.is_file()]
    else:
        names = listed.stdout.split()
    for name in names:
        path = ROOT / name
        if path.is_file() and (path.suffix in SOURCE_SUFFIXES or path.name in SOURCE_NAMES):
            yield path


def test_copyright():
    missing = [str(p.relative_to(ROOT)) for p in _source_files() if NOTICE not in "".join(
        p.read_text(errors="replace").splitlines(keepends=True)[:3])]
    assert not missing, "files without the copyright line:\n" + "\n".join(missing)
