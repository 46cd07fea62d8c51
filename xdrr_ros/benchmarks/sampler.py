# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""``xdrr bench sampler --json OUT``: the optimiser's own cost per CMA-ES population (ask, tell and the bounds;
the objective is trivial): ``registration.optimiser._cma_run`` (:class:`BoxBounds` mapping each population
at once) against the same run with pycma keeping the bounds itself (the baseline: one solution at a time),
in the same process.

Case: the pipeline's registration bounds and step sizes (rigid + scale, 7 parameters, and non-rigid with 10
shape modes, 17), population 10, a quadratic objective whose optimum lies beyond a bound
(so samples reach the margins), a fixed number of populations per run. Both ways must ask the same
populations; the benchmark says whether they did.
"""
from __future__ import annotations

import time
import warnings

import numpy as np

from .. import cli_args as check
from . import write_json
from ..registration.box_bounds import BoxBounds
from ..registration.optimiser import SearchSpace, _cma_options, _cma_run


def _bounds(mode, n_modes):
    """(lower, upper, initial CMA stds) of the pipeline's registration parameters in ``mode``."""
    from dataclasses import replace

    from ..evaluation.pipeline import pipeline_config

    search = SearchSpace.of(replace(pipeline_config(), mode=mode), n_modes)
    return search.lower, search.upper, search.stds


def _pycma_bounded_run(cost, x0, stds, lower, upper, tol, popsize, max_evals, seed):
    """The baseline: the optimiser's run with pycma holding the bounds itself (one solution at a time), as
    ``_cma_run`` did before :class:`BoxBounds`; the same options otherwise."""
    import cma

    opts = {**_cma_options(popsize, stds, BoxBounds(lower, upper), tol, max_evals, seed),
            "bounds": [list(lower), list(upper)]}
    es = cma.CMAEvolutionStrategy(list(x0), 1.0, opts)
    while not es.stop():
        xs = np.asarray(es.ask())
        es.tell(list(xs), list(-cost(xs)))


def _run(lower, upper, stds, populations, seed, sampler):
    """(seconds, populations asked (inside the box)) of one run of ``populations`` populations of 10:
    ``sampler`` 'box' is the optimiser's own ``_cma_run``, 'pycma' the baseline."""
    target = upper + 0.5 * (upper - lower) * np.linspace(-1.0, 1.0, len(lower))
    asked = []

    def cost(xs):
        asked.append(np.array(xs))
        return -np.sum((xs - target) ** 2, axis=1)

    run = _cma_run if sampler == "box" else _pycma_bounded_run
    t0 = time.perf_counter()
    run(cost, (lower + upper) / 2, stds, lower, upper, np.full(len(lower), 1e-12), 10, 10 * populations, seed)
    return time.perf_counter() - t0, asked


def add_arguments(parser):
    """Arguments of ``xdrr bench sampler``."""
    parser.add_argument("--json", type=check.output_file, metavar="OUT", help="write the results as JSON to OUT")
    parser.add_argument("--populations", type=check.integer(1, 100000), default=200,
                        help="populations per run (default 200)")
    parser.add_argument("--repeats", type=check.integer(1, 1000), default=5, help="runs per way (default 5)")
    parser.add_argument("--seed", type=check.integer(0, 2 ** 31 - 2), default=1)


def run(args):
    """Entry point of ``xdrr bench sampler``."""
    doc = {"benchmark": "sampler", "populations": args.populations, "repeats": args.repeats, "cases": {}}
    for name, mode, n_modes in (("rigid_scale", "scale", 10), ("nonrigid_10_modes", "nonrigid", 10)):
        lower, upper, stds = _bounds(mode, n_modes)
        times = {"pycma": [], "box": []}
        same = True
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", module=r"cma(\.|$)")
            for k in range(args.repeats):
                runs = {s: _run(lower, upper, stds, args.populations, args.seed + k, s) for s in times}
                for s, (sec, _) in runs.items():
                    times[s].append(sec / args.populations)
                (_, a), (_, b) = runs["pycma"], runs["box"]
                same &= len(a) == len(b) == args.populations and all(map(np.array_equal, a, b))
        med = {s: float(np.median(t)) for s, t in times.items()}
        doc["cases"][name] = {"parameters": len(lower), "median_ms_per_population_pycma_bounds": 1e3 * med["pycma"],
                              "median_ms_per_population_box_bounds": 1e3 * med["box"],
                              "ratio": med["pycma"] / med["box"], "same_populations": bool(same)}
        print(f"{name} ({len(lower)} parameters): pycma bounds {1e3 * med['pycma']:.3f} ms, BoxBounds "
              f"{1e3 * med['box']:.3f} ms per population ({med['pycma'] / med['box']:.2f} x); same populations: "
              f"{same}")
    if args.json:
        write_json(args.json, doc)
    return 0
