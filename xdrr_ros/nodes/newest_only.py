# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Load shedding for a stage slower than its input: one item in work, only the NEWEST waiting (no ROS here).

:class:`NewestOnlyWorker` hands items to ``process`` one at a time on a worker (``submit``, e.g. a
one-thread ``ThreadPoolExecutor.submit``). While an item is being processed, a newly offered item waits;
a second offer supersedes the waiting one (it is dropped and counted), so at most :data:`WAITING_BOUND`
item waits, whatever the input rate: the backlog can never grow, and the item processed next is always
the newest. Every offered item ends in exactly one counter::

    offered == processed + failed + superseded + waiting + running

(``running`` is 1 while an item is in work). ``process`` raising counts as ``failed`` and is passed to
``on_error(item, exception)``; the worker goes on with the waiting item.
"""
from __future__ import annotations

import threading
from typing import Any, Callable

WAITING_BOUND = 1  # items that may wait while one is in work


class NewestOnlyWorker:
    """Run ``process(item)`` through ``submit``; while busy keep only the newest offered item."""

    def __init__(self, process: Callable[[Any], Any], submit: Callable[..., Any],
                 on_error: Callable[[Any, BaseException], Any] | None = None):
        self._process, self._submit, self._on_error = process, submit, on_error
        self._lock = threading.Lock()
        self._running = False
        self._waiting: list = []  # at most WAITING_BOUND items
        self.offered = self.processed = self.failed = self.superseded = 0
        self.max_waiting = 0

    def offer(self, item) -> bool:
        """Hand ``item`` over: start it now when idle, else make it the waiting item (superseding an older
        waiting one). Returns True when an older item was superseded."""
        with self._lock:
            self.offered += 1
            if self._running:
                dropped = len(self._waiting) == WAITING_BOUND
                if dropped:
                    self._waiting.pop(0)
                    self.superseded += 1
                self._waiting.append(item)
                self.max_waiting = max(self.max_waiting, len(self._waiting))
                return dropped
            self._running = True
        try:
            self._submit(self._run, item)
        except Exception:
            with self._lock:       # the worker is gone (shut down): the item is lost, counted as failed
                self._running = False
                self.failed += 1
            raise
        return False

    def _run(self, item):
        while True:
            error = None
            try:
                self._process(item)
            except Exception as e:  # noqa: BLE001 - a failing item must not stop the worker
                error = e
                if self._on_error is not None:
                    self._on_error(item, e)
            with self._lock:
                self.processed += error is None
                self.failed += error is not None
                self._running = bool(self._waiting)
                if not self._running:
                    return
                item = self._waiting.pop(0)

    def idle(self) -> bool:
        """True when nothing is in work or waiting."""
        with self._lock:
            return not self._running and not self._waiting

    def counts(self) -> dict:
        """A consistent snapshot: offered, processed, failed, superseded, waiting, running, max_waiting,
        waiting_bound (``offered`` = the sum of the next five)."""
        with self._lock:
            return {"offered": self.offered, "processed": self.processed, "failed": self.failed,
                    "superseded": self.superseded, "waiting": len(self._waiting), "running": int(self._running),
                    "max_waiting": self.max_waiting, "waiting_bound": WAITING_BOUND}
