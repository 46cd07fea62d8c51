# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr bench load``: sustained load, X-ray pairs faster than registration, through the nodes as processes.

``translator_node`` and ``registration_node`` (and with ``--spine`` ``spine_model_node``) run as child
processes (:mod:`~xdrr_ros.nodes.node_processes`); this process publishes the initial models and X-ray
pairs (the first pair of ``--bag``, default ``bags/phantom_seed7``, as 1024x1024 32FC1 images, each pair
restamped with the time it is sent) at ``--rate`` Hz for ``--seconds`` s, then waits until both nodes are
idle. It prints and writes (``--json``): pairs sent / translated / registered, the drops by stage and by
reason (the nodes' own ``load`` counters from ``/diagnostics``, checked against what was sent), the
latency from a pair's stamp (= its publication) to its patches, registrations and spine (median, p95,
max), each node's RSS (start = before the first pair, peak = the kernel's high-water mark, end = after the
drain), the most ever queued at every bounded queue, and how long ``publish`` took (a RELIABLE KEEP_LAST
writer does not block).

Why processes: as deployed, each node has its own interpreter (GIL), executor and DDS participant, so the
X-ray histories, acknowledgements and overruns are the real inter-process ones; the 5 Hz publisher is not
slowed by the nodes' Python work; and RSS is per node.
"""
from __future__ import annotations

import copy
import json
import pathlib
import tempfile
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image
from xdrr_msgs.msg import DrrPatchArray, SpineReconstruction, VertebraModelArray, VertebraRegistrationArray

from .. import cli_args as check
from . import discovery
from .conversions import make_header, stamp_to_seconds
from .qos import diagnostics_qos, latched_qos, result_qos, xray_qos

NODES = ("translator_node", "registration_node")


def _weights_dir(text):
    return text and check.input_path("dir")(text)


def _logs_dir(text):
    return text and check.output_dir(text)


def add_arguments(parser):
    """``xdrr bench load`` arguments."""
    parser.add_argument("--bag", type=check.input_path("dir"), default="bags/phantom_seed7",
                        help="where the X-ray pair and models come from")
    parser.add_argument("--rate", type=check.real(0.01, 1000.0), default=5.0, help="X-ray pairs per second (default 5)")
    parser.add_argument("--seconds", type=check.real(0.1, 86400.0), default=60.0,
                        help="how long pairs are sent (default 60)")
    parser.add_argument("--json", type=check.output_file, metavar="OUT", help="write the results as JSON to OUT")
    parser.add_argument("--spine", action="store_true", help="run spine_model_node too")
    parser.add_argument("--weights-dir", type=_weights_dir, default="", help="translator weights ('' = shipped)")
    parser.add_argument("--max-evaluations", type=check.integer(0, 1000000), default=0,
                        help="registration_node max_evaluations (0 = the core's default)")
    parser.add_argument("--drain", type=check.real(0.0, 86400.0), default=300.0,
                        help="max seconds to wait for the nodes to finish")
    parser.add_argument("--logs", type=_logs_dir, default="",
                        help="folder for the nodes' logs (default: a temporary one)")


def bag_pair(bag):
    """(initial models message, {(view, kind): message}) from the bag's first X-ray pair (read no further);
    images as 32FC1 (:func:`~.inputs.xray_image`: what the translator makes of them anyway)."""
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message

    from .conversions import array_to_image_msg
    from .inputs import xray_image
    from .mcap_bag import bag_file
    from .mcap_recorder import message_class
    from .translator_node import INPUT_TOPICS

    models, pair = None, {}
    with open(bag_file(bag), "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            parts = channel.topic.strip("/").split("/")
            if channel.topic.endswith("initial_models") and models is None:
                models = deserialize_message(message.data, message_class(schema.name))
            elif parts[0] == "xray" and (parts[1], parts[2]) not in pair:
                pair[(parts[1], parts[2])] = deserialize_message(message.data, message_class(schema.name))
            if models is not None and set(INPUT_TOPICS) <= set(pair):
                break
    for view in ("pa", "lat"):
        pair[(view, "image")] = array_to_image_msg(xray_image(pair[(view, "image")], INPUT_TOPICS[(view, "image")]))
    return models, pair


def _process_tree(pid):
    """``pid`` and every process below it (a registration node's worker processes), from /proc/*/stat."""
    parents = {}
    for stat in pathlib.Path("/proc").glob("[0-9]*/stat"):
        try:
            parents[int(stat.parent.name)] = int(stat.read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
    tree, frontier = {pid}, [pid]
    while frontier:
        below = frontier.pop()
        children = [c for c, parent in parents.items() if parent == below]
        tree.update(children)
        frontier += children
    return tree


def _one_rss_kb(pid, field):
    try:
        for line in pathlib.Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])
    except (OSError, ValueError):
        pass
    return None


