# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Messages lost below the application, counted from the publisher's sequence numbers (no ROS here).

A KEEP_LAST subscription never blocks its publisher: when the subscriber does not take samples as fast as
they come, the reader's history (``depth``) overwrites the oldest, and a writer's own KEEP_LAST history
may drop samples a slow reader has not acknowledged yet. Neither is reported to rclpy (no message-lost
event fires for it; measured with Fast DDS, see docs/reliability.md). Each message's ``MessageInfo`` carries
the writer's ``publication_sequence_number`` (1, 2, 3, ... per publisher), so a gap between two received
numbers is that many messages lost on the way. :class:`SequenceGaps` counts them for one topic, assuming
one publisher per topic: a number that does not increase means a new (restarted) publisher and starts a
new baseline (``restarts``), nothing counted. Numbers before the first one received are not counted (a
late-joining volatile subscriber was never owed them). An RMW without sequence numbers (``None`` or
:data:`UNSUPPORTED`) leaves ``supported`` false and ``lost`` 0.
"""
from __future__ import annotations

UNSUPPORTED = 2 ** 64 - 1  # RMW_MESSAGE_INFO_SEQUENCE_NUMBER_UNSUPPORTED


class SequenceGaps:
    """Received and lost messages of one topic; ``published`` = received + lost since the first received."""

    def __init__(self):
        self.received = 0
        self.lost = 0
        self.restarts = 0
        self.supported = True
        self._last = None

    def add(self, sequence_number) -> int:
        """Count one received message with the writer's ``sequence_number``; returns the gap before it."""
        self.received += 1
        if sequence_number is None or int(sequence_number) >= UNSUPPORTED:
            self.supported = False
            return 0
        seq, gap = int(sequence_number), 0
        if self._last is not None and seq > self._last:
            gap = seq - self._last - 1
        elif self._last is not None:
            self.restarts += 1
        self._last = seq
        self.lost += gap
        return gap

    @property
    def published(self) -> int:
        """Messages the publisher sent since the first one received (received + lost)."""
        return self.received + self.lost
