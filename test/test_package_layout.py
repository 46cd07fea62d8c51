# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The installed package looks like a ROS package: ament index, share files, executables, parameter files."""
from __future__ import annotations

import importlib
import importlib.metadata
import pathlib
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
