# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Fast update of a reconstructed spine on a new biplanar pair (the patient or the C-arm moved a little):
every vertebra re-registered warm-started from the last result, rigidly at its last fitted shape, with a
smaller search (:func:`warm_search`), then regularised. The registration node warm-starts with the same
:func:`warm_search` when it holds a recent result.

The last result is not thrown away: between two pairs the spine moves mostly as a whole. The regularisation
gets, beside the new registrations, the last result moved by the spine's global motion (:func:`global_motion`:
a robust weighted rigid fit of the last landmarks onto the re-registered ones, over all vertebrae) as a
prediction of every vertebra with SD :data:`MOTION_PRIOR_SD_MM`; a confident registration outweighs it, a
poor one is held near it. Where a detector gives body centres of the new pair too, the caller first moves the
last result by their :func:`detected_motion` (:func:`moved_models`), crops and starts about that, and passes
them to :func:`update_spine` as a further observation (``xdrr evaluate update --detections``).

    registrar = SpineRegistrar(cfg, {lv: (mesh, landmarks, shape_model)}, workers)    # once (the pipeline's)
    models, results, reg, seconds = update_spine(stats, registrar, last, targets)      # per new pair
"""
from __future__ import annotations

import time
import warnings

import numpy as np
from scipy.spatial.transform import Rotation

from ..anatomy.vertebra import VertebraModel
from ..geometry.pose import apply_transform
from ..geometry.vertebra_frame import body_centre
from .initialisation import DEFAULT_DETECTION_SD_MM
from .regularisation import regularise, result_weight

# rigid, +-(5 + 1) mm, +-(4 + 1) deg, smaller initial steps, no restart; population 8, one stage: the coarse
# mesh on patches averaged 2 x 2, stopped at CMA SDs of 0.2 mm / 0.4 deg (the fit judged at full resolution,
# as every fit). Chosen 2026-12-22 on the validation variants 200-201 (docs/pipeline_experiments.md, "A faster
# update"): 1.8 -> 1.2 s per update's registrations with the same landmarks, translated and oracle targets,
# against the two stages used before (2 x 2 averaged, then full resolution, to 0.1 mm / 0.2 deg).
UPDATE_SEARCH = dict(mode="rigid", translation_range_mm=5.0, rotation_range_deg=4.0, margin_mm=1.0, margin_deg=1.0,
                     sigma_translation_mm=1.5, sigma_rotation_deg=1.5, restarts=0, popsize=8,
                     tol_translation_mm=0.25, tol_rotation_deg=0.5, stages=(("coarse", 2),))


# SD (mm per axis) of the prediction (the last result moved by the global motion): the vertebrae's motion
# relative to the spine between two pairs, and the part of the last result's error a new pair can correct.
# Chosen on the update of the first validation variant (`xdrr evaluate update --validation`).
MOTION_PRIOR_SD_MM = 1.5


def _robust_rigid(a, b, q, scale_mm, iterations, twist_axis=None):
    """Rigid 4 x 4 taking the point groups ``a`` (n, k, 3) onto ``b`` (n, k, 3): weighted least squares
    (``scipy`` ``align_vectors``), group i weighted by ``q[i]`` times a Cauchy weight 1 / (1 + (r / ``scale_mm``)^2)
    of its RMS distance r from the fit (iterated: a group far off hardly pulls); with ``twist_axis`` (3,) the
    rotation's twist about that axis is removed (swing only); the identity when no group has weight."""
    h, g = np.ones(len(a)), np.eye(4)
    for _ in range(iterations):
        w = np.repeat(q * h, a.shape[1])
        if w.sum() <= 0.0:
            return np.eye(4)
        ca, cb = w @ a.reshape(-1, 3) / w.sum(), w @ b.reshape(-1, 3) / w.sum()
        with warnings.catch_warnings():
            if twist_axis is not None:   # points along one line: the twist about it is undefined and removed below
                warnings.filterwarnings("ignore", "Optimal rotation is not uniquely", UserWarning)
            rot = Rotation.align_vectors(b.reshape(-1, 3) - cb, a.reshape(-1, 3) - ca, weights=w)[0]
        if twist_axis is not None:
            rot = _swing(rot, twist_axis)
        m, g = rot.as_matrix(), np.eye(4)
        g[:3, :3], g[:3, 3] = m, cb - m @ ca
        r = np.sqrt(((apply_transform(g, a) - b) ** 2).sum(-1).mean(-1))
        h_new = 1.0 / (1.0 + (r / scale_mm) ** 2)
        if np.allclose(h_new, h, atol=1e-3):
            break
        h = h_new
    return g


def _swing(rot, axis):
    """``rot`` without its twist about the unit ``axis`` (swing-twist decomposition, rot = swing * twist)."""
    x, y, z, w = rot.as_quat()
    u = np.asarray(axis, float) / np.linalg.norm(axis)
    p = np.dot([x, y, z], u) * u
    twist = np.array([p[0], p[1], p[2], w])
    n = np.linalg.norm(twist)
    if n < 1e-12:          # a half turn about an axis perpendicular to u: no twist to remove
        return rot
    return rot * Rotation.from_quat(twist / n).inv()


