# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Declared dependencies match the imports: package.xml (rosdep keys), setup.py install_requires and
requirements.txt name what xdrr_ros/ imports, and nothing it does not."""
import ast
import pathlib
import re
import sys
import xml.etree.ElementTree as ET

ROOT = pathlib.Path(__file__).resolve().parents[1]
# import name -> (rosdep key or None when pip-only, pip name)
PYTHON_DEPS = {"numpy": ("python3-numpy", "numpy"), "scipy": ("python3-scipy", "scipy"),
               "cv2": ("python3-opencv", "opencv-python-headless"), "skimage": ("python3-skimage", "scikit-image"),
               "matplotlib": ("python3-matplotlib", "matplotlib"), "trimesh": ("python3-trimesh-pip", "trimesh"),
               "yaml": ("python3-yaml", "PyYAML"), "torch": (None, "torch"), "moderngl": (None, "moderngl"),
               "cma": (None, "cma"), "nibabel": (None, "nibabel"), "tqdm": ("python3-tqdm", "tqdm"),
               "mcap": (None, "mcap")}
IMPLICIT = {"fast-simplification"}           # trimesh's quadric decimation (registration/multires.py)
OPTIONAL = {"diffdrr", "torchio"}            # the bundled CT (pip --no-deps) and the DiffDRR benchmark
ROS_PREFIXES = ("rclpy", "_msgs", "rcl_interfaces", "builtin_interfaces")


def _imported_top_levels():
    names = set()
    for path in (ROOT / "xdrr_ros").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names.add(node.module.split(".")[0])
    return names - set(sys.stdlib_module_names) - {"xdrr_ros", "__future__"}


def _setup_install_requires():
    tree = ast.parse((ROOT / "setup.py").read_text())
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "setup")
    kw = next(k for k in call.keywords if k.arg == "install_requires")
    return set(ast.literal_eval(kw.value)) - {"setuptools"}


def test_declared_dependencies_match_the_imports():
    imported = _imported_top_levels()
    ros = {n for n in imported if n.startswith(ROS_PREFIXES) or n.endswith(ROS_PREFIXES)}
    python = imported - ros - OPTIONAL
    assert python == set(PYTHON_DEPS), python ^ set(PYTHON_DEPS)
    pkg = ET.parse(ROOT / "package.xml").getroot()
    exec_deps = {e.text for e in pkg.findall("exec_depend")}
    assert {d for d in exec_deps if not d.startswith("python3-")} == ros
    assert {d for d in exec_deps if d.startswith("python3-")} == {k for k, _ in PYTHON_DEPS.values() if k}
    pip_names = {p for _, p in PYTHON_DEPS.values()} | IMPLICIT
    assert _setup_install_requires() == pip_names
    pinned = {re.split(r"[=<>\[]", line)[0].strip().lower() for line in (ROOT / "requirements.txt").read_text()
              .splitlines() if line.strip() and not line.startswith("#")}
    assert {p.lower() for p in pip_names} <= pinned
