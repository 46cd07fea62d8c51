# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Calibration of the spine model's axial-rotation coupling on the translator's TRAINING variants only.

For every training variant (ground truth only, no volume), the orientations constructed from the exact body
centres without coupling (:func:`xdrr_ros.spine.initialisation.constructed_poses`, k = 0) are compared with
the truth: the residual rotation about each vertebra's own Z against its lateral deviation d (mm) gives the
least-squares slope k (deg / mm, through the origin). Run ``python -m xdrr_ros.evaluation.spine_calibration``
and copy the value into :data:`xdrr_ros.spine.initialisation.AXIAL_COUPLING_DEG_PER_MM`.
"""
from __future__ import annotations

import numpy as np


def coupling_samples(variant_models, stats):
    """(d (n,) mm, residual axial rotation (n,) deg) of one variant's ground-truth models."""
    from ..geometry.vertebra_frame import body_centre
    from ..spine.initialisation import constructed_poses, lateral_deviation
    from ..spine.model import rigid_parts

    labels = [lv for lv in stats.levels if lv in variant_models]
    centres = {lv: body_centre(variant_models[lv].landmarks_world()) for lv in labels}
    pred = constructed_poses(centres, stats, coupling=0.0)
    c = np.array([centres[lv] for lv in labels])
    tc = np.array([stats.template_poses[lv][:3, 3] for lv in labels])
    d = lateral_deviation(c) - lateral_deviation(tc)
    res = []
    for lv in labels:
        rel = rigid_parts(pred[lv])[0].T @ rigid_parts(variant_models[lv].pose)[0]
        res.append(np.degrees(np.arctan2(rel[1, 0], rel[0, 0])))
    return d, np.array(res)


def fit_axial_coupling(seeds=None):
    """(k deg / mm, RMS residual deg with k, RMS without) over the variants of ``seeds`` (default the
    translator's TRAIN_SEEDS)."""
    from ..phantom.models import ct_vertebra_models
    from ..phantom.variants import make_variant
    from ..spine.model import spine_statistics
    from ..translation.dataset import TRAIN_SEEDS, variant_recipe

    stats = spine_statistics(ct_vertebra_models())
    ds, rs = [], []
    for s in TRAIN_SEEDS if seeds is None else seeds:
        v = make_variant(warp=False, **variant_recipe(s))
        d, r = coupling_samples(v.models, stats)
        ds.append(d)
        rs.append(r)
    d, r = np.concatenate(ds), np.concatenate(rs)
    k = float(d @ r / (d @ d))
    return k, float(np.sqrt(((r - k * d) ** 2).mean())), float(np.sqrt((r ** 2).mean()))


if __name__ == "__main__":
    k, rms, rms0 = fit_axial_coupling()
    print(f"AXIAL_COUPLING_DEG_PER_MM = {k:.3f}  (RMS axial residual {rms0:.2f} deg -> {rms:.2f} deg)")
