# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Fast update of a reconstructed spine on a new biplanar pair (the patient or the C-arm moved a little):
every vertebra re-registered warm-started from the last result, rigidly, with a smaller search, then
regularised. The call a registration node makes when it holds a recent result.

    registrar = SpineRegistrar(update_config(cfg), warm_models(last, shape_models), workers)  # on a result
    models, results, reg, seconds = update_spine(stats, registrar, last, targets)              # per new pair
"""
from __future__ import annotations

import time
from dataclasses import replace

from ..anatomy.vertebra import VertebraModel
from .regularisation import regularise, result_weight

# rigid, +-(5 + 1) mm, +-(4 + 1) deg, smaller initial steps, no restart; population 8, coarse to fine: the
# coarse mesh on patches averaged 2 x 2 (stopped at 4 x the tolerances), then at full resolution (stopped at
# CMA SDs of 0.1 mm / 0.2 deg). Chosen on the oracle update of `xdrr evaluate update --seed 1` (fewer
# evaluations, the same landmarks) and test_update_spine_follows_a_small_motion (a single stage on averaged
# patches was faster but less precise on exact targets).
UPDATE_SEARCH = dict(mode="rigid", translation_range_mm=5.0, rotation_range_deg=4.0, margin_mm=1.0, margin_deg=1.0,
                     sigma_translation_mm=1.5, sigma_rotation_deg=1.5, restarts=0, popsize=8,
                     tol_translation_mm=0.1, tol_rotation_deg=0.2, stages=(("coarse", 2), ("coarse", 1)))


def update_config(config):
    """The registration config of an update: ``config`` with :data:`UPDATE_SEARCH`."""
    return replace(config, **UPDATE_SEARCH)


def warm_models(last, shape_models):
    """{label: (mesh, landmarks_local, None)}: each level's last fitted shape as a fixed model (the shape
    model at the last coefficients), for a rigid registrar."""
    out = {}
    for lv, m in last.items():
        sm = shape_models[lv]
        u = m.shape_coefficients if len(m.shape_coefficients) else None
        out[lv] = (sm.mesh(u), sm.landmarks(u), None)
    return out


def update_spine(stats, registrar, last, targets, seed=0):
    """Re-register every vertebra of ``last`` {label: VertebraModel} on ``targets`` {label: (patch views,
    images (V, H, W))} from its last pose with ``registrar`` (holding :func:`warm_models`), then regularise
    -> (models, results, Regularisation, seconds per stage)."""
    sec, t = {}, time.perf_counter()
    results = registrar.register_all([(lv, targets[lv][0], targets[lv][1], last[lv].pose) for lv in last if lv in
                                      targets], seed=seed)
    sec["registration"] = time.perf_counter() - t
    t = time.perf_counter()
    models = {lv: VertebraModel(lv, last[lv].mesh, last[lv].landmarks_local, results[lv].pose,
                                last[lv].shape_coefficients) for lv in results}
    weights = {lv: result_weight(r) for lv, r in results.items()}
    reg = regularise(stats, models, weights)
    sec["regularisation"] = time.perf_counter() - t
    return reg.models, results, reg, sec