def global_motion(last, models, weights, scale_mm=3.0, iterations=10):
    """Rigid 4 x 4 (world mm) taking the ``last`` landmarks onto those of the re-registered ``models`` (both
    {label: VertebraModel}): :func:`_robust_rigid` over all landmarks, each vertebra weighted by its confidence
    weight (``weights`` {label: q}); the identity when no vertebra has weight."""
    labels = [lv for lv in models if lv in last]
    a = np.array([last[lv].landmarks_world() for lv in labels], float).reshape(-1, 4, 3)
    b = np.array([models[lv].landmarks_world() for lv in labels], float).reshape(-1, 4, 3)
    q = np.array([max(float(weights.get(lv, 0.0)), 0.0) for lv in labels])
    return _robust_rigid(a, b, q, scale_mm, iterations)


def detected_motion(last, centres, scale_mm=2.0 * DEFAULT_DETECTION_SD_MM, iterations=10):
    """Rigid 4 x 4 (world mm) taking the body centres of the ``last`` result {label: VertebraModel} onto body-
    centre detections of the new pair ``centres`` {label: (3,) mm}: :func:`_robust_rigid` (Cauchy scale
    ``scale_mm``, a wrong detection hardly pulls) without the rotation about the centres' principal axis,
    which body centres along a nearly straight spine do not determine; the identity with fewer than 3."""
    labels = [lv for lv in last if lv in centres]
    if len(labels) < 3:
        return np.eye(4)
    a = np.array([body_centre(last[lv].landmarks_world()) for lv in labels], float)
    b = np.array([centres[lv] for lv in labels], float)
    axis = np.linalg.svd(a - a.mean(0))[2][0]
    return _robust_rigid(a[:, None], b[:, None], np.ones(len(labels)), scale_mm, iterations, twist_axis=axis)


def moved_models(models, motion):
    """{label: VertebraModel} moved by the rigid 4 x 4 ``motion`` (world mm), shapes kept."""
    return {lv: VertebraModel(lv, m.mesh, m.landmarks_local, motion @ m.pose, m.shape_coefficients)
            for lv, m in models.items()}


def regularise_update(stats, last, models, weights, motion_prior_sd_mm=MOTION_PRIOR_SD_MM, centres=None):
    """:func:`~xdrr_ros.spine.regularisation.regularise` of re-registered ``models`` {label: VertebraModel}
    (``weights`` {label: q}) with the ``last`` result {label: VertebraModel} moved by the
    :func:`global_motion` as a prediction of every vertebra (SD ``motion_prior_sd_mm`` per axis), and the new
    pair's body-centre detections ``centres`` {label: (3,) mm} when given (SD the detector's)."""
    g = global_motion(last, models, weights)
    predicted = {lv: apply_transform(g, last[lv].landmarks_world()) for lv in models if lv in last}
    return regularise(stats, models, weights, predicted=predicted, sigma_predicted_mm=motion_prior_sd_mm,
                      centres=centres)


def warm_search(shape_coefficients=()):
    """:class:`~xdrr_ros.registration.RegistrationConfig` overrides of a warm-started vertebra:
    :data:`UPDATE_SEARCH`, at the last fit's ``shape_coefficients`` held fixed (empty: the model as added)."""
    return {**UPDATE_SEARCH, "fixed_shape": tuple(float(c) for c in np.ravel(shape_coefficients))}


def update_spine(stats, registrar, last, targets, seed=0, motion_prior_sd_mm=MOTION_PRIOR_SD_MM,
                 auxiliary_targets=None, centres=None):
    """Re-register every vertebra of ``last`` {label: VertebraModel} on ``targets`` {label: (patch views,
    images (V, H, W))} from its last pose and shape (:func:`warm_search`) with ``registrar`` (a
    :class:`~xdrr_ros.registration.spine_registrar.SpineRegistrar` holding the levels' models, with the shape
    models their coefficients refer to), then regularise
    with the last result moved by the :func:`global_motion` as a prediction (SD ``motion_prior_sd_mm``; None:
    without it) -> (models, results, Regularisation, seconds per stage). ``auxiliary_targets`` {label: (V, H,
    W)}: the second targets of the registrar's ``auxiliary_weight`` (the X-ray patches); ``centres`` {label: (3,)
    mm}: body-centre detections of the new pair, a further observation in the regularisation (the caller crops
    and starts about ``last`` moved by their :func:`detected_motion`)."""
    sec, t = {}, time.perf_counter()
    labels = [lv for lv in last if lv in targets]
    results = registrar.register_all([(lv, targets[lv][0], targets[lv][1], last[lv].pose) for lv in labels],
                                     {lv: warm_search(last[lv].shape_coefficients) for lv in labels},
                                     auxiliary_targets, seed=seed)
    sec["registration"] = time.perf_counter() - t
    t = time.perf_counter()
    models = {lv: VertebraModel(lv, last[lv].mesh, last[lv].landmarks_local, results[lv].pose,
                                last[lv].shape_coefficients) for lv in results}
    weights = {lv: result_weight(r) for lv, r in results.items()}
    if motion_prior_sd_mm is None:
        reg = regularise(stats, models, weights, centres=centres)
    else:
        reg = regularise_update(stats, last, models, weights, motion_prior_sd_mm, centres)
    sec["regularisation"] = time.perf_counter() - t
    return reg.models, results, reg, sec
