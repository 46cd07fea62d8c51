# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr session``: the main job through the ROS nodes, composed in ONE process (one executor).

Replays a recorded session (default ``bags/phantom_seed7``) with ``mcap_replay`` into ``translator_node``,
``registration_node`` and ``spine_model_node`` (no ``/clock`` unless ``--clock``), records every topic (inputs
and results) with ``mcap_recorder`` to ``<out>/bag`` (default ``runs/<UTC timestamp>/``), and, from what a
:class:`SessionMonitor` heard, prints for each X-ray pair a per-vertebra table (landmark RMS against the
recorded ground truth of that exposure, status, confidence, seconds), the latency from the replay's
publication of a pair to its registrations' arrival with the core stage
times and the nodes' overhead, and writes the initial / fitted silhouettes on both views (``overlay_*.png``)
and ``summary.json``. The registration is the pipeline's (``mode: nonrigid``: the levels' mean shapes with
their shape modes, as ``xdrr evaluate pipeline``). ``--processes`` runs the two nodes as separate processes
instead (the spine node stays in-process); its clinical measures, landmark RMS (the regularised vertebrae) and
latency are printed too.
"""
from __future__ import annotations

import datetime
import json
import pathlib
import time

import numpy as np

from .. import cli_args as check
from ..registration.optimiser import XRAY_WEIGHT
from . import discovery


def add_arguments(parser):
    """``xdrr session`` arguments."""
    parser.add_argument("--bag", type=check.input_path(), default="bags/phantom_seed7",
                        help="recorded session to replay")
    parser.add_argument("--out", type=check.output_dir, default="", help="output folder (default runs/<UTC timestamp>)")
    parser.add_argument("--weights-dir", type=check.input_path("dir"), default="",
                        help="translator weights ('' = shipped)")
    parser.add_argument("--rate", type=check.real(0.01, 100.0), default=1.0, help="replay speed factor")
    parser.add_argument("--timeout", type=check.real(1.0, 86400.0), default=300.0,
                        help="give up after this many seconds")
    parser.add_argument("--processes", action="store_true",
                        help="run translator_node and registration_node as separate processes")
    # off by default, as `ros2 bag play` without --clock: the nodes go by the messages' stamps, and the replay's
    # 20 Hz /clock kept this process at 16 % of a core between pairs against 5 % without it (2026-12-22)
    parser.add_argument("--xray-weight", type=check.real(0.0, 100.0), default=XRAY_WEIGHT,
                        help="the X-ray patch as the registration's second target, with this weight (translator "
                             "publish_xray_patch, registration xray_weight; default %(default)s; 0: off)")
    parser.add_argument("--clock", action="store_true",
                        help="publish the bag time on /clock while replaying (for use_sim_time consumers)")


def _pairs_in(bag):
    import yaml

    from .mcap_bag import bag_file

    meta = pathlib.Path(bag_file(bag)).parent / "metadata.yaml"
    info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
    return next(t["message_count"] for t in info["topics_with_message_count"]
                if t["topic_metadata"]["name"].endswith("pa/image"))


def _make_nodes(args, out):
    from rclpy.parameter import Parameter

    from .mcap_recorder import McapRecorder
    from .mcap_replay import McapReplay
    from .registration_node import RegistrationNode
    from .session_monitor import SessionMonitor
    from .spine_model_node import SpineModelNode
    from .translator_node import TranslatorNode

    mesh = Parameter("mesh_source", value="phantom_ct")
    nodes = {"recorder": McapRecorder(parameter_overrides=[Parameter("output", value=str(out / "bag")),
                                                           Parameter("discovery_period", value=0.2)]),
             "monitor": SessionMonitor()}
    if not args.processes:
        nodes["translator"] = TranslatorNode(parameter_overrides=[
            mesh, Parameter("weights_dir", value=args.weights_dir),
            Parameter("publish_xray_patch", value=args.xray_weight > 0)])
        nodes["registration"] = RegistrationNode(parameter_overrides=[
            mesh, Parameter("mode", value="nonrigid"), Parameter("xray_weight", value=float(args.xray_weight))])
    if args.processes:  # the replay starts once both child nodes are configured (their publishers exist)
        _wait_for_publishers(nodes["monitor"], ("/xdrr/drr_patches", "/xdrr/registrations"), args.timeout)
    nodes["spine"] = SpineModelNode()
    nodes["replay"] = McapReplay(parameter_overrides=[Parameter("bag", value=str(args.bag)),
                                                      Parameter("rate", value=float(args.rate)),
                                                      Parameter("delay", value=5.0 if args.processes else 2.0),
                                                      Parameter("clock", value=bool(args.clock))])
    return nodes


def _wait_for_publishers(node, topics, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not all(node.count_publishers(t) for t in topics):
        time.sleep(0.1)


def _start_processes(args, out):
    """translator_node and registration_node as child processes of this interpreter (logs in ``out``)."""
    from .node_processes import start_node

    translator = [f"weights_dir:={args.weights_dir}"] if args.weights_dir else []
    translator.append(f"publish_xray_patch:={'true' if args.xray_weight > 0 else 'false'}")
    return [start_node(module, ["mesh_source:=phantom_ct", *extra], out / f"{module}.log")
            for module, extra in (("translator_node", translator),
                                  ("registration_node", ["mode:=nonrigid", f"xray_weight:={float(args.xray_weight)}"]))]


def _spin(nodes, pairs, timeout):
    from rclpy.executors import MultiThreadedExecutor

    ex = MultiThreadedExecutor(num_threads=4)
    for n in nodes.values():
        ex.add_node(n)
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
            idle = nodes["registration"].idle() if "registration" in nodes else True
            spines = len(nodes["monitor"].spines) >= pairs
            if nodes["replay"].finished.is_set() and idle and spines and len(nodes["monitor"].results) >= pairs:
                break
        end = time.monotonic() + 1.0           # let the last results reach the recorder
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
    finally:
        for key in ("replay", "registration", "recorder"):
            if key in nodes:
                nodes[key].close()
        ex.shutdown()


def _rows(msg, truth_mm):
    from ..evaluation.errors import landmark_rms
    from .conversions import landmarks_mm

    rows = []
    for r in msg.registrations:
        truth = truth_mm.get(r.label)
        rows.append({"level": r.label, "status": ["OK", "LOW_CONFIDENCE", "FAILED", "SKIPPED"][r.status],
                     "confidence": r.confidence, "seconds": r.duration, "evaluations": r.evaluations,
                     "initial_rms_mm": None if truth is None else landmark_rms(landmarks_mm(r.initial), truth),
                     "fitted_rms_mm": None if truth is None else landmark_rms(landmarks_mm(r.fitted), truth)})
    return rows


def _spine_landmark_rms(spine, truth_mm):
    """Landmark RMS (mm) of the spine's vertebrae against ``truth_mm`` {label: (4, 3) mm}; None without truth."""
    from ..evaluation.errors import landmark_rms
    from .conversions import landmarks_mm

    known = [v for v in spine.vertebrae if v.label in truth_mm]
    if not known:
        return None
    return landmark_rms(np.concatenate([landmarks_mm(v) for v in known]),
                        np.concatenate([truth_mm[v.label] for v in known]))


