# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Round trips of one message between two processes: the cost of a host boundary without the pipeline's
compute around it (``xdrr bench two-hosts``).

``python -m xdrr_ros.nodes.echo_probe echo``: republishes every ``sensor_msgs/Image`` of ``probe/ping`` on
``probe/pong``. ``python -m xdrr_ros.nodes.echo_probe probe --bytes N --count C``: sends a payload of N bytes,
waits for its echo, C times (one in flight; the first 5 are dropped as warm-up), prints the round-trip times
(s) as one JSON list. Both with the results' QoS (reliable, keep last 10).
"""
from __future__ import annotations

import json
import sys
import time

from . import discovery


def _node(name):
    import rclpy
    from sensor_msgs.msg import Image

    from .qos import result_qos

    node = rclpy.create_node(name)
    return node, Image, result_qos()


def _echo():
    import rclpy

    node, image, qos = _node("echo_probe_echo")
    pub = node.create_publisher(image, "probe/pong", qos)
    node.create_subscription(image, "probe/ping", pub.publish, qos)
    print("ready", flush=True)
    rclpy.spin(node)


def _probe(size, count, timeout=60.0):
    import rclpy

    node, image, qos = _node("echo_probe_probe")
    got = []
    pub = node.create_publisher(image, "probe/ping", qos)
    node.create_subscription(image, "probe/pong", lambda m: got.append(time.monotonic()), qos)
    deadline = time.monotonic() + timeout
    while (pub.get_subscription_count() == 0 or node.count_publishers("probe/pong") == 0) \
            and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    time.sleep(1.0)  # both sides matched both ways
    msg = image(height=1, width=size, encoding="mono8", step=size, data=bytes(size))
    rtts = []
    for _ in range(count + 5):
        n, t0 = len(got), time.monotonic()
        pub.publish(msg)
        while len(got) == n and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.01)
        rtts.append(got[-1] - t0 if len(got) > n else float("nan"))
    print(json.dumps(rtts[5:]), flush=True)


def main(argv=None):
    """``echo`` or ``probe [--bytes N] [--count C]``."""
    import argparse

    from rclpy.executors import ExternalShutdownException

    p = argparse.ArgumentParser(prog="echo_probe")
    p.add_argument("role", choices=("echo", "probe"))
    p.add_argument("--bytes", type=int, default=100000)
    p.add_argument("--count", type=int, default=200)
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    discovery.init()
    try:
        _echo() if args.role == "echo" else _probe(args.bytes, args.count)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    import rclpy

    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
