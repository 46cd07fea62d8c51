# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The stamp synchroniser of the translator node: known pairings, tolerance, stale and missing inputs."""
import pytest

from xdrr_ros.nodes.sync import StampSynchroniser

KEYS = ("pa_img", "pa_info", "lat_img", "lat_info")


def test_pairs_within_tolerance_in_any_arrival_order():
    s = StampSynchroniser(KEYS, tolerance=0.05)
    assert s.add("lat_info", 10.02, "d") is None
    assert s.add("pa_img", 10.00, "a") is None
    assert s.add("pa_info", 10.01, "b") is None
    out = s.add("lat_img", 10.03, "c")
    assert {k: v[1] for k, v in out.items()} == {"pa_img": "a", "pa_info": "b", "lat_img": "c", "lat_info": "d"}
    assert s.pending() == {k: [] for k in KEYS}


def test_mismatched_stamps_do_not_pair_and_become_stale():
    s = StampSynchroniser(KEYS, tolerance=0.05, max_age=1.0)
    for k in KEYS[:3]:
        assert s.add(k, 5.0, k) is None
    assert s.add("lat_info", 5.2, "late") is None          # outside the tolerance: no pair
    assert s.missing() == []
    for k in KEYS[:3]:
        assert s.add(k, 7.0, k) is None                      # 2 s later: the 5.0 set is stale
    dropped = s.drain_dropped()
    assert sorted((k, st) for k, st, why in dropped) == sorted([(k, 5.0) for k in KEYS[:3]] + [("lat_info", 5.2)])
    assert {why for *_, why in dropped} == {"stale"}
    assert s.missing() == ["lat_info"]
    out = s.add("lat_info", 7.01, "ok")
    assert out is not None and out["lat_info"] == (7.01, "ok")


def test_newest_match_is_taken_and_older_removed():
    s = StampSynchroniser(("a", "b"), tolerance=0.1, queue_size=3)
    s.add("a", 1.0, 1)
    s.add("a", 2.0, 2)
    out = s.add("b", 2.05, "x")
    assert out["a"] == (2.0, 2)
    assert s.pending() == {"a": [], "b": []}                 # the unmatched older 1.0 went with it
    assert s.drain_dropped() == [("a", 1.0, "older than the set taken")]
    for t in (3.0, 4.0, 5.0, 6.0):
        s.add("a", t, t)
    assert [why for *_, why in s.drain_dropped()] == ["queue full"]


def test_every_message_is_accounted_for_and_queues_stay_bounded():
    """received == matched + dropped + queued per input, over a seeded stream where views go missing, lag or
    come with stamps out of tolerance; no queue ever holds more than queue_size."""
    import random

    rng = random.Random(3)
    s = StampSynchroniser(KEYS, tolerance=0.05, queue_size=3, max_age=1.0)
    received = dict.fromkeys(KEYS, 0)
    for i in range(400):
        t = 0.2 * i
        for k in KEYS:
            if rng.random() < 0.15:                               # this view's message lost
                continue
            s.add(k, t + (0.3 if rng.random() < 0.05 else 0.0), (k, i))
            received[k] += 1
            assert all(len(q) <= 3 for q in s.pending().values())
    counts = s.counts()
    drained = s.drain_dropped()
    assert s.matched > 100
    for k in KEYS:
        c = counts[k]
        assert c["received"] == received[k]
        assert c["received"] == c["matched"] + sum(c["dropped"].values()) + c["queued"], (k, c)
        assert c["max_queued"] == 3 == s.queue_size
        assert sum(c["dropped"].values()) == sum(1 for key, *_ in drained if key == k)
    assert {why for *_, why in drained} == {"older than the set taken", "queue full", "stale"}


def test_bad_arguments():
    with pytest.raises(ValueError):
        StampSynchroniser(("a", "a"))
    with pytest.raises(ValueError):
        StampSynchroniser(("a",), tolerance=-1)
    with pytest.raises(KeyError):
        StampSynchroniser(("a",)).add("z", 0.0, None)
