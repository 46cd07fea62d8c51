# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr bench recorder-kill``: what a recorder killed with SIGKILL loses.

Starts ``xdrr record`` as its own process, publishes PoseArrays at ``--hz`` from this process, kills the
recorder with SIGKILL ``--kill-after`` seconds into the stream (publishing goes on), runs ``xdrr bag
recover`` and reports, per run and as medians: messages sent before the kill, recovered, lost, and the loss
in seconds of stream (lost / hz) against ``--max-chunk-duration``, and how long before the kill the newest
recovered message was received (its log time: the flush policy bounds this; messages still in transit to a
starved recorder are lost on top).
"""
from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

from .. import cli_args as check
from .mcap_bag import bag_file
from .node_processes import child_env
from .mcap_intact import IntactReader
from .mcap_recover import default_output


def add_arguments(parser):
    """``xdrr bench recorder-kill`` arguments."""
    parser.add_argument("--json", type=check.output_file, metavar="OUT", help="write the results as JSON to OUT")
    parser.add_argument("--runs", type=check.integer(1, 1000), default=3, help="repeats (default 3)")
    parser.add_argument("--hz", type=check.real(0.1, 10000.0), default=100.0, help="messages per second (default 100)")
    parser.add_argument("--kill-after", type=check.real(0.1, 3600.0), default=3.0,
                        help="seconds of stream before SIGKILL")
    parser.add_argument("--max-chunk-duration", type=check.real(0.01, 3600.0), default=1.0,
                        help="the recorder's parameter")


def _child(args):
    return subprocess.Popen([sys.executable, "-m", "xdrr_ros.cli", *args], env=child_env(), text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def _one_run(node, topic, folder, args):
    """One recorder on a topic of its own (a killed recorder stays matched until its lease ends)."""
    from geometry_msgs.msg import PoseArray

    from .qos import result_qos

    pub = node.create_publisher(PoseArray, topic, result_qos())
    rec = _child(["record", "--output", folder, "--topics", topic,
                  "--max-chunk-duration", str(args.max_chunk_duration)])
    deadline = time.monotonic() + 30.0
    while not pub.get_subscription_count() and time.monotonic() < deadline:
        time.sleep(0.05)
    start, sent = time.monotonic(), 0
    while time.monotonic() - start < args.kill_after:
        msg = PoseArray()
        msg.header.stamp.sec = sent
        pub.publish(msg)
        sent += 1
        time.sleep(max(0.0, start + sent / args.hz - time.monotonic()))
    rec.send_signal(signal.SIGKILL)
    killed_ns = time.time_ns()
    rec.communicate(timeout=20)
    out = subprocess.run([sys.executable, "-m", "xdrr_ros.cli", "bag", "recover", folder], capture_output=True,
                         text=True, env=child_env(), timeout=60).stdout
    recovered = int(re.search(r"recovered (\d+) messages", out).group(1))
    newest = max((m.log_time for _, m in IntactReader(bag_file(default_output(folder))).messages()), default=0)
    return {"sent": sent, "recovered": recovered, "lost": sent - recovered, "lost_s": (sent - recovered) / args.hz,
            "newest_recovered_age_s": (killed_ns - newest) / 1e9 if newest else float("nan")}


def run(args):
    """``xdrr bench recorder-kill``."""
    import rclpy

    from . import discovery

    discovery.init()
    node = rclpy.create_node("recorder_kill_bench")
    runs = []
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for i in range(args.runs):
                r = _one_run(node, f"/bench/kill{i}", f"{tmp}/run{i}", args)
                runs.append(r)
                print(f"run {i}: sent {r['sent']} before SIGKILL, recovered {r['recovered']}, lost {r['lost']} "
                      f"({r['lost_s']:.2f} s of stream); the newest recovered message was received "
                      f"{r['newest_recovered_age_s']:.2f} s before the kill", flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    keys = ("sent", "recovered", "lost", "lost_s", "newest_recovered_age_s")
    med = {k: float(np.median([r[k] for r in runs])) for k in keys}
    print(f"median over {len(runs)} runs at {args.hz:g} Hz, max_chunk_duration {args.max_chunk_duration:g} s: "
          f"lost {med['lost']:.0f} of {med['sent']:.0f} ({med['lost_s']:.2f} s of stream), newest recovered message "
          f"received {med['newest_recovered_age_s']:.2f} s before the kill")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"runs": runs, "median": med, "hz": args.hz,
                       "max_chunk_duration": args.max_chunk_duration}, f, indent=1)
    return 0
