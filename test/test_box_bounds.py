# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The population-wide box-bound map equals pycma's per-solution one, bit for bit, and a bounded CMA-ES run
through it matches pycma running with the bounds itself."""
import numpy as np
import pytest

from xdrr_ros.registration.box_bounds import BoxBounds

LOWER = np.array([-7.0, -7.0, -7.0, -12.0, -12.0, -12.0, 0.9, -1.0, -1.0])
UPPER = np.array([7.0, 7.0, 7.0, 12.0, 12.0, 12.0, 1.1, 1.0, 1.0])


def test_box_bounds_equal_pycmas_transformation():
    """Samples inside, in the quadratic margins, just past the bounds and many periods away map exactly as
    pycma maps each alone; the results lie in the box; the inverse of a point inside maps back to it."""
    from cma.transformations import BoxConstraintsLinQuadTransformation

    pycma = BoxConstraintsLinQuadTransformation([[lo, up] for lo, up in zip(LOWER, UPPER)])
    rng = np.random.default_rng(5)
    width = UPPER - LOWER
    samples = np.concatenate([
        LOWER + width * rng.random((200, 9)),                                  # inside
        LOWER + width * rng.uniform(-0.1, 0.1, (100, 9)),                       # about the lower bound
        UPPER + width * rng.uniform(-0.1, 0.1, (100, 9)),                       # about the upper bound
        width * rng.normal(0.0, 20.0, (100, 9)),                                # periods away
    ])
    box = BoxBounds(LOWER, UPPER)
    got = box(samples)
    want = np.array([pycma(np.array(x)) for x in samples])
    np.testing.assert_array_equal(got, want)
    assert np.all((got >= LOWER) & (got <= UPPER))
    inside = LOWER + width * rng.random((20, 9))
    np.testing.assert_allclose(box(np.array([box.inverse(x) for x in inside])), inside, rtol=0, atol=1e-12)


def test_bounded_cma_run_is_pycmas_own_bounded_run():
    """CMA-ES on a function whose optimum lies outside the box, sampled unbounded and mapped by BoxBounds,
    takes pycma's own bounded run's steps exactly (same samples, same best point), from a start in a margin."""
    import cma

    target = np.array([9.0, -3.0, 0.5, 15.0, 0.0, -11.9, 1.2, 0.2, -0.99])

    def f(x):
        return np.sum((np.asarray(x) - target) ** 2, axis=-1)

    x0 = LOWER + 0.01 * (UPPER - LOWER)          # in the lower quadratic margin: the start's inverse matters
    # initial steps above a third of the range in the last three coordinates: pycma caps them when bounded
    opts = {"popsize": 8, "CMA_stds": list((UPPER - LOWER) / np.r_[6.0 * np.ones(6), 2.0, 2.0, 2.0]), "seed": 3,
            "verbose": -9, "verb_log": 0, "maxfevals": 400}
    box = BoxBounds(LOWER, UPPER)

    def run(es, to_box):
        """Every population asked (mapped into the box) and the best point; pycma draws from numpy's global
        generator, seeded when ``es`` is made, so the two runs go one after the other."""
        asked = []
        while not es.stop():
            samples = np.asarray(es.ask())
            asked.append(to_box(samples))
            es.tell(list(samples), list(f(asked[-1])))
        return asked, to_box(np.asarray(es.result.xbest)[None])[0], es.result.evaluations

    own = run(cma.CMAEvolutionStrategy(list(x0), 1.0, {**opts, "bounds": [list(LOWER), list(UPPER)]}),
              lambda x: x)
    ours = run(cma.CMAEvolutionStrategy(list(box.inverse(x0)), 1.0, {**opts, "maxstd": list(box.max_std)}), box)
    assert own[2] == ours[2] >= 400 and len(own[0]) == len(ours[0]) == own[2] // 8
    for a, b in zip(own[0], ours[0]):
        np.testing.assert_array_equal(b, a)
    np.testing.assert_array_equal(ours[1], own[1])
    assert np.all(own[1] >= LOWER) and np.all(own[1] <= UPPER)


def test_sampler_benchmark_times_two_runs_that_ask_the_same_populations(tmp_path):
    """``xdrr bench sampler`` times the optimiser's own run against pycma bounding it, and says the two asked
    the same populations (the comparison is of one computation)."""
    import json

    from xdrr_ros.cli import main

    out = tmp_path / "sampler.json"
    assert main(["bench", "sampler", "--populations", "4", "--repeats", "1", "--json", str(out)]) == 0
    cases = json.loads(out.read_text())["cases"]
    assert set(cases) == {"rigid_scale", "nonrigid_10_modes"}
    assert [c["parameters"] for c in cases.values()] == [7, 17]
    assert all(c["same_populations"] and c["ratio"] > 0 for c in cases.values())


def test_box_bounds_refuse_an_empty_box():
    with pytest.raises(ValueError, match="lower < upper"):
        BoxBounds([0.0, 1.0], [1.0, 1.0])
