# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr bench translator``: median milliseconds per vertebra of ``Translator.translate`` (crop, input
normalisation, the prior channels of prior-guided weights, network) for the 14 vertebrae of the real CT in one
view, one vertebra per call (batch 1) and all of them in one call (batched), with the shipped weights' input
high-pass and, as the baseline in the same process, without it (the same network; only the input filter
differs; the rows alternate pass by pass), and the input normalisation alone. Timings on a shared CPU are
noisy: compare rows of one run."""
from __future__ import annotations

import json
import os
import platform
import statistics
import time

import numpy as np

from .. import cli_args as check
from . import median_seconds


def add_arguments(parser):
    parser.add_argument("--json", type=check.output_file, metavar="OUT", help="write the results as JSON to OUT")
    parser.add_argument("--view", choices=["pa", "lat"], default="pa", help="which view's translator (default pa)")
    parser.add_argument("--repeats", type=check.integer(1, 1000), default=20,
                        help="passes over the vertebrae per row, the rows alternating (default 20)")
    parser.add_argument("--threads", type=check.integer(0, 256), default=0, help="torch threads (default: all cores)")


def _pass_ms(translate, image, calls):
    """Wall time per vertebra (ms) of one pass of ``translate`` over ``calls`` (a list of label lists)."""
    t0 = time.perf_counter()
    for labels in calls:
        translate(image, labels)
    return 1000.0 * (time.perf_counter() - t0) / sum(len(c) for c in calls)


def _normalisation_ms(patch, sigma, calls=500, repeats=5):
    """Median ms of one :func:`~xdrr_ros.translation.appearance.normalise_patch` call with high-pass ``sigma``."""
    from ..translation.appearance import normalise_patch

    def one_batch():
        for _ in range(calls):
            normalise_patch(patch, highpass_sigma_px=sigma)

    return 1000.0 * median_seconds(one_batch, repeats)[0] / calls


def run(args):
    from ..phantom.geometry import biplanar_views
    from ..phantom.models import ct_vertebra_models
    from ..translation.translator import Translator

    translator = Translator(views=(args.view,), threads=args.threads or None)
    view = biplanar_views()[args.view]
    models = ct_vertebra_models()
    image = np.random.default_rng(0).uniform(0.0, 1.0, (view.height, view.width)).astype(np.float32)
    sigma = translator.highpass_px[args.view]

    def translate(img, labels):        # every model is there: a prior-guided translator sees the neighbours
        return translator.translate(img, args.view, view, models, labels=labels)

    translate(image, list(models))                                     # warm-up (allocations, thread pool)
    settings = {"weights_highpass": sigma, "no_highpass": 0.0}
    calls = {"batch1": [[lv] for lv in models], "batched": [list(models)]}
    times = {(name, mode): [] for name in settings for mode in calls}
    for _ in range(args.repeats):                  # the settings alternate, so drift in the machine hits both
        for name, s in settings.items():
            translator.highpass_px[args.view] = s
            for mode, c in calls.items():
                times[name, mode].append(_pass_ms(translate, image, c))
    rows = {}
    for name, s in settings.items():
        rows[name] = {"highpass_px": s, **{f"ms_{mode}": statistics.median(times[name, mode]) for mode in calls},
                      **{f"all_{mode}": times[name, mode] for mode in calls}}
        print(f"{name} (sigma {s:g} px): {rows[name]['ms_batch1']:.2f} ms per vertebra at batch 1, "
              f"{rows[name]['ms_batched']:.2f} ms batched ({len(models)} vertebrae)", flush=True)
    translator.highpass_px[args.view] = sigma
    ratio = rows["weights_highpass"]["ms_batch1"] / rows["no_highpass"]["ms_batch1"]
    print(f"high-pass / none at batch 1: {ratio:.3f}", flush=True)
    patch = image[:translator.size, :translator.size]
    for name, s in settings.items():
        rows[name]["ms_normalisation"] = _normalisation_ms(patch, s)
        print(f"{name}: input normalisation alone {rows[name]['ms_normalisation']:.3f} ms per patch", flush=True)
    result = {"benchmark": "translator", "view": args.view, "host": platform.node(), "cpus": os.cpu_count(),
              "threads": args.threads, "vertebrae": len(models), "rows": rows, "ratio_batch1": ratio}
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(result, f, indent=1)
    return 0
