# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Network exposure of the nodes, across two network namespaces of this machine ("hosts" a and b, a veth
between them; root only, skipped otherwise).

Three translator_node processes run in namespace a: one with the nodes' own default (no discovery variable
set: ``xdrr_ros.nodes.discovery`` makes it LOCALHOST), one told ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` (the
control: the set-up can carry traffic across), one with the default plus the opt-in
``config/fastdds_loopback_only.xml``. A plain X-ray publisher (test/netns_xray_publisher.py, SUBNET) sends
complete X-ray sets; a translator that receives one logs "X-ray set dropped: no initial models" for it.

- from namespace b: the default translator receives nothing and is not seen; the SUBNET one receives;
- from namespace b naming a's address in ROS_STATIC_PEERS: the default translator DOES receive (the known
  limit of LOCALHOST in Jazzy, docs/security.md); the loopback-only profile receives nothing;
- the same publisher in namespace a (localhost): every translator receives (positive control).
"""
from __future__ import annotations

import json
import os
import pathlib
import sys
import time

import pytest
from conftest import child_env

from xdrr_ros.nodes import netns

ROOT = pathlib.Path(__file__).resolve().parents[1]
PUBLISHER = ROOT / "test" / "netns_xray_publisher.py"
PROFILE = ROOT / "config" / "fastdds_loopback_only.xml"
RECEIVED = "X-ray set dropped: no initial models"
PHASE_S = 8.0  # each publisher's run; discovery across the veth or loopback takes up to ~3 s

_REASON = netns.unavailable_reason()
pytestmark = pytest.mark.skipif(_REASON is not None, reason=f"no network namespaces: {_REASON}")


def _env(discovery_range=None, **extra):
    """A child's environment: this worktree first; no discovery variables but ``discovery_range`` (None =
    leave the choice to the code under test) and ``extra``."""
    env = child_env({"PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"})
    for var in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY",
                "FASTRTPS_DEFAULT_PROFILES_FILE"):
        env.pop(var, None)
    if discovery_range is not None:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery_range
    env.update(extra)
    return env


TRANSLATORS = {"default": _env(), "subnet": _env("SUBNET"),
               "loopback_profile": _env(FASTRTPS_DEFAULT_PROFILES_FILE=str(PROFILE))}


def _start_translators(hosts, tmp_path):
    procs = {}
    for key, env in TRANSLATORS.items():
        log = open(tmp_path / f"translator_{key}.log", "w")
        argv = [sys.executable, "-m", "xdrr_ros.nodes.translator_node", "--ros-args", "-r",
                f"__node:=translator_{key}", "-p", "threads:=1", "-p", "mesh_source:=message"]
        procs[key] = (hosts.popen("a", argv, env, stdout=log, stderr=log), tmp_path / f"translator_{key}.log")
    deadline = time.monotonic() + 120.0
    while time.monotonic() < deadline and not all("configured" in p.read_text() for _, p in procs.values()):
        assert all(proc.poll() is None for proc, _ in procs.values()), _logs(procs)
        time.sleep(0.5)
    assert all("configured" in p.read_text() for _, p in procs.values()), _logs(procs)
    return procs


def _logs(procs):
    return "\n".join(f"--- {k}\n{p.read_text()}" for k, (_, p) in procs.items())


def _received(procs):
    return {k: p.read_text().count(RECEIVED) for k, (_, p) in procs.items()}


def _publish(hosts, host, procs, **extra):
    """Run the publisher in ``host`` for PHASE_S; -> (what it saw, sets each translator received meanwhile)."""
    before = _received(procs)
    pub = hosts.popen(host, [sys.executable, str(PUBLISHER), str(PHASE_S)], _env("SUBNET", **extra),
                      stdout=-1, stderr=-1, text=True)
    out, err = pub.communicate(timeout=PHASE_S + 60.0)
    assert pub.returncode == 0, err
    time.sleep(1.0)  # what is in flight reaches the translators' logs
    after = _received(procs)
    return json.loads(out.strip().splitlines()[-1]), {k: after[k] - before[k] for k in after}


def test_other_namespace_can_neither_see_nor_inject(tmp_path):
    with netns.HostPair(f"e{os.getpid() % 10000}") as hosts:
        procs = _start_translators(hosts, tmp_path)
        try:
            seen, got = _publish(hosts, "b", procs)
            assert got["default"] == 0 and got["loopback_profile"] == 0, (got, _logs(procs))
            assert "/translator_default" not in seen["nodes"] and "translator_default" not in seen["nodes"]
            assert got["subnet"] > 0, (got, seen, _logs(procs))          # control: the veth carries DDS
            assert "translator_subnet" in seen["nodes"]

            seen, got = _publish(hosts, "b", procs, ROS_STATIC_PEERS=hosts.addresses["a"])
            assert got["default"] > 0, (got, seen)  # the documented limit of LOCALHOST: a peer told the address
            assert got["loopback_profile"] == 0, (got, seen)  # the opt-in profile closes it

            seen, got = _publish(hosts, "a", procs)                      # the same publisher on localhost
            assert all(n > 0 for n in got.values()), (got, seen, _logs(procs))
        finally:
            for proc, _ in procs.values():
                proc.terminate()
            for proc, _ in procs.values():
                proc.wait(20)