def _print_table(stamp, rows):
    print(f"X-ray pair stamped {stamp:.3f} s:")
    print(f"{'level':>5} {'status':<15} {'conf':>6} {'RMS initial':>11} {'-> fitted':>9} {'s':>6}")
    for r in rows:
        ini = "   n/a" if r["initial_rms_mm"] is None else f"{r['initial_rms_mm']:8.2f} mm"
        fit = "   n/a" if r["fitted_rms_mm"] is None else f"{r['fitted_rms_mm']:6.2f} mm"
        print(f"{r['level']:>5} {r['status']:<15} {r['confidence']:6.3f} {ini:>11} {fit:>9} {r['seconds']:6.2f}")
    known = [r["fitted_rms_mm"] for r in rows if r["fitted_rms_mm"] is not None]
    if known:
        print(f"      landmark RMS over {len(known)} vertebrae: {float(np.sqrt(np.mean(np.square(known)))):.2f} mm "
              f"(mean {np.mean(known):.2f} mm, max {np.max(known):.2f} mm)")


def _pictures(out, monitor, msg):
    import cv2

    from .conversions import camera_info_to_projection, image_msg_to_array, msg_to_vertebra
    from .model_library import MeshLibrary
    from ..phantom.simulate_cli import overlay_picture

    lib = MeshLibrary("phantom_ct")
    full_views = {}
    for name in ("pa", "lat"):
        info = monitor.camera_infos.get(name)
        if info is None or name not in monitor.images:
            return []
        full_views[name] = camera_info_to_projection(info)
    images = {n: image_msg_to_array(monitor.images[n], dtype=np.float32) for n in full_views}
    images = {n: im / max(float(im.max()), 1e-6) for n, im in images.items()}
    written = []
    for which in ("initial", "fitted"):
        models = {r.label: msg_to_vertebra(getattr(r, which), mesh=lib.mesh(r.label)) for r in msg.registrations}
        path = out / f"overlay_{which}.png"
        cv2.imwrite(str(path), overlay_picture(images, full_views, models))
        written.append(path.name)
    return written


