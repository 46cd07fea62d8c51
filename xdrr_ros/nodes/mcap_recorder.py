# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``mcap_recorder``: records topics into a rosbag2-compatible MCAP bag folder (:mod:`.mcap_bag`).

Discovers topics every ``discovery_period`` seconds (all but ``exclude``, or only ``topics`` when given) and
subscribes to each with its type's serialized (raw) messages and a QoS that matches every publisher
(RELIABLE / TRANSIENT_LOCAL only when all publishers offer it, as rosbag2 does); the publishers' offered QoS
profiles are stored with the channel. Each message is written as it arrives (log time = receive time on the
node's clock). On SIGINT / SIGTERM it stops discovering, takes what its subscriptions already hold (up to
1 s), and finalises the bag (summary with Statistics, ``metadata.yaml``), so every message received before
the signal is in the file; the last line printed says how many.

Chunks are written when they exceed ``chunk_size`` bytes and every ``max_chunk_duration`` seconds (the file
flushed): a recorder killed with SIGKILL loses at most the last ``max_chunk_duration`` seconds (default 1 s);
``xdrr bag recover`` makes a finalised bag of the rest. A bag that cannot be created or written (unwritable
folder, full disk) is an ERROR (log + ``/diagnostics``); the node keeps running and records nothing more.

    mcap_recorder --ros-args -p output:=runs/session1
    xdrr record --output runs/session1 [--topics /xdrr/vertebra_poses /tf] [--max-chunk-duration 1.0]
"""
from __future__ import annotations

import datetime
import importlib
import pathlib
import sys
import threading
import time

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .. import cli_args as check
from . import diagnostics as diag
from . import discovery
from .mcap_bag import BagWriter
from .node_base import declare

DEFAULT_EXCLUDE = ["/rosout", "/parameter_events"]


def message_class(type_name: str):
    """'pkg/msg/Type' -> the generated Python class."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def subscription_qos(offered) -> QoSProfile:
    """A QoS compatible with every offered profile (reliable / transient local only when all offer it)."""
    reliable = bool(offered) and all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    latched = bool(offered) and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def default_output() -> str:
    """runs/<UTC timestamp>/bag."""
    return f"runs/{datetime.datetime.now(datetime.timezone.utc).strftime('%Y%m%dT%H%M%SZ')}/bag"


class McapRecorder(Node):
    """Subscribes to the discovered topics and writes every message to the bag.

    A bag that cannot be created or written (unwritable folder, full disk) is an ERROR log and an ERROR on
    ``/diagnostics``, never an exception out of the executor: the node stays up, records nothing more, and
    ``failed`` holds the reason (the complete chunks already written are readable with ``xdrr bag recover``)."""

    def __init__(self, node_name: str = "mcap_recorder", **kwargs):
        super().__init__(node_name, **kwargs)
        declare(self, "output", "", "bag folder to create ('' = runs/<UTC timestamp>/bag)")
        declare(self, "topics", [""], "topics to record (empty = every discovered topic but exclude)")
        declare(self, "exclude", DEFAULT_EXCLUDE, "topics never recorded")
        declare(self, "discovery_period", 0.5, "seconds between topic discoveries", 0.05, 60.0)
        declare(self, "compression", "zstd", "MCAP chunk compression", choices=("zstd", "lz4", "none"))
        declare(self, "chunk_size", 1 << 20, "bytes after which a chunk is written", 1024, 1 << 30)
        declare(self, "max_chunk_duration", 1.0, "seconds after which the open chunk is written and the file "
                "flushed: at most this much of the recording is lost if the process is killed", 0.01, 3600.0)
        self.diagnostics = diag.DiagnosticsPublisher(self)
        self.path = pathlib.Path(self.get_parameter("output").value or default_output())
        self.failed = None  # why recording stopped (the bag could not be created or written)
        self.bag = None
        self._lock = threading.Lock()  # a write in an executor thread vs flush / close()
        try:
            self.bag = BagWriter(self.path, self.get_parameter("compression").value,
                                 int(self.get_parameter("chunk_size").value))
            self.path = self.bag.path
        except OSError as e:
            self._fail(f"cannot create the bag {self.path}: {e}")
        self._subs = {}
        self._only = {t for t in self.get_parameter("topics").value if t}
        self._exclude = set(self.get_parameter("exclude").value)
        self._timer = self.create_timer(float(self.get_parameter("discovery_period").value), self.discover)
        self.create_timer(float(self.get_parameter("max_chunk_duration").value), self.flush)
        if self.bag is not None:
            self.get_logger().info(f"recording to {self.bag.path}")
            self.diagnostics.set(diag.OK, f"recording to {self.bag.path}")
            self.discover()

    @property
    def message_count(self) -> int:
        """Messages written to the bag so far."""
        return 0 if self.bag is None else self.bag.message_count

    def discover(self):
        """Subscribe to topics not yet recorded."""
        if self.failed:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._exclude or (self._only and topic not in self._only):
                continue
            type_name = types[0]
            offered = [i.qos_profile for i in self.get_publishers_info_by_topic(topic)]
            if not offered:
                continue  # subscribers only: nothing to record yet
            try:
                cls = message_class(type_name)
                with self._lock:
                    self.bag.add_topic(topic, type_name, offered)
            except (ImportError, AttributeError, OSError, ValueError, StopIteration) as e:
                self.get_logger().error(f"cannot record {topic} ({type_name}): {e}")
                self._exclude.add(topic)
                continue
            self._subs[topic] = self.create_subscription(
                cls, topic, lambda data, t=topic: self._on_message(t, data), subscription_qos(offered), raw=True)
            self.get_logger().info(f"recording {topic} [{type_name}]")

    def stop_discovery(self):
        """No new topics from now on (the drain at shutdown)."""
        self._timer.cancel()

    def _on_message(self, topic, data):
        with self._lock:
            if self.failed or self.bag.closed:
                return
            try:
                self.bag.write(topic, data, self.get_clock().now().nanoseconds)
            except OSError as e:
                self._write_failed(e)

    def flush(self):
        """Write the open chunk to the file (every ``max_chunk_duration`` seconds)."""
        with self._lock:
            if self.failed or self.bag is None or self.bag.closed:
                return
            try:
                self.bag.flush()
            except OSError as e:
                self._write_failed(e)

    def _write_failed(self, error):
        """(lock held) Stop recording after a write error; the file is left unfinalised."""
        self.bag.abandon()
        self._fail(f"writing {self.bag.path} failed after {self.bag.message_count} messages ({error}); recording "
                   f"stopped, the node keeps running; `xdrr bag recover {self.bag.folder}` reads the complete "
                   f"chunks")

    def _fail(self, reason):
        self.failed = reason
        self.get_logger().error(reason)
        self.diagnostics.set(diag.ERROR, reason, {"output": self.path})

    def close(self):
        """Finalise the bag (idempotent) and print the count."""
        with self._lock:
            if self.bag is None or self.bag.closed:
                return
            try:
                self.bag.close()
            except OSError as e:
                self._write_failed(e)
                return
        counts = ", ".join(f"{k}: {t['count']}" for k, t in self.bag.topics.items())
        print(f"mcap_recorder: recorded {self.bag.message_count} messages to {self.bag.path} ({counts})",
              flush=True)