def _rss_kb(pid, field):
    """``field`` (VmRSS, VmHWM) in kB summed over ``pid`` and the processes below it (None when gone)."""
    values = [v for v in (_one_rss_kb(p, field) for p in _process_tree(pid)) if v is not None]
    return sum(values) if values else None


class RssSampler:
    """Each node's VmRSS at start / every sample / end and its VmHWM (the kernel's peak), in MB, summed over
    the node's process and its worker processes (shared pages count in each: an upper bound; the peaks of
    the processes are added whenever they came)."""

    def __init__(self, procs):
        self.procs = procs
        self.start = {n: _rss_kb(p.pid, "VmRSS") for n, p in procs.items()}
        self.sampled_peak = dict(self.start)

    def sample(self):
        """Take one sample of every process."""
        for n, p in self.procs.items():
            kb = _rss_kb(p.pid, "VmRSS")
            if kb is not None:
                self.sampled_peak[n] = max(self.sampled_peak.get(n) or 0, kb)

    def result(self):
        """{node: {start_mb, peak_mb, end_mb}} (peak = VmHWM, the true peak)."""
        out = {}
        for n, p in self.procs.items():
            end, hwm = _rss_kb(p.pid, "VmRSS"), _rss_kb(p.pid, "VmHWM")
            out[n] = {k: None if v is None else round(v / 1024.0, 1) for k, v in (
                ("start_mb", self.start[n]), ("peak_mb", max(hwm or 0, self.sampled_peak[n] or 0)),
                ("end_mb", end))}
        return out


class LoadSource(Node):
    """Publishes the models and the X-ray pairs; notes when each pair's patches, registrations and spine
    arrive, and keeps the latest status of every ``/diagnostics`` stage."""

    def __init__(self, models, pair, spine: bool):
        super().__init__("load_bench")
        self._pair = pair
        self._pubs = {k: self.create_publisher(Image if k[1] == "image" else CameraInfo, f"xray/{k[0]}/{k[1]}",
                                               xray_qos()) for k in pair}
        self._models_pub = self.create_publisher(VertebraModelArray, "xdrr/initial_models", latched_qos())
        self._models_pub.publish(models)
        self.sent = {}                     # stamp -> steady time it was published
        self.arrivals = {"patches": {}, "registrations": {}, "spine": {}}
        self.statuses = {}                 # diagnostics status name -> (message, {key: value})
        topics = {"patches": (DrrPatchArray, "xdrr/drr_patches"),
                  "registrations": (VertebraRegistrationArray, "xdrr/registrations")}
        if spine:
            topics["spine"] = (SpineReconstruction, "xdrr/spine")
        for what, (kind, topic) in topics.items():
            self.create_subscription(kind, topic, lambda m, w=what: self._arrived(w, m), result_qos())
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, diagnostics_qos())

    def send(self) -> float:
        """Publish one pair stamped now; returns how long the four publish calls took (s)."""
        header = make_header("xray_world", self.get_clock().now().to_msg())
        self.sent[round(stamp_to_seconds(header.stamp), 6)] = t0 = time.monotonic()
        for key, msg in self._pair.items():
            msg.header = header
            self._pubs[key].publish(msg)
        return time.monotonic() - t0

    def _arrived(self, what, msg):
        self.arrivals[what].setdefault(round(stamp_to_seconds(msg.header.stamp), 6), time.monotonic())

    def _on_diag(self, msg):
        for s in msg.status:
            self.statuses[s.name] = (s.message, {kv.key: kv.value for kv in s.values})

    def load(self, node) -> dict:
        """The node's latest published ``load`` counters ({} before one), integers where they are."""
        values = self.statuses.get(f"{node}: load", ("", {}))[1]
        return {k: int(v) if v.isdigit() else v for k, v in values.items()}

    def ready(self, nodes) -> bool:
        """Every node reports its load and has taken the initial models."""
        return all(self.load(n) and "initial models" in self.statuses.get(f"{n}: input", ("",))[0] for n in nodes)

    def latencies(self) -> dict:
        """{what: [seconds from a pair's publication to its arrival]} for patches, registrations, spine."""
        return {what: [t - self.sent[st] for st, t in sorted(got.items()) if st in self.sent]
                for what, got in self.arrivals.items()}


