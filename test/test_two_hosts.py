# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The scale-out path: translator + registration on host a, spine_model_node + a results subscriber on host b
(two network namespaces joined by a veth; plain DDS, each host with the nodes' default LOCALHOST range and the
other's address in ROS_STATIC_PEERS) give exactly the poses of the same nodes in one process, and the results
really crossed the veth. Root only; bounded by a small registration budget (60 evaluations, no restarts)."""
from __future__ import annotations

import os
import pathlib

import pytest
from conftest import child_env

from xdrr_ros.nodes import netns, two_hosts

ROOT = pathlib.Path(__file__).resolve().parents[1]
PARAMS = ["registration.max_evaluations=60", "registration.restarts=0", "translator.threads=1"]
BAG = ROOT / "bags" / "phantom_seed7"

_REASON = netns.unavailable_reason()
pytestmark = pytest.mark.skipif(_REASON is not None, reason=f"no network namespaces: {_REASON}")


def test_two_hosts_give_the_one_process_poses(tmp_path):
    env = child_env({"PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"})
    one = two_hosts.run_one_process(env, tmp_path, PARAMS, BAG, timeout=240.0)
    with netns.HostPair(f"h{os.getpid() % 10000}", subnet=9) as hosts:
        a, b, received = two_hosts.run_two_hosts(hosts, env, tmp_path, PARAMS, BAG, timeout=240.0)
    assert len(one["registrations"]) == 2 and len(one["spines"]) == 2
    assert len(one["registrations"]["1000000001.0"]["poses"]) == 14
    assert two_hosts.pose_difference(one, b, "registrations") == 0.0   # bit-identical
    assert two_hosts.pose_difference(one, b, "spines") == 0.0
    assert two_hosts.pose_difference(one, a, "spines") == 0.0          # host b's spine reached host a too
    sent = sum(r["bytes"] for r in b["registrations"].values())
    assert received > sent  # over the veth, not shared memory (Fast DDS's host id differs per namespace)
