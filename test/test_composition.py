# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""In-process composition (no launch): initial_models_node and a subscriber node in ONE executor."""
from __future__ import annotations

import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from node_case import spin_until as _spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from xdrr_msgs.msg import VertebraModelArray

from xdrr_ros.nodes.initial_models_node import TOPIC, InitialModelsNode
from xdrr_ros.nodes.qos import diagnostics_qos, latched_qos

S45 = math.sqrt(0.5)


class Listener(Node):
    def __init__(self, context):
        super().__init__("test_listener", context=context)
        self.models = []
        self.diagnostics = []
        self.create_subscription(VertebraModelArray, TOPIC, self.models.append, latched_qos())
        self.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, diagnostics_qos())


@pytest.fixture
def composed(rclpy_context):
    made = []

    def make(**params):
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        talker = InitialModelsNode(context=rclpy_context, parameter_overrides=overrides)
        listener = Listener(rclpy_context)
        executor = SingleThreadedExecutor(context=rclpy_context)
        executor.add_node(talker)
        executor.add_node(listener)
        made.append((executor, talker, listener))
        return executor, talker, listener

    yield make
    for executor, talker, listener in made:
        executor.shutdown()
        talker.destroy_node()
        listener.destroy_node()


def _levels(listener, name):
    return [s.level for a in listener.diagnostics for s in a.status if s.name == name]


def test_models_reach_subscriber_in_metres(composed, vertebra_json):
    executor, talker, listener = composed(vertebra_file=str(vertebra_json))
    # the talker published in its constructor, before the listener existed: transient local delivers it
    assert _spin_until(executor, lambda: listener.models), "no VertebraModelArray received"
    msg = listener.models[-1]
    assert msg.header.frame_id == "xray_world"
    assert [v.label for v in msg.vertebrae] == ["T8", "T9"]
    t8, t9 = msg.vertebrae
    assert [t9.pose.position.x, t9.pose.position.y, t9.pose.position.z] == pytest.approx([0.01, -0.02, 0.3])
    assert [t9.pose.orientation.x, t9.pose.orientation.y, t9.pose.orientation.z, t9.pose.orientation.w] == \
        pytest.approx([0.0, 0.0, S45, S45])
    assert t9.scale == pytest.approx(1.1)
    lp = t9.landmarks[0]
    assert [lp.x, lp.y, lp.z] == pytest.approx([-0.0032, -0.042, 0.3])
    assert [t8.pose.position.x, t8.pose.position.y, t8.pose.position.z] == pytest.approx([0.012, -0.018, 0.33])
    assert t8.pose.orientation.w == pytest.approx(1.0)
    assert _spin_until(executor, lambda: DiagnosticStatus.OK in _levels(listener, talker.get_name()))


def test_missing_file_reports_error_without_crash(composed, tmp_path, vertebra_json):
    executor, talker, listener = composed(vertebra_file=str(tmp_path / "missing.json"))
    assert _spin_until(executor, lambda: DiagnosticStatus.ERROR in _levels(listener, talker.get_name()))
    status = [s for a in listener.diagnostics for s in a.status if s.level == DiagnosticStatus.ERROR][-1]
    assert "not found" in status.message
    assert not listener.models and talker.last_message is None
    # fixing the parameter at run time publishes the models
    talker.set_parameters([Parameter("vertebra_file", value=str(vertebra_json))])
    assert _spin_until(executor, lambda: listener.models)
    assert [v.label for v in listener.models[-1].vertebrae] == ["T8", "T9"]
    assert _spin_until(executor, lambda: DiagnosticStatus.OK in _levels(listener, talker.get_name()))


def test_invalid_file_and_wrong_frame(composed, tmp_path, vertebra_json):
    bad = tmp_path / "bad.json"
    bad.write_text("{ not json")
    executor, talker, listener = composed(vertebra_file=str(bad))
    assert talker.diagnostics.status.level == DiagnosticStatus.ERROR
    assert not talker.load_and_publish()
    talker.set_parameters([Parameter("vertebra_file", value=str(vertebra_json)),
                           Parameter("frame_id", value="other_world")])
    assert talker.diagnostics.status.level == DiagnosticStatus.ERROR
    assert "other_world" in talker.diagnostics.status.message
    result = talker.set_parameters([Parameter("republish_period", value=-1.0)])[0]
    assert not result.successful


def test_republish_period(composed, vertebra_json):
    executor, talker, listener = composed(vertebra_file=str(vertebra_json), republish_period=0.2)
    assert _spin_until(executor, lambda: len(listener.models) >= 3), "expected periodic republishing"
