# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The load shedding of the translator and registration nodes: one item in work, only the newest waits, every
offered item counted once; and the DDS loss count from publisher sequence numbers."""
import threading
from concurrent.futures import ThreadPoolExecutor

import pytest

from xdrr_ros.nodes.newest_only import WAITING_BOUND, NewestOnlyWorker
from xdrr_ros.nodes.sequence_gaps import UNSUPPORTED, SequenceGaps


def _balanced(c):
    return c["offered"] == c["processed"] + c["failed"] + c["superseded"] + c["waiting"] + c["running"]


def test_only_the_newest_waits_while_busy():
    """Item 0 blocks the worker while 1..49 are offered: 0 and 49 are processed, 1..48 superseded."""
    gate, started, done = threading.Event(), threading.Event(), []

    def process(item):
        started.set()
        gate.wait(10)
        done.append(item)

    with ThreadPoolExecutor(1) as pool:
        w = NewestOnlyWorker(process, pool.submit)
        assert w.offer(0) is False
        assert started.wait(10)
        superseded = [w.offer(i) for i in range(1, 50)]
        c = w.counts()
        assert superseded == [False] + [True] * 48
        assert c == {"offered": 50, "processed": 0, "failed": 0, "superseded": 48, "waiting": 1, "running": 1,
                     "max_waiting": WAITING_BOUND, "waiting_bound": 1}
        assert not w.idle()
        gate.set()
    assert done == [0, 49] and w.idle()
    c = w.counts()
    assert _balanced(c) and c["processed"] == 2 and c["waiting"] == c["running"] == 0


def test_a_failing_item_is_counted_reported_and_the_next_goes_on():
    gate, started, errors, done = threading.Event(), threading.Event(), [], []

    def process(item):
        started.set()
        gate.wait(10)
        if item == "bad":
            raise ValueError("boom")
        done.append(item)

    with ThreadPoolExecutor(1) as pool:
        w = NewestOnlyWorker(process, pool.submit, lambda item, e: errors.append((item, str(e))))
        w.offer("bad")
        assert started.wait(10)
        w.offer("good")
        gate.set()
    assert errors == [("bad", "boom")] and done == ["good"]
    c = w.counts()
    assert _balanced(c) and c["failed"] == 1 and c["processed"] == 1


def test_a_worker_that_cannot_start_counts_the_item_as_failed():
    pool = ThreadPoolExecutor(1)
    pool.shutdown()
    w = NewestOnlyWorker(lambda item: None, pool.submit)
    with pytest.raises(RuntimeError):
        w.offer(1)
    c = w.counts()
    assert _balanced(c) and c["failed"] == 1 and w.idle()


def test_sequence_gaps_count_lost_messages():
    g = SequenceGaps()
    for seq in (5, 6, 9, 10, 14):       # first seen 5: nothing before it is counted; gaps 2 + 3
        g.add(seq)
    assert (g.received, g.lost, g.published, g.restarts) == (5, 5, 10, 0)
    g.add(1)                            # a restarted publisher: a new baseline, nothing counted
    g.add(3)
    assert (g.received, g.lost, g.restarts) == (7, 6, 1)
    assert g.supported


def test_sequence_gaps_without_sequence_numbers():
    g = SequenceGaps()
    g.add(None)
    g.add(UNSUPPORTED)
    assert (g.received, g.lost, g.supported) == (2, 0, False)
