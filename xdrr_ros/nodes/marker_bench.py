# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr bench markers``: median seconds to build one frame's vertebra markers (14 CT levels, the nodes'
``marker_faces``) with each level's mesh decimated every frame (the spine node before 2026-12-22) and with
:class:`~xdrr_ros.nodes.result_conversions.MarkerMeshes` (decimated once), and their ratio, in one process."""
from __future__ import annotations

import json
import pathlib

from .. import cli_args as check
from ..benchmarks import median_seconds


def add_arguments(parser):
    parser.add_argument("--json", type=check.output_file, metavar="OUT", help="write the results as JSON to OUT")
    parser.add_argument("--faces", type=check.integer(1, 200000), default=1500,
                        help="faces per vertebra marker (default 1500, the nodes' marker_faces)")
    parser.add_argument("--repeats", type=check.integer(1, 1000), default=5, help="frames per row (default 5)")


def run(args):
    from ..anatomy.labels import level_index
    from ..phantom.models import ct_vertebra_models
    from ..registration.multires import decimate_two_layer
    from . import result_conversions as rc
    from .conversions import make_header

    models, header, cache = ct_vertebra_models(), make_header("xray_world"), rc.MarkerMeshes()

    def frame(mesh_of):
        """One frame's markers, each level's marker mesh from ``mesh_of(label, model)``."""
        markers = []
        for k, m in models.items():
            small = mesh_of(k, m)
            markers.append(rc.mesh_marker(k, level_index(k), m.pose, small.outer, small.faces, 0, header))
        return markers

    def decimated_per_frame():
        frame(lambda k, m: decimate_two_layer(m.mesh, args.faces)[0])

    def cached():
        frame(lambda k, m: cache.get(k, m.mesh, args.faces))

    cached()   # the first frame decimates (the spine node does it at configure)
    rows = {name: median_seconds(fn, args.repeats)[0] for name, fn in
            (("decimated_per_frame", decimated_per_frame), ("cached", cached))}
    ratio = rows["decimated_per_frame"] / rows["cached"]
    for name, s in rows.items():
        print(f"{name}: {s:.3f} s per frame of {len(models)} markers (median of {args.repeats})")
    print(f"decimated per frame / cached: {ratio:.2f}")
    if args.json:
        out = pathlib.Path(args.json)
        out.write_text(json.dumps({"faces": args.faces, "vertebrae": len(models), "repeats": args.repeats,
                                   "median_s": rows, "ratio": ratio}, indent=1))
    return 0
