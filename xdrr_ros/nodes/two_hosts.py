# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The pipeline over two "hosts", and ``xdrr bench two-hosts``.

Host a (network namespace): the replay of ``bags/phantom_seed7``, translator_node, registration_node and a
collector; host b: spine_model_node and a collector (the results subscriber). Plain DDS between them: each
host keeps the nodes' default discovery range (LOCALHOST: nothing is announced beyond the host) and names the
other in ``ROS_STATIC_PEERS``, as two machines would. The reference is the same nodes in ONE process.
Each host is a :mod:`xdrr_ros.nodes.pipeline_host` process. Root only (:mod:`xdrr_ros.nodes.netns`).

``xdrr bench two-hosts [--runs N] [--max-evaluations M] [--json OUT]`` alternates one-process and two-host
runs and prints the medians (X-ray pair -> registrations, pair -> spine, as heard on host b), whether the
poses agree, and half the median round trip of a registrations-sized message within a host and across.
"""
from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

import numpy as np

from .. import cli_args as check
from .node_processes import child_env

HOST_A = "replay,translator,registration,collector"
HOST_B = "spine,collector"
ONE_PROCESS = "replay,translator,registration,spine,collector"


def host_env(base: dict, peer: str | None = None) -> dict:
    """``base`` without discovery settings (the nodes' default applies), plus ``ROS_STATIC_PEERS=peer``."""
    dropped = ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY")
    env = {k: v for k, v in base.items() if k not in dropped}
    if peer:
        env["ROS_STATIC_PEERS"] = peer
    return env


def _host(nodes, out, params, bag, extra=()):
    return [sys.executable, "-m", "xdrr_ros.nodes.pipeline_host", "--nodes", nodes, "--bag", str(bag),
            "--out", str(out), *sum((["--param", p] for p in params), []), *extra]


def _start(popen, argv, env, log_path):
    """Start a host process (its stderr to ``log_path``) and wait for its ``ready`` line (its nodes are
    configured)."""
    with open(log_path, "w") as log:  # the child holds its own copy of the handle
        proc = popen(argv, env=env, stdout=subprocess.PIPE, stderr=log, text=True)
    for line in proc.stdout:
        if line.strip() == "ready":
            return proc
    raise RuntimeError(f"{argv[3:5]} ended before it was ready; see {log_path}")


def _finish(proc, timeout):
    try:
        rc = proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        rc = proc.wait()
    if rc != 0:
        raise RuntimeError(f"host process exited with {rc}")


def run_one_process(env, folder, params, bag, timeout=300.0) -> dict:
    """Every node in one process; -> what its collector heard (``pipeline_host.heard``)."""
    folder = pathlib.Path(folder)
    out = folder / "one_process.json"
    proc = _start(subprocess.Popen, _host(ONE_PROCESS, out, params, bag, ["--timeout", str(timeout)]),
                  host_env(env), folder / "one_process.log")
    _finish(proc, timeout + 30.0)
    return json.loads(out.read_text())


def run_two_hosts(hosts, env, folder, params, bag, timeout=300.0):
    """Host b first (spine + collector), then host a; -> (heard on a, heard on b, bytes host b received)."""
    folder = pathlib.Path(folder)
    rx0 = hosts.received_bytes("b")
    b = _start(lambda argv, **kw: hosts.popen("b", argv, **kw),
               _host(HOST_B, folder / "host_b.json", params, bag, ["--timeout", str(timeout)]),
               host_env(env, hosts.addresses["a"]), folder / "host_b.log")
    a = None
    try:
        a = _start(lambda argv, **kw: hosts.popen("a", argv, **kw),
                   _host(HOST_A, folder / "host_a.json", params, bag, ["--expect-spine", "--timeout", str(timeout)]),
                   host_env(env, hosts.addresses["b"]), folder / "host_a.log")
        _finish(b, timeout + 30.0)
        _finish(a, 60.0)
    finally:
        for p in (b, a):
            if p is not None and p.poll() is None:
                p.kill()
    return (json.loads((folder / "host_a.json").read_text()), json.loads((folder / "host_b.json").read_text()),
            hosts.received_bytes("b") - rx0)


def round_trips(hosts, env, echo_host, size, count=200) -> list:
    """Round-trip times (s) of a ``size``-byte message from a probe on host a to an echo on ``echo_host``."""
    peer = hosts.addresses["b"] if echo_host == "b" else None
    echo = _start(lambda argv, **kw: hosts.popen(echo_host, argv, **kw),
                  [sys.executable, "-m", "xdrr_ros.nodes.echo_probe", "echo"],
                  host_env(env, hosts.addresses["a"] if echo_host == "b" else None), os.devnull)
    try:
        probe = hosts.popen("a", [sys.executable, "-m", "xdrr_ros.nodes.echo_probe", "probe", "--bytes", str(size),
                                  "--count", str(count)], env=host_env(env, peer), stdout=subprocess.PIPE, text=True)
        out, _ = probe.communicate(timeout=120)
    finally:
        echo.terminate()
        echo.wait(20)
    return json.loads(out.strip().splitlines()[-1])


def pose_difference(reference: dict, other: dict, kind: str) -> float:
    """Largest absolute difference of any pose number (m / quaternion) between two collectors' ``kind``
    ('registrations' or 'spines'), stamp by stamp; inf when labels or stamps differ."""
    if set(reference[kind]) != set(other[kind]):
        return float("inf")
    worst = 0.0
    for stamp, r in reference[kind].items():
        p, q = r["poses"], other[kind][stamp]["poses"]
        if [x[0] for x in p] != [x[0] for x in q]:
            return float("inf")
        worst = max(worst, float(np.max(np.abs(np.array([x[1:] for x in p]) - np.array([x[1:] for x in q])))))
    return worst


def latencies(images: dict, regs: dict, spines: dict) -> dict:
    """Per stamp (s): the X-ray pair's arrival -> the registrations', -> the spine's arrival."""
    rows = {"registrations_s": [], "spine_s": []}
    for stamp, t_image in images.items():
        if stamp in regs and stamp in spines:
            rows["registrations_s"].append(regs[stamp]["t"] - t_image)
            rows["spine_s"].append(spines[stamp]["t"] - t_image)
    return rows


def add_arguments(parser):
    """``xdrr bench two-hosts`` arguments."""
    parser.add_argument("--runs", type=check.integer(1, 100), default=2,
                        help="runs of each layout (default 2; 2 X-ray pairs each)")
    parser.add_argument("--max-evaluations", type=check.integer(10, 100000), default=60,
                        help="registration budget per vertebra")
    parser.add_argument("--bag", type=check.input_path("dir"), default="bags/phantom_seed7",
                        help="the replayed session")
    parser.add_argument("--json", type=check.output_file, metavar="OUT", help="write the results as JSON to OUT")


def run(args):
    """``xdrr bench two-hosts``."""
    import tempfile

    from . import netns

    reason = netns.unavailable_reason()
    if reason:
        print(f"xdrr bench two-hosts skipped: it needs network namespaces ({reason})")
        return 0
    params = [f"registration.max_evaluations={args.max_evaluations}", "registration.restarts=0",
              "translator.threads=1"]
    env = dict(child_env(), ROS_DOMAIN_ID=os.environ.get("ROS_DOMAIN_ID", str(1 + os.getpid() % 100)))
    rows = {"one_process": [], "two_hosts": []}
    agree, received, sizes = [], [], []
    with netns.HostPair(f"b{os.getpid() % 10000}", subnet=8) as hosts:
        for i in range(args.runs):
            folder = pathlib.Path(tempfile.mkdtemp(prefix=f"xdrr_two_hosts_{i}_"))
            one = run_one_process(env, folder, params, args.bag)
            a, b, rx = run_two_hosts(hosts, env, folder, params, args.bag)
            rows["one_process"].append(latencies(one["images"], one["registrations"], one["spines"]))
            rows["two_hosts"].append(latencies(a["images"], b["registrations"], b["spines"]))
            agree.append({k: pose_difference(one, b, k) for k in ("registrations", "spines")})
            received.append(rx)
            sizes += [r["bytes"] for r in b["registrations"].values()]
        size = int(np.median(sizes))
        rtt = {where: round_trips(hosts, env, host, size) for where, host in (("one_host", "a"), ("two_hosts", "b"))}
    return _report(rows, agree, received, rtt, size, args)


def _report(rows, agree, received, rtt, size, args):
    med = {layout: {k: float(np.median(sum((r[k] for r in runs), []))) for k in runs[0]}
           for layout, runs in rows.items()}
    for layout, m in med.items():
        print(f"{layout:>11}: median pair -> registrations {m['registrations_s']:.3f} s, pair -> spine "
              f"{m['spine_s']:.3f} s")
    added = med["two_hosts"]["spine_s"] - med["one_process"]["spine_s"]
    print(f"added by the host boundary: pair -> spine {added:+.3f} s (median over {args.runs} runs x pairs); pose "
          f"differences two hosts vs one process: {agree}; host b received {received} bytes over the veth")
    one_way = {k: 1000.0 * float(np.nanmedian(v)) / 2.0 for k, v in rtt.items()}
    print(f"a {size}-byte message (the registrations' size), half the median round trip of {len(rtt['one_host'])}: "
          f"between two processes of one host {one_way['one_host']:.3f} ms, across the hosts "
          f"{one_way['two_hosts']:.3f} ms (added {one_way['two_hosts'] - one_way['one_host']:+.3f} ms)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"median": med, "rows": rows, "pose_difference": agree, "veth_bytes_b": received,
                       "message_bytes": size, "one_way_ms": one_way, "round_trips_s": rtt}, f, indent=1)
    return 0 if all(d == 0.0 for a in agree for d in a.values()) else 1
