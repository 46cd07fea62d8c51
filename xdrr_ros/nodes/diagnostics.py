# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Small helpers to publish a node's health on ``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``)."""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from .qos import diagnostics_qos

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
STALE = DiagnosticStatus.STALE
DIAGNOSTICS_TOPIC = "/diagnostics"


def make_status(name: str, level: bytes, message: str, values=None, hardware_id: str = "") -> DiagnosticStatus:
    """A ``DiagnosticStatus``; ``values``: a mapping (or pairs) of key -> value, values turned into str."""
    items = values.items() if hasattr(values, "items") else (values or ())
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                            values=[KeyValue(key=str(k), value=str(v)) for k, v in items])


class DiagnosticsPublisher:
    """Publishes one node's current status on ``/diagnostics``, on change and every ``period`` seconds.

    With ``stage`` (:meth:`set`), a node reports one status per processing stage, named
    ``<node>: <stage>`` (e.g. ``translator_node: input``, ``translator_node: translation``); every
    publication carries all stages' latest statuses. Callables given to :meth:`add_refresh` run before each
    periodic publication (a stage whose values are counters is brought up to date there)."""

    def __init__(self, node, name: str | None = None, period: float = 1.0):
        self._node = node
        self._name = name or f"{node.get_name()}"
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, diagnostics_qos())
        self._status = make_status(self._name, STALE, "starting")
        self._stages = {}
        self._refresh = []
        self._timer = node.create_timer(period, self._tick) if period > 0 else None

    def add_refresh(self, callback):
        """Call ``callback()`` before every periodic publication."""
        self._refresh.append(callback)

    def _tick(self):
        for callback in self._refresh:
            callback()
        self.publish()

    @property
    def status(self) -> DiagnosticStatus:
        """The last status set (any stage)."""
        return self._status

    def stage_status(self, stage: str) -> DiagnosticStatus | None:
        """The latest status of one stage (None before it was set)."""
        return self._stages.get(stage)

    def set(self, level: bytes, message: str, values=None, stage: str | None = None, publish: bool = True):
        """Set the status (of ``stage`` when given) and publish it now (``publish``) or with the next period."""
        name = self._name if stage is None else f"{self._name}: {stage}"
        self._status = make_status(name, level, message, values)
        if stage is not None:
            self._stages[stage] = self._status
        if publish:
            self.publish()

    def publish(self):
        """Publish the current status, or every stage's latest status (stamped now)."""
        msg = DiagnosticArray(status=list(self._stages.values()) if self._stages else [self._status])
        msg.header.stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(msg)
