# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Parameters set out of range, to a value outside their choices, inconsistent with another parameter
(registration_node: failed_confidence <= low_confidence) or of the wrong type are refused by each managed
node's parameter callback (``node.set_parameters``): unsuccessful, the reason names the parameter, and the
old value stays. Valid values are still taken."""
from __future__ import annotations

import pytest
from rclpy.parameter import Parameter

NODES = {"translator": ("xdrr_ros.nodes.translator_node", "TranslatorNode"),
         "registration": ("xdrr_ros.nodes.registration_node", "RegistrationNode"),
         "spine": ("xdrr_ros.nodes.spine_model_node", "SpineModelNode")}

REFUSED = [
    ("translator", "patch_size", -1), ("translator", "patch_size", 4096), ("translator", "sync_tolerance", -0.1),
    ("translator", "max_age", 0.0), ("translator", "uncertainty_passes", 65), ("translator", "threads", -1),
    ("translator", "max_image_pixels", 0), ("translator", "max_mesh_faces", 0),
    ("translator", "mesh_source", "disk"), ("translator", "image_reliability", "sometimes"),
    ("registration", "popsize", 3), ("registration", "popsize", 201), ("registration", "translation_range", 0.5),
    ("registration", "rotation_range", -0.1), ("registration", "max_evaluations", -1),
    ("registration", "restarts", 11), ("registration", "seed", -1), ("registration", "low_confidence", 1.5),
    ("registration", "failed_confidence", -0.1), ("registration", "workers", 0),
    ("registration", "warm_start_max_age", -1.0), ("registration", "marker_faces", -1),
    ("registration", "max_patch_pixels", 0), ("registration", "max_mesh_faces", 10 ** 9),
    ("registration", "metric", "ZNCC"), ("registration", "mode", "affine"), ("registration", "mesh_source", "x"),
    ("registration", "failed_confidence", 0.95),              # above low_confidence (0.9)
    ("registration", "low_confidence", 0.2),                  # below failed_confidence (0.3)
    ("spine", "marker_faces", -1), ("spine", "marker_faces", 200001), ("spine", "levels", ["T1", "X1"]),
    ("spine", "levels", ["T1", "T1"]), ("spine", "levels", ["X" * 10_000]),
]


@pytest.fixture(scope="module")
def nodes():
    import importlib

    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx)
    out = {k: getattr(importlib.import_module(m), c)(context=ctx, parameter_overrides=[
        Parameter("autostart", value=False)]) for k, (m, c) in NODES.items()}
    yield out
    for n in out.values():
        n.destroy_node()
    ctx.try_shutdown()


@pytest.mark.parametrize("node,name,value", REFUSED, ids=[f"{n}-{p}-{str(v)[:12]}" for n, p, v in REFUSED])
def test_refused_with_reason_and_old_value_kept(nodes, node, name, value):
    n = nodes[node]
    old = n.get_parameter(name).value
    result = n.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful
    assert name in result.reason and len(result.reason) < 300, result.reason
    assert n.get_parameter(name).value == old


@pytest.mark.parametrize("node,name,value", [("translator", "max_age", "soon"), ("registration", "popsize", "ten"),
                                             ("spine", "marker_faces", 1.5)])
def test_wrong_type_refused(nodes, node, name, value):
    """rclpy refuses a wrong type itself (its reason names the types, not the parameter)."""
    n = nodes[node]
    old = n.get_parameter(name).value
    result = n.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful and "type" in result.reason
    assert n.get_parameter(name).value == old


def test_valid_values_and_consistent_pairs_are_taken(nodes):
    reg = nodes["registration"]
    assert reg.set_parameters([Parameter("popsize", value=12)])[0].successful
    both = [Parameter("low_confidence", value=0.2), Parameter("failed_confidence", value=0.1)]
    assert reg.set_parameters_atomically(both).successful      # consistent together, not one by one
    assert (reg.get_parameter("low_confidence").value, reg.get_parameter("failed_confidence").value) == (0.2, 0.1)
    assert reg.set_parameters_atomically([Parameter("low_confidence", value=0.9),
                                          Parameter("failed_confidence", value=0.3)]).successful
    assert nodes["spine"].set_parameters([Parameter("levels", value=["T8", "T9"])])[0].successful
    assert nodes["translator"].set_parameters([Parameter("max_image_pixels", value=8192 * 8192)])[0].successful


def test_inconsistent_overrides_refuse_the_node(nodes):
    """A parameter file / override with failed_confidence > low_confidence does not start the node."""
    from rclpy.exceptions import InvalidParameterValueException

    from xdrr_ros.nodes.registration_node import RegistrationNode

    with pytest.raises(InvalidParameterValueException, match="failed_confidence"):
        RegistrationNode(node_name="inconsistent", context=nodes["registration"].context, parameter_overrides=[
            Parameter("autostart", value=False), Parameter("failed_confidence", value=0.95)])
