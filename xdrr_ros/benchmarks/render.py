# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr bench render``: milliseconds per mesh DRR (paper Eq. 2) with and without the NCC metric, and an
optional comparison with DiffDRR on a CT crop of the same vertebra.

Rows: backend (cpu, gl) x resolution (128, 256) x triangles per layer (~10k, ~35k; a real vertebra, DiffDRR's
bundled CT L1 label through ``anatomy.mesh_extraction`` when available) x batch (1, 10, 20, 40 poses) x both
views, each with and without NCC against a fixed target. ``ms_per_drr`` = wall time / (batch * views),
``cpu_ms_per_drr`` = process CPU time (all threads) / (batch * views), less sensitive to other load. Timings on
a shared CPU are noisy: compare rows of one run.
"""
from __future__ import annotations

import json
import os
import platform
import sys
import time

import numpy as np

from .. import cli_args as check


def add_arguments(parser):
    parser.add_argument("--json", type=check.output_file, metavar="OUT", help="write the results as JSON to OUT")
    parser.add_argument("--sizes", type=check.int_list(16, 4096), default="128,256",
                        help="square resolutions (default 128,256)")
    parser.add_argument("--triangles", type=check.int_list(100, 10_000_000), default="10000,35000",
                        help="triangles per layer (default 10000,35000)")
    parser.add_argument("--batches", type=check.int_list(1, 1000), default="1,10,20,40",
                        help="poses per render call (default 1,10,20,40)")
    parser.add_argument("--seconds", type=check.real(0.01, 3600.0), default=1.0,
                        help="time budget per row (default 1.0 s)")
    parser.add_argument("--lp-threads", type=check.integer(0, 256), default=None,
                        help="set LP_NUM_THREADS (llvmpipe rasteriser threads) before the GL context starts")
    parser.add_argument("--backends", type=check.choice_list(("cpu", "gl")), default="cpu,gl",
                        help="renderer backends to time (default cpu,gl)")
    parser.add_argument("--threads", type=check.integer(1, 256), default=None,
                        help="cpu backend threads (default: CPUs)")
    parser.add_argument("--no-diffdrr", action="store_true", help="skip the DiffDRR comparison")
    parser.add_argument("--diffdrr-renderer", default="siddon", choices=("siddon", "trilinear"))


def _ints(text):
    return [int(x) for x in str(text).split(",") if x.strip()]


def _time_call(fn, seconds, min_reps=3):
    """(wall s, process CPU s (all threads)) per call; CPU time is less sensitive to other load."""
    fn()                                                         # warm-up (pools, JIT variants)
    reps, t0, c0 = 0, time.perf_counter(), time.process_time()
    while True:
        fn()
        reps += 1
        elapsed = time.perf_counter() - t0
        if reps >= min_reps and elapsed >= seconds:
            return elapsed / reps, (time.process_time() - c0) / reps


def _random_poses(rng, n):
    from ..geometry.pose import pose_vector_to_matrix

    return pose_vector_to_matrix(np.c_[rng.normal(0, 2.0, (n, 3)), rng.normal(0, 4.0, (n, 3))])


def bench_mesh(sizes, triangles, batches, seconds, backends=("cpu", "gl"), threads=None, log=print):
    from ..drr.renderer import MeshDRRRenderer
    from ..drr.synthetic import ap_lat_views, vertebra_mesh
    from ..similarity import make_metric

    rows, meshes = [], {}
    rng = np.random.default_rng(0)
    for tri in triangles:
        meshes[tri] = vertebra_mesh(tri)
    for backend, size in [(b, s) for b in backends for s in sizes]:
        r = MeshDRRRenderer(ap_lat_views(size), backend=backend, threads=threads)
        for tri, (mesh, source) in meshes.items():
            name = f"v{tri}"
            r.add_object(name, mesh)
            target = r.render(name, np.eye(4)[None])[0]
            metric = make_metric("NCC", target)
            for batch in batches:
                poses = _random_poses(rng, batch)
                n_img = batch * len(r.views)
                for with_metric in (False, True):
                    if with_metric:
                        def fn():
                            return metric.score(r.render(name, poses))
                    else:
                        def fn():
                            return r.render(name, poses)
                    dt, cpu = _time_call(fn, seconds)
                    row = dict(backend=backend, resolution=size, triangles_per_layer=int(mesh.faces.shape[0]),
                               batch=batch,
                               views=len(r.views), metric_included=with_metric,
                               ms_per_drr=round(1e3 * dt / n_img, 4),
                               cpu_ms_per_drr=round(1e3 * cpu / n_img, 4), mesh=source)
                    rows.append(row)
                    log(f"  {backend:3s} {size}x{size} {row['triangles_per_layer']:6d} tri/layer batch {batch:3d} "
                        f"{'NCC ' if with_metric else '    '} {row['ms_per_drr']:.3f} ms/DRR "
                        f"(CPU {row['cpu_ms_per_drr']:.3f} ms)")
            r.remove_object(name)
        r.release()
    return rows


def bench_diffdrr(size, renderer="siddon", label_id=31, field_mm=80.0, sid_mm=1000.0, sdd_mm=1300.0):
    """ms per DRR of DiffDRR on a crop of its bundled CT around one vertebra (same detector size), or a dict
    with the reason it could not run."""
    try:
        import importlib.resources

        import nibabel
        import torch
        from diffdrr.data import read
        from diffdrr.drr import DRR
        from torchio import ScalarImage
    except Exception as exc:  # noqa: BLE001 - optional extra
        return {"error": f"diffdrr not importable: {exc.__class__.__name__}: {exc}"}
    root = importlib.resources.files("diffdrr") / "data"
    ct = nibabel.load(str(root / "cxr.nii.gz"))
    mask = np.asarray(nibabel.load(str(root / "mask.nii.gz")).dataobj) == label_id
    idx = np.argwhere(mask)
    zooms = np.asarray(ct.header.get_zooms()[:3], dtype=float)
    pad = np.ceil(10.0 / zooms).astype(int)                       # 10 mm margin
    lo = np.maximum(idx.min(0) - pad, 0)
    hi = np.minimum(idx.max(0) + pad + 1, mask.shape)
    vol = np.asarray(ct.dataobj[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]], dtype=np.float32)
    affine = ct.affine.copy()
    affine[:3, 3] = ct.affine[:3, :3] @ lo + ct.affine[:3, 3]
    subject = read(ScalarImage(tensor=torch.from_numpy(vol)[None], affine=affine), orientation="AP")
    delx = field_mm / size * sdd_mm / sid_mm
    torch.set_grad_enabled(False)
    drr = DRR(subject, sdd=sdd_mm, height=size, delx=delx, renderer=renderer)
    rot = torch.zeros(1, 3)
    trans = torch.tensor([[0.0, sid_mm, 0.0]])
    t0 = time.perf_counter()
    img = drr(rot, trans, parameterization="euler_angles", convention="ZXY")
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    img = drr(rot, trans, parameterization="euler_angles", convention="ZXY")
    second = time.perf_counter() - t0
    import diffdrr

    return {"ms_per_drr": round(1e3 * second, 1), "first_call_ms": round(1e3 * first, 1),
            "renderer": renderer, "resolution": size, "ct_crop_shape": list(vol.shape),
            "image_max": float(img.max()), "version": getattr(diffdrr, "__version__", None)}


def run(args):
    if args.lp_threads is not None:
        os.environ["LP_NUM_THREADS"] = str(args.lp_threads)
    from ..drr import cpu_raster
    from ..drr.gl_context import renderer_name

    sizes, triangles, batches = _ints(args.sizes), _ints(args.triangles), _ints(args.batches)
    log = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    load = os.getloadavg()
    log(f"GL renderer: {renderer_name()}; cpus {os.cpu_count()}; load average {load[0]:.2f}")
    backends = [b.strip() for b in args.backends.split(",") if b.strip()]
    rows = bench_mesh(sizes, triangles, batches, args.seconds, backends=backends, threads=args.threads, log=log)

    def best(size, metric=True, backend=None):
        cand = [r for r in rows if r["resolution"] == size and r["metric_included"] == metric
                and abs(r["triangles_per_layer"] - 10000) <= 2000 and backend in (None, r["backend"])]
        return min(cand, key=lambda r: r["ms_per_drr"]) if cand else None

    top = best(256) or best(max(sizes))
    per_backend = {b: (lambda t: None if t is None else round(1e3 / t["ms_per_drr"], 1))(best(256, backend=b))
                   for b in backends}
    result = {
        "configs": rows,
        "drr_per_second": None if top is None else round(1e3 / top["ms_per_drr"], 1),
        "drr_per_second_config": top,
        "drr_per_second_by_backend": per_backend,
        "gl_renderer": renderer_name(),
        "cpu_raster_extension": cpu_raster.extension_path(),
        "machine": {"cpu_count": os.cpu_count(), "affinity": len(os.sched_getaffinity(0)),
                    "platform": platform.platform(), "processor": platform.processor(),
                    "load_average_at_start": [round(x, 2) for x in load],
                    "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS"),
                    "note": "shared machine: other processes were running; compare rows of one run"},
        "diffdrr": None,
        "diffdrr_ratio": None,
    }
    if not args.no_diffdrr and top is not None:
        log(f"DiffDRR ({args.diffdrr_renderer}) at {top['resolution']}^2 ...")
        d = bench_diffdrr(top["resolution"], renderer=args.diffdrr_renderer)
        result["diffdrr"] = d
        if "ms_per_drr" in d:
            result["diffdrr_ratio"] = round(d["ms_per_drr"] / top["ms_per_drr"], 1)
        log(f"  {d}")
    log(f"drr_per_second (256^2, ~10k tri/layer, best batch, NCC included): {result['drr_per_second']}; "
        f"DiffDRR ratio: {result['diffdrr_ratio']}")
    text = json.dumps(result, indent=2)
    if args.json:
        with open(args.json, "w") as fh:
            fh.write(text + "\n")
    else:
        print(text)
    return 0
