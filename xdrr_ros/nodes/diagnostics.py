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
    """Publishes one node's current status on ``/diagnostics``, on change and every ``period`` seconds."""

    def __init__(self, node, name: str | None = None, period: float = 1.0):
        self._node = node
        self._name = name or f"{node.get_name()}"
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, diagnostics_qos())
        self._status = make_status(self._name, STALE, "starting")
        self._timer = node.create_timer(period, self.publish) if period > 0 else None

    @property
    def status(self) -> DiagnosticStatus:
        """The last status set."""
        return self._status

    def set(self, level: bytes, message: str, values=None):
        """Set the status and publish it now."""
        self._status = make_status(self._name, level, message, values)
        self.publish()

    def publish(self):
        """Publish the current status (stamped now)."""
        msg = DiagnosticArray(status=[self._status])
        msg.header.stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(msg)
