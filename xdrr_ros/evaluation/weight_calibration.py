# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Calibration of the regularisation's data weights: landmark error of registered vertebrae against their
confidence, on the translator's VALIDATION variants only (never evaluated on).

Both validation variants go through the pipeline (:mod:`.pipeline`: detections -> initial models ->
targets -> non-rigid registration) twice, once on the translator's targets and once on oracle targets, so
that the confidences span the range of both. The fits are binned by their NCC confidence (the worse view's
raw NCC, :func:`~xdrr_ros.registration.result.confidence_from_ncc`: a calibrated confidence is P(error <
2 mm), too coarse among the poor fits that the weights must rank); per bin the median NCC confidence and the
RMS landmark error (mm) give one row of
:data:`xdrr_ros.spine.regularisation.LANDMARK_RMS_BY_CONFIDENCE`. Run
``python -m xdrr_ros.evaluation.weight_calibration`` and copy the printed table there.
"""
from __future__ import annotations

import numpy as np

BIN_EDGES = (0.0, 0.7, 0.8, 0.9, 0.95, 1.0)


def registered_errors(targets, seeds=None, n_modes=10):
    """[(NCC confidence, landmark RMS mm)] of every level of the validation variants registered on ``targets``
    ('translator' or 'oracle'); the NCC confidence is the worse view's raw NCC, whatever decided the status."""
    from ..registration.result import confidence_from_ncc
    from ..spine.initialisation import DEFAULT_DETECTION_SD_MM
    from ..translation.dataset import VALIDATION_SEEDS
    from .pipeline import build_setup, load_case, pipeline_config, run_pipeline_once

    setup = build_setup(pipeline_config(), n_modes, 1, targets)
    out = []
    try:
        for seed in VALIDATION_SEEDS if seeds is None else seeds:
            truth, views, displays = load_case(seed, setup.templates, with_xray=targets == "translator")
            stages, results, _, _ = run_pipeline_once(setup, truth, views, displays, seed, DEFAULT_DETECTION_SD_MM)
            for lv, res in results.items():
                d = stages["registered"][lv].landmarks_world() - truth[lv].landmarks_world()
                out.append((confidence_from_ncc(res.ncc_per_view), float(np.sqrt((d ** 2).sum(-1).mean()))))
    finally:
        setup.registrar.close()
    return out


def binned_rms(samples, edges=BIN_EDGES):
    """[(median confidence, n, RMS landmark error mm)] per confidence bin holding samples."""
    c, e = np.array([s[0] for s in samples]), np.array([s[1] for s in samples])
    rows = []
    for lo, hi in zip(edges, edges[1:]):
        inside = (c >= lo) & ((c < hi) | (hi >= edges[-1]))
        if inside.any():
            rows.append((float(np.median(c[inside])), int(inside.sum()), float(np.sqrt((e[inside] ** 2).mean()))))
    return rows


if __name__ == "__main__":
    rows = binned_rms(registered_errors("translator") + registered_errors("oracle"))
    for c, n, rms in rows:
        print(f"confidence {c:.2f}: n {n}, landmark RMS {rms:.2f} mm")
    print("LANDMARK_RMS_BY_CONFIDENCE = (" + ", ".join(f"({c:.2f}, {rms:.2f})" for c, _, rms in rows) + ")")
