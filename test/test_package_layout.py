# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The installed package looks like a ROS package: ament index, share files, executables, parameter files."""
from __future__ import annotations

import fnmatch
import importlib
import importlib.metadata
import pathlib
import runpy
import subprocess
import xml.etree.ElementTree as ET

import yaml
from ament_index_python.packages import get_package_share_directory
from rclpy.parameter import Parameter

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_ament_index_finds_both_packages():
    share = pathlib.Path(get_package_share_directory("xdrr_ros"))
    assert (share / "package.xml").is_file()
    assert (share / "config" / "initial_models.yaml").is_file()
    msgs = pathlib.Path(get_package_share_directory("xdrr_msgs"))
    assert (msgs / "msg" / "VertebraModel.msg").is_file()


def test_package_manifests():
    pkg = ET.parse(ROOT / "package.xml").getroot()
    assert pkg.get("format") == "3" and pkg.findtext("name") == "xdrr_ros"
    assert pkg.find("export/build_type").text == "ament_python"
    deps = {e.text for e in pkg.findall("exec_depend")}
    assert {"rclpy", "std_msgs", "sensor_msgs", "geometry_msgs", "shape_msgs", "diagnostic_msgs", "xdrr_msgs",
            "python3-numpy", "python3-yaml"} <= deps
    msgs = ET.parse(ROOT / "msg_defs" / "package.xml").getroot()
    assert msgs.findtext("name") == "xdrr_msgs"
    assert msgs.findtext("member_of_group") == "rosidl_interface_packages"
    assert msgs.find("export/build_type").text == "ament_cmake"


def _setup_keywords(monkeypatch):
    """The keywords setup.py gives ``setuptools.setup`` (run from the repository root, nothing built)."""
    import setuptools

    got = {}
    monkeypatch.chdir(ROOT)
    monkeypatch.setattr(setuptools, "setup", lambda **kw: got.update(kw))
    runpy.run_path(str(ROOT / "setup.py"), run_name="__main__")
    return got


def test_setup_ships_every_data_file_the_package_holds(monkeypatch):
    """A non-editable install (colcon, a wheel) carries only what setup.py names: every file tracked under the
    package that is not Python or an extension's source is matched by ``package_data``, every pattern matches
    a file, and every parameter file goes to share/ (a non-rigid calibration was once left out)."""
    kw = _setup_keywords(monkeypatch)
    tracked = subprocess.run(["git", "ls-files", "xdrr_ros", "config"], cwd=ROOT, capture_output=True, text=True,
                             check=True).stdout.split()
    sources = {f for ext in kw["ext_modules"] for f in [*ext.sources, *ext.depends]}
    data = [f for f in tracked if f.startswith("xdrr_ros/") and not f.endswith(".py") and f not in sources]
    patterns = {pkg.replace(".", "/") + "/" + g for pkg, globs in kw["package_data"].items() for g in globs}
    assert data, "no data files found"
    assert [f for f in data if not any(fnmatch.fnmatch(f, p) for p in patterns)] == []
    assert [p for p in patterns if not any(fnmatch.fnmatch(f, p) for f in data)] == []
    shared = {f for dest, files in kw["data_files"] if dest.endswith("/config") for f in files}
    assert shared == {f for f in tracked if f.startswith("config/")}


def test_console_scripts_point_at_mains():
    eps = importlib.metadata.distribution("xdrr_ros").entry_points.select(group="console_scripts")
    names = {ep.name: ep.value for ep in eps}
    assert names["xdrr"] == "xdrr_ros.cli:main"
    assert "initial_models_node" in names
    for value in names.values():
        module, func = value.split(":")
        assert callable(getattr(importlib.import_module(module), func))


def test_config_matches_declared_parameters(rclpy_context):
    from xdrr_ros.nodes.initial_models_node import InitialModelsNode

    doc = yaml.safe_load((ROOT / "config" / "initial_models.yaml").read_text())
    params = doc["initial_models_node"]["ros__parameters"]
    node = InitialModelsNode(context=rclpy_context,
                             parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    try:
        for name, value in params.items():
            assert node.has_parameter(name), f"config sets undeclared parameter {name}"
            assert node.get_parameter(name).value == value
            assert node.describe_parameter(name).description, f"parameter {name} has no description"
    finally:
        node.destroy_node()
