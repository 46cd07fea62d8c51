# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""A small approximate-time synchroniser (there is no ``message_filters`` wheel): pairs one message per input
(e.g. the PA image, PA camera info, LAT image, LAT camera info) whose stamps agree within a tolerance.

Pure Python, no ROS: stamps are float seconds. Each input keeps a short queue (``queue_size``, newest last).
On every :meth:`add` the synchroniser looks for the NEWEST set - one message per input - whose stamps all lie
within ``tolerance`` of the message just added; when found it is returned (and removed, with everything older
in every queue, reported as dropped: ``older than the set taken``). Messages older than ``max_age`` relative
to the newest stamp seen are dropped as stale, and a full queue pushes its oldest out (``queue full``); all
drops are reported through :meth:`drain_dropped`, so a node can say which input is missing or lagging.

Bounded by construction: at most ``queue_size`` messages per input are held. :meth:`counts` accounts for
every message added: per input, ``received == matched + dropped (all reasons) + queued``.
"""
from __future__ import annotations

from collections import deque
from typing import Any, Hashable, Iterable


class StampSynchroniser:
    """Pair messages from ``keys`` (the input names) by stamp within ``tolerance`` seconds."""

    def __init__(self, keys: Iterable[Hashable], tolerance: float = 0.05, queue_size: int = 5,
                 max_age: float = 5.0):
        self.keys = tuple(keys)
        if len(set(self.keys)) != len(self.keys) or not self.keys:
            raise ValueError("keys must be distinct and not empty")
        if tolerance < 0 or queue_size < 1 or max_age <= 0:
            raise ValueError("tolerance >= 0, queue_size >= 1 and max_age > 0 are required")
        self.tolerance = float(tolerance)
        self.max_age = float(max_age)
        self._queues = {k: deque(maxlen=int(queue_size)) for k in self.keys}
        self._newest = float("-inf")
        self._dropped: list[tuple[Hashable, float, str]] = []
        self.matched = 0                                  # complete sets returned
        self._received = {k: 0 for k in self.keys}
        self._dropped_counts = {k: {} for k in self.keys}  # key -> {reason: count}
        self._max_queued = {k: 0 for k in self.keys}

    @property
    def queue_size(self) -> int:
        """The bound of each input's queue."""
        return self._queues[self.keys[0]].maxlen

    def _drop(self, key, stamp, reason):
        self._dropped.append((key, stamp, reason))
        counts = self._dropped_counts[key]
        counts[reason] = counts.get(reason, 0) + 1

    def add(self, key: Hashable, stamp: float, item: Any) -> dict | None:
        """Queue ``item`` of input ``key`` stamped ``stamp`` (s); return {key: (stamp, item)} when a complete
        set is ready, else None."""
        if key not in self._queues:
            raise KeyError(f"unknown input {key!r}; inputs: {self.keys}")
        stamp = float(stamp)
        q = self._queues[key]
        self._received[key] += 1
        if len(q) == q.maxlen:
            self._drop(key, q[0][0], "queue full")
        q.append((stamp, item))
        self._max_queued[key] = max(self._max_queued[key], len(q))
        self._newest = max(self._newest, stamp)
        self._expire()
        return self._match(key, stamp)

    def _expire(self):
        for k, q in self._queues.items():
            while q and q[0][0] < self._newest - self.max_age:
                self._drop(k, q.popleft()[0], "stale")

    def _match(self, key, stamp):
        chosen = {}
        for k, q in self._queues.items():
            near = [(abs(s - stamp), -s, i) for i, (s, _) in enumerate(q) if abs(s - stamp) <= self.tolerance]
            if not near:
                return None
            chosen[k] = min(near)[2]
        out = {k: self._queues[k][i] for k, i in chosen.items()}
        for k, i in chosen.items():
            q = self._queues[k]
            for _ in range(i):
                self._drop(k, q.popleft()[0], "older than the set taken")
            q.popleft()
        self.matched += 1
        return out

    def pending(self) -> dict:
        """{key: [stamps queued]} (for diagnostics)."""
        return {k: [s for s, _ in q] for k, q in self._queues.items()}

    def missing(self) -> list:
        """Inputs with nothing queued while another input has something: the ones a set is waiting for."""
        if not any(self._queues.values()):
            return []
        return [k for k, q in self._queues.items() if not q]

    def drain_dropped(self) -> list[tuple[Hashable, float, str]]:
        """(key, stamp, reason) of every message dropped since the last call (stale or pushed out)."""
        out, self._dropped = self._dropped, []
        return out

    def counts(self) -> dict:
        """{key: {received, matched, dropped: {reason: n}, queued, max_queued}}: ``received`` = ``matched`` +
        the drops + ``queued`` for every input; ``max_queued`` never exceeds :attr:`queue_size`."""
        return {k: {"received": self._received[k], "matched": self.matched, "dropped": dict(self._dropped_counts[k]),
                    "queued": len(q), "max_queued": self._max_queued[k]} for k, q in self._queues.items()}
