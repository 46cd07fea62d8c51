# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr bench phantom``: median seconds for one biplanar X-ray simulation (PA + LAT) of the real CT at
1024^2, for the vertebra model extraction cold (landmarks + marching cubes/smoothing/decimation + two-layer
mesh, no cache) and cached (disk cache, in-process memo cleared), and once for a deformed variant's volume
warp. Timings on a shared CPU are noisy: compare rows of one run."""
from __future__ import annotations

import json
import os
import platform
import time

from .. import cli_args as check
from . import median_seconds


def add_arguments(parser):
    parser.add_argument("--json", type=check.output_file, metavar="OUT", help="write the results as JSON to OUT")
    parser.add_argument("--size", type=check.integer(64, 4096), default=1024,
                        help="detector pixels per side (default 1024)")
    parser.add_argument("--repeats", type=check.integer(1, 1000), default=3, help="repetitions per row (default 3)")
    parser.add_argument("--level", type=check.level, default="L1", help="vertebra for the mesh rows (default L1)")
    parser.add_argument("--no-variant", action="store_true", help="skip the variant warp row")


def run(args):
    from ..phantom import models as models_mod
    from ..phantom.ct import load_ct
    from ..phantom.geometry import CArmGeometry, biplanar_views
    from ..phantom.variants import make_variant
    from ..phantom.xray import hu_to_mu, simulate_biplanar

    rows = {}
    t0 = time.perf_counter()
    ct = load_ct()
    rows["ct_load_s"] = time.perf_counter() - t0
    models_mod.ct_vertebra_models()  # make sure the cache is warm for the views
    views = biplanar_views(geometry=CArmGeometry().scaled(args.size))
    mu = hu_to_mu(ct.hu)
    med, all_t = median_seconds(lambda: simulate_biplanar(mu, ct.affine, views, photons=1e5,
                                                          scatter_fraction=0.05), args.repeats)
    rows["biplanar_simulation_s"] = {"median": med, "all": all_t, "size": args.size}
    print(f"biplanar simulation {args.size}^2 (PA + LAT, noise + scatter): median {med:.2f} s", flush=True)
    med, all_t = median_seconds(lambda: models_mod.build_vertebra_model(args.level, ct), args.repeats)
    rows["mesh_extraction_cold_s"] = {"median": med, "all": all_t, "level": args.level}
    print(f"vertebra model {args.level} cold (landmarks + surface + two-layer): median {med:.2f} s", flush=True)

    def cached():
        models_mod._cached.cache_clear()
        models_mod.ct_vertebra_model(args.level)

    med, all_t = median_seconds(cached, max(args.repeats, 5))
    rows["mesh_extraction_cached_s"] = {"median": med, "all": all_t, "level": args.level}
    print(f"vertebra model {args.level} from the disk cache: median {med * 1000:.1f} ms", flush=True)
    if not args.no_variant:
        t0 = time.perf_counter()
        make_variant(seed=0, cobb_deg=40.0)
        rows["variant_cobb40_s"] = time.perf_counter() - t0
        print(f"variant (Cobb 40, volume warp): {rows['variant_cobb40_s']:.1f} s", flush=True)
    result = {"benchmark": "phantom", "host": platform.node(), "cpus": os.cpu_count(), "rows": rows}
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(result, f, indent=1)
    return 0
