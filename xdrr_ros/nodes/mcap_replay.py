# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``mcap_replay``: republishes a recorded MCAP bag with its recorded QoS and original timing.

The file is checked first (:mod:`.mcap_intact`: every chunk's CRC and decompression, front to back). A
truncated, unfinalised (recorder killed) or damaged file is replayed up to its first bad record, in file
order, with an ERROR naming the byte offset where reading stops (logged at the start and with the final
count); a file with no readable channel (not an MCAP, damaged from the start) is a :class:`BagError`
(``xdrr replay`` prints it and exits 1, no traceback).

One publisher per channel, with the first offered QoS profile stored in the channel metadata (RELIABLE /
TRANSIENT_LOCAL kept: latched topics such as the initial models stay latched); the recorded serialized
bytes are published as they are. A channel whose type is not installed, or was recorded with another
definition of it (type hash, else schema; :func:`.mcap_bag.definition_mismatch`), is not replayed: an ERROR
names the topic and why (``skipped``), the other topics play; a bag with no replayable topic is a
:class:`BagError`. Messages go out in ``log_time`` order, paced by a steady clock:
bag time ``t`` is published at ``(t - start - start_offset) / rate`` after the start (``rate`` 2 = twice as
fast); ``loop`` starts again at the end. ``/clock`` (``rosgraph_msgs/Clock``) carries the bag time, at every
message and every ``clock_period`` seconds, for ``use_sim_time`` consumers. Publishing runs in its own
thread, so the node stays responsive; ``wait_for_subscribers`` (up to that many seconds, until every topic
has a subscriber: processes started elsewhere take seconds to discover the replay) and then ``delay`` pass
before the first message.

    mcap_replay --ros-args -p bag:=bags/phantom_seed7 -p rate:=1.0
    xdrr replay bags/phantom_seed7 --rate 2 --loop
"""
from __future__ import annotations

import contextlib
import sys
import threading
import time

import yaml
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from .. import cli_args as check
from . import discovery
from .mcap_bag import bag_file, definition_mismatch, qos_from_dicts
from .mcap_intact import BagError, IntactReader
from .mcap_recorder import message_class
from .node_base import declare, run_node


def _channel_qos(channel):
    text = channel.metadata.get("offered_qos_profiles", "")
    qos = qos_from_dicts(yaml.safe_load(text) if text else None)
    return qos or QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)


SENT_KEPT = 1000   # publication times kept (for latencies measured in-process, e.g. xdrr session)


class McapReplay(Node):
    """Publishes a bag's messages with their recorded QoS and timing, and /clock."""

    def __init__(self, node_name: str = "mcap_replay", **kwargs):
        super().__init__(node_name, **kwargs)
        declare(self, "bag", "", "bag folder or .mcap file to replay")
        declare(self, "rate", 1.0, "playback speed factor", 0.01, 1000.0)
        declare(self, "loop", False, "start again at the end")
        declare(self, "start_offset", 0.0, "skip this many seconds of the bag", 0.0, 1e9)
        declare(self, "delay", 1.0, "seconds to wait before the first message (subscribers to match)", 0.0, 60.0)
        declare(self, "wait_for_subscribers", 0.0, "before the delay, wait up to this many seconds until every "
                "replayed topic has a subscriber (0 = do not wait)", 0.0, 600.0)
        declare(self, "clock", True, "publish the bag time on /clock")
        declare(self, "clock_period", 0.05, "seconds between /clock messages", 0.001, 10.0)
        declare(self, "topics", [""], "topics to replay (empty = all)")
        self.path = bag_file(self.get_parameter("bag").value)
        self._check_file()
        self.published = 0
        self.sent_at = {}   # (topic, log time ns) -> steady time of its publication, the latest SENT_KEPT
        self.finished = threading.Event()
        self._stop = threading.Event()
        self._bag_time = None
        self._pubs = {}
        self.skipped = {}   # topic -> why it is not replayed (type not installed, or another definition)
        self._clock_pub = self.create_publisher(Clock, "/clock", 10) if self.get_parameter("clock").value else None
        if self._clock_pub is not None:
            self.create_timer(float(self.get_parameter("clock_period").value), self._publish_clock)
        self._create_publishers()
        self._thread = threading.Thread(target=self._play, name="mcap_replay", daemon=True)
        self._thread.start()

    def _check_file(self):
        """Read the file once: its channels and where (if anywhere) it stops being readable (``damage``)."""
        scan = IntactReader(self.path)
        count = scan.read_all()
        self.damage, self._channels, self._schemas = scan.stop, scan.channels, scan.schemas
        if not scan.channels:
            raise BagError(f"{self.path}: no readable channel ({scan.stop})")
        if self.damage is not None:
            self.get_logger().error(f"{self.path} is {self.damage}; replaying the {count} messages before it "
                                    f"(file order)")

    def _create_publishers(self):
        only = {t for t in self.get_parameter("topics").value if t}
        for ch in self._channels.values():
            if only and ch.topic not in only:
                continue
            schema = self._schemas[ch.schema_id]
            reason = definition_mismatch(schema.name, schema.data, ch.metadata)
            try:
                cls = message_class(schema.name) if reason is None else None
            except (ImportError, AttributeError, ValueError) as e:
                reason = f"type {schema.name} has no Python class here ({e})"
            if reason is not None:
                self.skipped[ch.topic] = reason
                self.get_logger().error(f"not replaying {ch.topic}: {reason}")
                continue
            self._pubs[ch.id] = self.create_publisher(cls, ch.topic, _channel_qos(ch))
        if not self._pubs:
            raise BagError(f"{self.path}: no topic can be replayed here ({len(self.skipped)} skipped: "
                           f"{'; '.join(f'{t}: {r}' for t, r in self.skipped.items())})")
        skipped = f", {len(self.skipped)} skipped" if self.skipped else ""
        self.get_logger().info(f"replaying {self.path}: {len(self._pubs)} topics{skipped}")

    def _messages(self):
        """(channel, message) in log-time order from a sound file (its CRCs checked by :meth:`_check_file`),
        else the intact part in file order."""
        from mcap.reader import make_reader

        if self.damage is not None:
            yield from IntactReader(self.path).messages()
            return
        with open(self.path, "rb") as f:
            for _, channel, message in make_reader(f).iter_messages(log_time_order=True):
                yield channel, message

    def _publish_clock(self):
        if self._bag_time is not None and self._clock_pub is not None:
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(int(self._bag_time), 1_000_000_000)
            self._clock_pub.publish(msg)

    def _play(self):
        deadline = time.monotonic() + float(self.get_parameter("wait_for_subscribers").value)
        while time.monotonic() < deadline and not all(p.get_subscription_count() for p in self._pubs.values()):
            if self._stop.wait(0.05):
                return
        if self._stop.wait(float(self.get_parameter("delay").value)):
            return
        try:
            while not self._stop.is_set():
                self._play_once()
                if not self.get_parameter("loop").value:
                    break
        except Exception as e:  # noqa: BLE001 - the file changed or broke under the replay: stop, no crash
            self.get_logger().error(f"replay of {self.path} stopped: {type(e).__name__}: {e}")
        self._wait_for_acks(5.0)
        self.finished.set()
        stopped = "" if self.damage is None else f"; stopped where the file is {self.damage}"
        self.get_logger().info(f"replay finished: {self.published} messages published{stopped}")

    def _play_once(self):
        rate = float(self.get_parameter("rate").value)
        offset_ns = int(float(self.get_parameter("start_offset").value) * 1e9)
        start_wall, first = time.monotonic(), None
        with contextlib.closing(self._messages()) as messages:
            for channel, message in messages:
                if channel.id not in self._pubs:
                    continue
                first = message.log_time if first is None else first
                if message.log_time - first < offset_ns:
                    continue
                due = start_wall + (message.log_time - first - offset_ns) / 1e9 / rate
                if self._stop.wait(max(0.0, due - time.monotonic())):
                    return
                self._bag_time = message.log_time
                self._publish_clock()
                self._pubs[channel.id].publish(message.data)
                self.published += 1
                self.sent_at[(channel.topic, message.log_time)] = time.monotonic()
                if len(self.sent_at) > SENT_KEPT:
                    del self.sent_at[next(iter(self.sent_at))]

    def _wait_for_acks(self, seconds):
        """Let reliable subscribers acknowledge everything (a large image is many fragments) before the
        replay reports it is finished and a caller exits."""
        from rclpy.duration import Duration

        deadline = time.monotonic() + seconds
        for pub in self._pubs.values():
            left = deadline - time.monotonic()
            if left <= 0 or self._stop.is_set():
                break
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))

    def close(self):
        """Stop the publishing thread."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)


def add_arguments(parser):
    """``xdrr replay`` arguments."""
    parser.add_argument("bag", type=check.input_path(), help="bag folder or .mcap file")
    parser.add_argument("--rate", type=check.real(0.01, 1000.0), default=1.0, help="playback speed factor")
    parser.add_argument("--loop", action="store_true", help="start again at the end")
    parser.add_argument("--start-offset", type=check.real(0.0, 1e9), default=0.0, help="skip this many seconds")
    parser.add_argument("--no-clock", action="store_true", help="do not publish /clock")
    parser.add_argument("--delay", type=check.real(0.0, 3600.0), default=1.0,
                        help="seconds to wait before the first message")
    parser.add_argument("--wait-for-subscribers", type=check.real(0.0, 3600.0), default=10.0,
                        help="first wait up to this many seconds until every topic has a subscriber (other "
                             "processes take a few seconds to discover the replay; 0 = do not wait)")


def _replay_node(args):
    from rclpy.parameter import Parameter

    return McapReplay(parameter_overrides=[
        Parameter("bag", value=str(args.bag)), Parameter("rate", value=float(args.rate)),
        Parameter("loop", value=bool(args.loop)), Parameter("start_offset", value=float(args.start_offset)),
        Parameter("clock", value=not args.no_clock), Parameter("delay", value=float(args.delay)),
        Parameter("wait_for_subscribers", value=float(args.wait_for_subscribers))])


def run(args):
    """``xdrr replay``: the replay until it ends (or SIGINT / SIGTERM when looping); 1 when the bag cannot be
    read at all."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    discovery.init()
    try:
        node = _replay_node(args)
    except (BagError, OSError) as e:
        print(f"xdrr replay: error: {e}", file=sys.stderr)
        rclpy.try_shutdown()
        return 1
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok() and not node.finished.is_set():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main(args=None):
    """Console script ``mcap_replay`` (runs until SIGINT / SIGTERM; 1 when the bag cannot be read at all)."""
    try:
        return run_node(McapReplay, args, threads=2)
    except (BagError, OSError) as e:
        print(f"mcap_replay: error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
