# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Error measures and seeded starts shared by the experiments, the benchmarks and the demo."""
from __future__ import annotations

import numpy as np

SUCCESS_MM = 2.0          # a registration with landmark RMS below this counts as a success


def landmark_rms(fitted_world, truth_world):
    """RMS 3D distance between landmark sets (4, 3)."""
    d = np.asarray(fitted_world, float) - np.asarray(truth_world, float)
    return float(np.sqrt((d ** 2).sum(-1).mean()))


def random_starts(n, seed, t_range=5.0, r_range=10.0):
    """Seeded displacements (n, 6): translations U[-t, t] mm, rotations U[-r, r] deg per axis."""
    rng = np.random.default_rng(seed)
    return np.c_[rng.uniform(-t_range, t_range, (n, 3)), rng.uniform(-r_range, r_range, (n, 3))]