def run(args):
    """``xdrr session``."""
    import rclpy

    from .node_processes import stop_nodes

    out = pathlib.Path(args.out or f"runs/{datetime.datetime.now(datetime.timezone.utc):%Y%m%dT%H%M%SZ}")
    out.mkdir(parents=True, exist_ok=True)
    pairs = _pairs_in(args.bag)
    t0 = time.perf_counter()
    discovery.init()
    procs = _start_processes(args, out) if args.processes else []
    try:
        nodes = _make_nodes(args, out)
        _spin(nodes, pairs, args.timeout)
        stop_nodes(procs)
        monitor = nodes["monitor"]
        summary = _report(out, monitor, nodes["recorder"], nodes["replay"].sent_at, time.perf_counter() - t0)
        for n in nodes.values():
            n.destroy_node()
    finally:
        stop_nodes(procs)
        rclpy.try_shutdown()
    return 0 if summary["pairs_registered"] == pairs else 1


def _report(out, monitor, recorder, sent_at, wall_s):
    pairs = []
    for stamp, (_, msg) in sorted(monitor.results.items()):
        rows = _rows(msg, monitor.truth_landmarks_mm(stamp))
        _print_table(stamp, rows)
        pairs.append({"stamp": stamp, "rows": rows})
    lat = monitor.latencies(sent_at)
    for r in lat:
        print(f"pair {r['stamp']:.3f} s: latency {r['latency_s']:.2f} s from the X-ray pair's publication to the "
              f"registrations (translation {r['translation_s']:.2f} s + registration {r['registration_s']:.2f} s "
              f"core; node overhead and queueing {r['overhead_s']:.3f} s)"
              + (f"; {r['spine_latency_s']:.2f} s to the spine" if "spine_latency_s" in r else ""))
    spine_rms = {}
    for stamp, (_, spine) in sorted(monitor.spines.items()):
        cobb = ", ".join(f"{np.degrees(c.angle):.1f} deg {c.superior_end_vertebra}-{c.inferior_end_vertebra} "
                         f"({c.plane})" for c in spine.cobb_angles) or "none"
        spine_rms[stamp] = _spine_landmark_rms(spine, monitor.truth_landmarks_mm(stamp))
        rms = "" if spine_rms[stamp] is None else f"; landmark RMS {spine_rms[stamp]:.2f} mm (regularised)"
        print(f"spine {stamp:.3f} s: Cobb {cobb}; kyphosis T4-T12 {np.degrees(spine.kyphosis_t4_t12):.1f} deg{rms}")
    pictures = _pictures(out, monitor, monitor.results[max(monitor.results)][1]) if monitor.results else []
    spines = [{"stamp": st, "cobb_deg": [[float(np.degrees(c.angle)), c.superior_end_vertebra,
                                          c.inferior_end_vertebra, c.plane] for c in sp.cobb_angles],
               "kyphosis_t4_t12_deg": float(np.degrees(sp.kyphosis_t4_t12)),
               "lordosis_deg": float(np.degrees(sp.lordosis)), "landmark_rms_mm": spine_rms[st]}
              for st, (_, sp) in sorted(monitor.spines.items())]
    summary = {"pairs_registered": len(pairs), "pairs": pairs, "latency": lat, "spines": spines, "wall_s": wall_s,
               "recording": str(recorder.path), "recorded_messages": recorder.message_count,
               "recording_error": recorder.failed, "pictures": pictures}
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    if recorder.failed:
        print(f"recording failed: {recorder.failed}")
    print(f"recorded {recorder.message_count} messages to {recorder.path}; wrote {out}/summary.json "
          f"{' '.join(pictures)}; wall time {wall_s:.1f} s")
    return summary