def _start(args, logs):
    from .node_processes import start_node

    translator = ["mesh_source:=phantom_ct"] + ([f"weights_dir:={args.weights_dir}"] if args.weights_dir else [])
    registration = ["mesh_source:=phantom_ct"] + ([f"max_evaluations:={args.max_evaluations}"]
                                                  if args.max_evaluations else [])
    specs = {"translator_node": translator, "registration_node": registration}
    if args.spine:
        specs["spine_model_node"] = []
    return {n: start_node(n, params, logs / f"{n}.log") for n, params in specs.items()}


def _spin_until(ex, predicate, timeout, sampler=None):
    deadline, next_sample = time.monotonic() + timeout, 0.0
    while time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
        if sampler is not None and time.monotonic() >= next_sample:
            sampler.sample()
            next_sample = time.monotonic() + 0.5
        if predicate():
            return True
    return False


def _wait_ready(source, ex, procs, logs):
    def alive():
        return all(p.poll() is None for p in procs.values())

    if not _spin_until(ex, lambda: source.ready(NODES) or not alive(), 180.0) or not alive():
        raise SystemExit(f"the nodes did not get ready (or one exited); see their logs in {logs}")


def _send(source, ex, rate, seconds, sampler):
    """Publish ``rate * seconds`` pairs on a steady schedule; returns the publish durations (s)."""
    durations, t0 = [], time.monotonic()
    for i in range(int(round(rate * seconds))):
        durations.append(source.send())
        _spin_until(ex, lambda: time.monotonic() >= t0 + (i + 1) / rate, seconds + 5.0, sampler)
    return durations


def _drained(source):
    t, r = source.load("translator_node"), source.load("registration_node")
    return bool(t and r) and t["in_flight"] == 0 == r["in_flight"] and r["pairs_seen"] == t["pairs_done"] and \
        t["pairs_seen"] == len(source.sent)


def _stats(values):
    v = np.asarray(values, float)
    if not v.size:
        return {"n": 0, "median_s": None, "p95_s": None, "max_s": None}
    return {"n": int(v.size), "median_s": round(float(np.median(v)), 3),
            "p95_s": round(float(np.percentile(v, 95)), 3), "max_s": round(float(v.max()), 3)}


def _queues(t, r):
    """The most ever queued at each bounded queue, with its bound."""
    out = {f"sync {k}": {"max": t[f"{k}_max_queued"], "bound": t["sync_queue_bound"]}
           for k in ("pa_image", "pa_camera_info", "lat_image", "lat_camera_info")}
    out["translator waiting sets"] = {"max": t["sets_max_waiting"], "bound": t["sets_waiting_bound"]}
    out["registration waiting arrays"] = {"max": r["frames_max_waiting"], "bound": r["frames_waiting_bound"]}
    return out


