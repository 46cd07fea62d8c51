# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr bench replay``: how faithfully ``mcap_replay`` keeps a recording's timing.

Writes a bag of ``--messages`` PoseArrays ``--period`` seconds apart, replays it in-process at ``--rate``
into a subscriber and reports the inter-arrival times (median, 5th / 95th percentile, max) against the
recorded period / rate.
"""
from __future__ import annotations

import json
import tempfile
import time

import numpy as np

from .. import cli_args as check
from . import discovery


def add_arguments(parser):
    """``xdrr bench replay`` arguments."""
    parser.add_argument("--json", type=check.output_file, metavar="OUT", help="write the results as JSON to OUT")
    parser.add_argument("--messages", type=check.integer(1, 100000), default=100,
                        help="messages in the bag (default 100)")
    parser.add_argument("--period", type=check.real(0.001, 60.0), default=0.1, help="recorded period, s (default 0.1)")
    parser.add_argument("--rate", type=check.real(0.01, 1000.0), default=1.0, help="replay rate factor (default 1)")


def _bag(folder, n, period):
    from geometry_msgs.msg import PoseArray
    from rclpy.serialization import serialize_message

    from .mcap_bag import BagWriter
    from .qos import result_qos

    w = BagWriter(folder)
    w.add_topic("/bench/poses", "geometry_msgs/msg/PoseArray", [result_qos()])
    for i in range(n):
        m = PoseArray()
        m.header.stamp.sec = i
        w.write("/bench/poses", serialize_message(m), 10 ** 9 + int(i * period * 1e9))
    w.close()


def run(args):
    """``xdrr bench replay``."""
    import rclpy
    from geometry_msgs.msg import PoseArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from .mcap_replay import McapReplay
    from .qos import result_qos

    folder = tempfile.mkdtemp(prefix="xdrr_bench_replay_") + "/bag"
    _bag(folder, args.messages, args.period)
    discovery.init()
    arrivals = []
    try:
        sink = rclpy.create_node("bench_sink")
        sink.create_subscription(PoseArray, "/bench/poses", lambda m: arrivals.append(time.monotonic()), result_qos())
        replay = McapReplay(parameter_overrides=[Parameter("bag", value=folder), Parameter("rate", value=args.rate),
                                                 Parameter("delay", value=1.0)])
        ex = SingleThreadedExecutor()
        ex.add_node(sink)
        ex.add_node(replay)
        deadline = time.monotonic() + 10.0 + args.messages * args.period / args.rate
        while len(arrivals) < args.messages and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        replay.close()
    finally:
        rclpy.try_shutdown()
    gaps = np.diff(arrivals) * 1000.0
    res = {"messages": args.messages, "received": len(arrivals), "expected_ms": 1000.0 * args.period / args.rate,
           "median_ms": float(np.median(gaps)), "p5_ms": float(np.percentile(gaps, 5)),
           "p95_ms": float(np.percentile(gaps, 95)), "max_ms": float(gaps.max())}
    print(f"replay of {res['received']}/{args.messages} messages, expected {res['expected_ms']:.2f} ms apart: median "
          f"{res['median_ms']:.2f} ms, p5 {res['p5_ms']:.2f}, p95 {res['p95_ms']:.2f}, max {res['max_ms']:.2f} ms")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1)
    return 0
