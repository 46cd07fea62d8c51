# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr bench hostile``: peak resident memory while translator_node and spine_model_node reject each
hostile input of :mod:`.hostile_inputs` (the 400 MB and, with ``--gigabyte``, 1 GiB images, the
10-million-triangle mesh, ...), fed to the node's callback in-process. Per case: whether it was rejected
with the expected reason, the peak resident memory of the rejection above the resident size before it
(VmHWM, :mod:`xdrr_ros.benchmarks.peak_memory`), the same for building the message, and the seconds."""
from __future__ import annotations

import json
import time

import numpy as np

from .. import cli_args as check
from . import discovery

MIB = 1 << 20


def add_arguments(parser):
    """``xdrr bench hostile`` arguments."""
    parser.add_argument("--json", type=check.output_file, metavar="OUT", help="write the results as JSON to OUT")
    parser.add_argument("--gigabyte", action="store_true", help="add a 32768^2 mono8 image (1 GiB of data)")
    parser.add_argument("--mesh-faces", type=check.integer(1, 50_000_000), default=10_000_000,
                        help="triangles of the hostile mesh (default 10 million)")


def _good_models():
    from ..anatomy.vertebra import TwoLayerMesh, VertebraModel
    from .conversions import make_header, vertebrae_to_array_msg

    v = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 10.0]])
    mesh = TwoLayerMesh(v, v * 0.9, np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], np.int32))
    lm = np.array([[-5.0, 5.0, 0.0], [-5.0, -5.0, 0.0], [0.0, 0.0, 5.0], [0.0, 0.0, -5.0]])
    models = []
    for k, label in enumerate(("T8", "T9", "T10")):
        pose = np.eye(4)
        pose[:3, 3] = [0.0, 0.0, 300.0 - 30.0 * k]
        models.append(VertebraModel(label, mesh, lm, pose))
    return vertebrae_to_array_msg(models, make_header("xray_world"), include_mesh=True)


def _good_camera_info():
    from ..geometry.projection import ProjectionModel
    from .conversions import projection_to_camera_info

    k = np.array([[2500.0, 0.0, 511.5], [0.0, 2500.0, 511.5], [0.0, 0.0, 1.0]])
    rt = np.hstack([np.eye(3), [[0.0], [0.0], [1000.0]]])
    return projection_to_camera_info(ProjectionModel(k @ rt, 1024, 1024))


def _nodes():
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from .spine_model_node import SpineModelNode
    from .translator_node import TranslatorNode

    ctx = Context()
    discovery.init(context=ctx)
    translator = TranslatorNode(context=ctx, parameter_overrides=[Parameter("mesh_source", value="message")])
    spine = SpineModelNode(context=ctx, parameter_overrides=[Parameter("autostart", value=False)])
    return ctx, translator, spine


def _row(node, feed, case, good):
    from ..benchmarks.peak_memory import peak_increase

    msg, build = peak_increase(lambda: case.build(good))
    before = node.rejected
    t0 = time.perf_counter()
    _, peak = peak_increase(lambda: feed(msg))
    seconds = time.perf_counter() - t0
    status = node.diagnostics.stage_status("input")
    ok = node.rejected == before + 1 and status is not None and case.expect in status.message
    return {"input": case.name, "rejected": bool(ok), "reason": status.message if status else "",
            "build_peak_mib": build / MIB, "reject_peak_mib": peak / MIB, "reject_s": seconds}


def run(args):
    """Run every case; print one line each and the process's peak."""
    from ..benchmarks.peak_memory import can_reset_peak
    from . import hostile_inputs as hi

    if not can_reset_peak():
        raise check.UsageError("the peak resident size cannot be reset here (/proc/self/clear_refs)")
    ctx, translator, spine = _nodes()
    feeds = {"xray/pa/image": lambda m: translator._on_xray(("pa", "image"), m),
             "xray/pa/camera_info": lambda m: translator._on_xray(("pa", "camera_info"), m),
             "xdrr/initial_models": translator._on_models, "xdrr/body_centres": spine._on_centres}
    good = {"xray/pa/camera_info": _good_camera_info(), "xdrr/initial_models": _good_models()}
    cases = (hi.image_cases("xray/pa/image", args.gigabyte) + hi.camera_info_cases("xray/pa/camera_info")
             + hi.model_cases("xdrr/initial_models", args.mesh_faces) + hi.centre_cases("xdrr/body_centres"))
    rows = []
    try:
        for case in cases:
            node = spine if case.topic == "xdrr/body_centres" else translator
            rows.append(_row(node, feeds[case.topic], case, good.get(case.topic)))
            r = rows[-1]
            print(f"{r['input']:<48} {'rejected' if r['rejected'] else 'NOT REJECTED':<12} build peak "
                  f"{r['build_peak_mib']:8.1f} MiB, reject peak {r['reject_peak_mib']:6.2f} MiB, "
                  f"{1000 * r['reject_s']:8.2f} ms", flush=True)
    finally:
        translator.destroy_node()
        spine.destroy_node()
        ctx.try_shutdown()
    doc = {"benchmark": "hostile", "rows": rows}
    print(f"largest message built: {max(r['build_peak_mib'] for r in rows):.0f} MiB peak; worst rejection: "
          f"{max(r['reject_peak_mib'] for r in rows):.2f} MiB peak")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(doc, f, indent=2)
    return 0 if all(r["rejected"] for r in rows) else 1