def _result(args, source, durations, rss, wall):
    t, r = source.load("translator_node"), source.load("registration_node")
    lat = source.latencies()
    sent = len(source.sent)
    stages = {"translation": {k[len("dropped_"):]: v for k, v in t.items() if k.startswith("dropped_")},
              "registration": {k[len("dropped_"):]: v for k, v in r.items() if k.startswith("dropped_")}}
    return {"rate_hz": args.rate, "seconds": args.seconds, "spine": bool(args.spine), "pairs_sent": sent,
            "pairs_translated": t["pairs_done"], "pairs_registered": r["pairs_done"],
            "spines": len(source.arrivals["spine"]), "dropped": stages,
            "accounting_exact": sent == t["pairs_seen"] == t["pairs_done"] + t["dropped_pairs"] and
            t["pairs_done"] == r["pairs_seen"] == r["pairs_done"] + r["dropped_pairs"],
            "dds_lost_by_input": {k[:-len("_dds_lost")]: v for k, v in t.items() if k.endswith("_dds_lost")},
            "latency": {k: _stats(v) for k, v in lat.items()}, "rss": rss, "max_queued": _queues(t, r),
            "publish_ms": {"median": round(1000 * float(np.median(durations)), 2),
                           "max": round(1000 * float(np.max(durations)), 2)},
            "wall_s": round(wall, 1), "load_translator": t, "load_registration": r}


def _print(res):
    d = res["dropped"]
    print(f"{res['pairs_sent']} pairs sent at {res['rate_hz']} Hz for {res['seconds']} s: "
          f"{res['pairs_translated']} translated, {res['pairs_registered']} registered"
          + (f", {res['spines']} spines" if res["spine"] else ""))
    for stage, reasons in d.items():
        print(f"  dropped at {stage}: {reasons.pop('pairs')} ("
              + ", ".join(f"{k} {v}" for k, v in reasons.items()) + ")")
    print(f"  accounting exact (sent = translated + dropped; translated = registered + dropped): "
          f"{res['accounting_exact']}; DDS-level losses per X-ray input: {res['dds_lost_by_input']}")
    for what, s in res["latency"].items():
        if s["n"]:
            print(f"  latency stamp -> {what}: median {s['median_s']:.2f} s, p95 {s['p95_s']:.2f} s, "
                  f"max {s['max_s']:.2f} s over {s['n']} pairs")
    for node, m in res["rss"].items():
        print(f"  RSS {node}: start {m['start_mb']} MB, peak {m['peak_mb']} MB, end {m['end_mb']} MB")
    print("  most queued / bound: " + ", ".join(f"{k} {v['max']}/{v['bound']}" for k, v in res["max_queued"].items()))
    print(f"  publish() of a pair's four messages: median {res['publish_ms']['median']} ms, "
          f"max {res['publish_ms']['max']} ms; wall {res['wall_s']} s")


def run(args):
    """``xdrr bench load``."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from .node_processes import stop_nodes

    logs = pathlib.Path(args.logs or tempfile.mkdtemp(prefix="xdrr_bench_load_"))
    logs.mkdir(parents=True, exist_ok=True)
    models, pair = bag_pair(args.bag)
    t_start = time.monotonic()
    procs = _start(args, logs)
    discovery.init()
    try:
        source = LoadSource(models, pair, args.spine)
        ex = SingleThreadedExecutor()
        ex.add_node(source)
        _wait_ready(source, ex, procs, logs)
        sampler = RssSampler(procs)
        durations = _send(source, ex, args.rate, args.seconds, sampler)
        if not _spin_until(ex, lambda: _drained(source), args.drain, sampler):
            print(f"warning: the nodes were not idle {args.drain} s after the last pair")
        if args.spine:  # the spine of every registration (regularisation trails it by seconds)
            _spin_until(ex, lambda: len(source.arrivals["spine"]) >= len(source.arrivals["registrations"]), 60.0,
                        sampler)
        res = _result(args, source, durations, sampler.result(), time.monotonic() - t_start)
        res["logs"] = str(logs)
    finally:
        stop_nodes(list(procs.values()))
        rclpy.try_shutdown()
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(res, indent=1))
    _print(copy.deepcopy(res))
    return 0 if res["accounting_exact"] else 1
