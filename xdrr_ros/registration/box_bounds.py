# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""pycma's box-bound transformation applied to a whole population at once.

pycma keeps a solution inside ``[lower, upper]`` by mapping its internal (unbounded) sample through
``cma.transformations.BoxConstraintsLinQuadTransformation``: the identity well inside the box, quadratic in
a margin at each bound, periodic beyond. pycma does that one solution at a time in ``ask`` (about 60 us per
solution, measured 2026-12-22: 8 % of a pipeline's registration time). :class:`BoxBounds` does the same
mapping with array operations over a population (N, D), in the same arithmetic order, so that the optimiser
can give pycma no bounds and map its samples itself. pycma also caps a bounded coordinate's CMA standard
deviation at a third of its range (its ``maxstd_boundrange``); :attr:`BoxBounds.max_std` is that cap, to be
passed as ``maxstd``. Then the run is pycma's bounded run, bit for bit (``test/test_box_bounds.py``).
"""
from __future__ import annotations

import numpy as np


class BoxBounds:
    """The linear-quadratic periodic map of unbounded samples (N, D) into ``[lower, upper]`` (D,)."""

    def __init__(self, lower, upper):
        from cma.transformations import BoxConstraintsLinQuadTransformation, linquad_margin_width

        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        if self.lower.shape != self.upper.shape or not np.all(self.lower < self.upper):
            raise ValueError(f"bounds need lower < upper, got {self.lower} and {self.upper}")
        half = (self.upper - self.lower) / 2
        # quadratic margin widths of each side, as pycma chooses them (finite bounds only)
        self.margin_lower = np.array([min(h, linquad_margin_width(b)) for h, b in zip(half, self.lower)])
        self.margin_upper = np.array([min(h, linquad_margin_width(b)) for h, b in zip(half, self.upper)])
        self._pycma = BoxConstraintsLinQuadTransformation([[lo, up] for lo, up in zip(self.lower, self.upper)])
        #: pycma's cap on the CMA standard deviations of bounded coordinates (``maxstd`` = range x 1/3)
        self.max_std = (self.upper - self.lower) * (1 / 3)

    def inverse(self, x):
        """An unbounded sample (D,) that maps to ``x`` (D,) inside the box (pycma's own inverse: the start of a
        run)."""
        return np.asarray(self._pycma.inverse(np.array(x, dtype=float)), dtype=float)

    def __call__(self, samples):
        """(N, D) samples -> (N, D) points inside the box."""
        lb, ub, al, au = self.lower, self.upper, self.margin_lower, self.margin_upper
        y = np.array(samples, dtype=float)
        width = ub - lb
        period, start = 2 * (width + al + au), lb - 2 * al - width / 2.0
        far = (y < start) | (y > ub + 2 * au + width / 2.0)
        y = np.where(far, y - period * ((y - start) // period), y)    # shifted by whole periods
        y = np.where(y > ub + au, y - 2 * (y - ub - au), y)            # mirrored at the upper margin's end
        y = np.where(y < lb - al, y + 2 * (lb - al - y), y)            # mirrored at the lower margin's end
        y = np.where(y < lb + al, lb + (y - (lb - al)) ** 2 / 4 / al, y)
        return np.where(y > ub - au, ub - (y - (ub + au)) ** 2 / 4 / au, y)
