# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""One "host" of a distributed pipeline: the chosen nodes composed in one process (one executor).

``python -m xdrr_ros.nodes.pipeline_host --nodes replay,translator,registration,spine,collector --bag BAG
--param registration.max_evaluations=60 --out OUT.json --pairs 2``. Nodes: ``replay`` (mcap_replay of
``--bag``, created last so the others are configured first), ``translator``, ``registration``, ``spine``
(translator and registration with ``mesh_source: phantom_ct``), ``collector`` (a :class:`SessionMonitor`).
``--param NODE.NAME=VALUE`` (YAML value) sets a node parameter. Prints ``ready`` once every node is built;
with a collector it ends when ``--pairs`` registrations (and spines, when ``spine`` or ``--expect-spine``)
were heard, writing what it heard to ``--out``; otherwise it runs until SIGINT / SIGTERM. The orchestration
of one-process and two-host runs is :mod:`xdrr_ros.nodes.two_hosts`.
"""
from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time

import yaml

from . import discovery

NODES = ("translator", "registration", "spine", "collector", "replay")


def _parse(argv):
    p = argparse.ArgumentParser(prog="pipeline_host", description=__doc__.splitlines()[0])
    p.add_argument("--nodes", required=True, help=f"comma-separated subset of {', '.join(NODES)}")
    p.add_argument("--bag", default="bags/phantom_seed7", help="what the replay plays")
    p.add_argument("--param", action="append", default=[], metavar="NODE.NAME=VALUE", help="a node parameter")
    p.add_argument("--out", default="", help="JSON file for what the collector heard")
    p.add_argument("--pairs", type=int, default=2, help="X-ray pairs to wait for (collector)")
    p.add_argument("--expect-spine", action="store_true", help="wait for the spines too (spine on another host)")
    p.add_argument("--timeout", type=float, default=300.0, help="give up after this many seconds")
    args = p.parse_args(argv)
    args.nodes = [n for n in args.nodes.split(",") if n]
    unknown = set(args.nodes) - set(NODES)
    if unknown:
        p.error(f"unknown nodes {sorted(unknown)}")
    return args


def _overrides(params, node):
    from rclpy.parameter import Parameter

    out = []
    for item in params:
        key, value = item.split("=", 1)
        owner, name = key.split(".", 1)
        if owner == node:
            out.append(Parameter(name, value=yaml.safe_load(value)))
    return out


def _build(args):
    from rclpy.parameter import Parameter

    from .mcap_replay import McapReplay
    from .registration_node import RegistrationNode
    from .session_monitor import SessionMonitor
    from .spine_model_node import SpineModelNode
    from .translator_node import TranslatorNode

    classes = {"translator": TranslatorNode, "registration": RegistrationNode, "spine": SpineModelNode,
               "collector": SessionMonitor, "replay": McapReplay}
    defaults = {"translator": [Parameter("mesh_source", value="phantom_ct")],
                "registration": [Parameter("mesh_source", value="phantom_ct")],
                "replay": [Parameter("bag", value=args.bag), Parameter("delay", value=2.0)]}
    return {name: classes[name](parameter_overrides=defaults.get(name, []) + _overrides(args.param, name))
            for name in NODES if name in args.nodes}


def heard(monitor) -> dict:
    """What a collector heard, JSON-ready: per stamp the X-ray pair's arrival, the registrations' and the
    spine's arrival (steady clock, shared by every namespace of a machine), their poses
    ``[label, x, y, z, qx, qy, qz, qw]`` (metres, exact floats) and the registrations' serialized size."""
    from rclpy.serialization import serialize_message

    def poses(models):
        return [[m.label, m.pose.position.x, m.pose.position.y, m.pose.position.z, m.pose.orientation.x,
                 m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w] for m in models]

    return {"images": {str(s): max(v.values()) for s, v in monitor.image_arrivals.items() if len(v) == 2},
            "registrations": {str(s): {"t": t, "poses": poses([r.fitted for r in m.registrations]),
                                       "status": [r.status for r in m.registrations],
                                       "bytes": len(serialize_message(m))}
                              for s, (t, m) in monitor.results.items()},
            "spines": {str(s): {"t": t, "poses": poses(m.vertebrae)} for s, (t, m) in monitor.spines.items()}}


def _done(nodes, args):
    monitor = nodes.get("collector")
    if monitor is None:
        return False
    spines = "spine" in nodes or args.expect_spine
    return len(monitor.results) >= args.pairs and (not spines or len(monitor.spines) >= args.pairs)


def main(argv=None):
    """Run the chosen nodes until done (collector) or SIGINT / SIGTERM. Returns 0 when done, 1 on timeout."""
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    args = _parse(sys.argv[1:] if argv is None else argv)
    stop = threading.Event()
    discovery.init(signal_handler_options=SignalHandlerOptions.NO)
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.set())
    nodes = _build(args)
    ex = MultiThreadedExecutor(num_threads=4)
    for n in nodes.values():
        ex.add_node(n)
    print("ready", flush=True)
    deadline = time.monotonic() + args.timeout
    try:
        while not stop.is_set() and not _done(nodes, args) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        if "collector" in nodes and args.out:
            with open(args.out, "w") as f:
                json.dump(heard(nodes["collector"]), f)
    finally:
        ex.shutdown()  # no callback runs while the nodes close
        for n in nodes.values():
            if hasattr(n, "close"):
                n.close()
            n.destroy_node()
        import rclpy

        rclpy.try_shutdown()
    return 0 if stop.is_set() or _done(nodes, args) else 1


if __name__ == "__main__":
    sys.exit(main())