def add_arguments(parser):
    """``xdrr record`` arguments."""
    parser.add_argument("--output", type=check.output_dir, default="",
                        help="bag folder (default runs/<UTC timestamp>/bag)")
    parser.add_argument("--topics", nargs="*", default=[], help="topics to record (default all)")
    parser.add_argument("--compression", default="zstd", choices=("zstd", "lz4", "none"))
    parser.add_argument("--chunk-size", type=check.integer(1024, 1 << 30), default=1 << 20,
                        help="bytes after which a chunk is written")
    parser.add_argument("--max-chunk-duration", type=check.real(0.01, 3600.0), default=1.0,
                        help="seconds after which the open chunk is written: at most this much is lost on SIGKILL")


def run(args):
    """``xdrr record``: the recorder until SIGINT / SIGTERM."""
    ros_args = ["xdrr", "--ros-args", "-p", f"output:={args.output}", "-p", f"compression:={args.compression}",
                "-p", f"chunk_size:={args.chunk_size}", "-p", f"max_chunk_duration:={float(args.max_chunk_duration)}"]
    if args.topics:
        ros_args += ["-p", f"topics:=[{','.join(args.topics)}]"]
    return record_until_signal(ros_args)


def record_until_signal(args=None, drain_s: float = 1.0):
    """Spin the recorder until SIGINT / SIGTERM, then take what the subscriptions already hold (up to
    ``drain_s`` seconds, until idle), finalise the bag and shut down: every message the recorder's readers
    received before the signal is in the file. Returns 0, or 1 when recording failed (the reason printed)."""
    import signal

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    stop = threading.Event()
    discovery.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    node = None
    try:
        node = McapRecorder()
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        while not stop.is_set():
            ex.spin_once(timeout_sec=0.1)
        node.stop_discovery()
        before, deadline = -1, time.monotonic() + drain_s
        while node.message_count != before and time.monotonic() < deadline:
            before = node.message_count
            for _ in range(100):
                ex.spin_once(timeout_sec=0.01)
        ex.shutdown()
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        for s, h in previous.items():
            signal.signal(s, h)
        rclpy.try_shutdown()
    if node is not None and node.failed:
        print(f"mcap_recorder: error: {node.failed}", file=sys.stderr, flush=True)
        return 1
    return 0


def main(args=None):
    """Console script ``mcap_recorder``."""
    return record_until_signal(args)


if __name__ == "__main__":
    sys.exit(main())
