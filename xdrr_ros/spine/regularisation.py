# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Regularisation after registration: the spine model fitted to all registered landmarks, weighted by each
vertebra's confidence, so a failed or low-confidence vertebra is pulled to where its neighbours say it is.

Confidence weight q (:func:`confidence_weight`), an inverse error variance: a registration's NCC confidence
c (OK or LOW_CONFIDENCE; the worse view's raw NCC, :func:`~xdrr_ros.registration.result.confidence_from_ncc`,
whatever rule decided the status: a calibrated confidence is P(error < 2 mm), which does not rank poor fits)
maps to the landmark RMS error r(c) that registrations of that NCC confidence had on the validation variants
(:data:`LANDMARK_RMS_BY_CONFIDENCE`), and ``q = min(1, (sqrt(3) sigma_landmark / r(c))^2)``
(a confident fit, landmark SD ``sigma_landmark`` = 0.5 mm per axis, weighs 1); FAILED -> 1e-3, SKIPPED -> 0
(prior only). The body-centre detections that started the pipeline, when
given, are a second observation of each vertebra (SD = the detector's, 2 mm by default): a confident
registration (landmark SD 0.5 mm / sqrt(q)) outweighs them, a low-confidence one is held near its detection
and its neighbours instead of being trusted. A prediction of every vertebra's landmarks (the update's
result moved with the spine, :mod:`.update`), when given, is a further observation of them with its own SD:
for least squares two isotropic observations of the same points are one at their precision-weighted mean
with the summed precision, which is how it enters the fit. Each vertebra moves rigidly about its body
centre; its registered shape and scale are kept. A vertebra is reported as corrected when its landmarks moved
by more than ``corrected_mm`` (RMS) from the registration.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..anatomy.vertebra import VertebraModel
from ..registration.result import RegistrationStatus, confidence_from_ncc
from .fit import fit_spine
from .initialisation import DEFAULT_DETECTION_SD_MM


@dataclass
class Regularisation:
    """The regularised models {label: VertebraModel}, the landmark RMS move per vertebra (mm), the labels
    corrected (moved > threshold), the weights used and the robust weights of the fit."""

    models: dict
    correction_mm: dict
    corrected: list
    weights: dict
    robust_weights: dict

    def to_dict(self):
        """JSON-ready summary."""
        return {"correction_mm": self.correction_mm, "corrected": self.corrected, "weights": self.weights,
                "robust_weights": self.robust_weights}


# (median NCC confidence, landmark RMS error mm) of registered vertebrae per NCC-confidence bin, on the
# validation variants 200-201 with translated and oracle targets (56 fits each; 1, 25, 11, 19 per bin, none
# below 0.7): `python -m xdrr_ros.evaluation.weight_calibration` (2026-12-15 11:57, the pipeline's shape bound
# of +-1 SD; the high-passed translator weights of 09:23 on the radiographs with the bone slope of 06:00,
# phantom.xray.BONE_SLOPE).
LANDMARK_RMS_BY_CONFIDENCE = ((0.74, 8.38), (0.87, 2.84), (0.93, 1.59), (0.96, 0.79))
SIGMA_LANDMARK_MM = 0.5

# Scale of the spine model's SDs in the regularisation per component (rotation about local X = lateral
# bending, Y, Z; translation X, Y, Z). The SDs are half a healthy spine's segmental ranges of motion (3-4 deg
# of lateral bending); a scoliotic curve bends further, and its segmental frontal angulation changes along
# the curve by more (a 50 deg curve over 8 levels: up to ~10 deg per level, changing by ~4 deg per level).
# With the healthy SDs the regularisation drew every frontal curve too flat (final frontal tilts 0.81 x the
# truth's, every Cobb angle underestimated). 3 x the lateral-bending SD was chosen on tuning variants 200,
# 201 and 1300-1303 (never the reported seeds): Cobb error 6.00 -> 4.06 deg, landmarks 1.89 mm and AVR
# 2.3 deg unchanged; 5 x: 3.65 deg and 1.90 mm. docs/pipeline_experiments.md, "Frontal flattening".
DEFORMITY_SD_SCALE = (3.0, 1.0, 1.0, 1.0, 1.0, 1.0)


def expected_landmark_rms_mm(ncc_confidence):
    """Landmark RMS error (mm) expected of a registration of this NCC confidence: the table
    :data:`LANDMARK_RMS_BY_CONFIDENCE` interpolated log-linearly, constant beyond its ends."""
    c, r = np.array(LANDMARK_RMS_BY_CONFIDENCE).T
    return float(np.exp(np.interp(float(ncc_confidence), c, np.log(r))))


def confidence_weight(status, ncc_confidence):
    """Data weight of a registered vertebra from its status and NCC confidence (module doc), relative to the
    landmark SD :data:`SIGMA_LANDMARK_MM` that :func:`regularise` fits with."""
    status = RegistrationStatus(int(status))
    if status in (RegistrationStatus.OK, RegistrationStatus.LOW_CONFIDENCE):
        return min(1.0, 3.0 * SIGMA_LANDMARK_MM ** 2 / expected_landmark_rms_mm(ncc_confidence) ** 2)
    return {RegistrationStatus.FAILED: 1e-3, RegistrationStatus.SKIPPED: 0.0}[status]


def result_weight(result):
    """:func:`confidence_weight` of a :class:`~xdrr_ros.registration.result.RegistrationResult`: its status
    and its NCC confidence (not its ``confidence``, which a calibration makes P(error < 2 mm))."""
    return confidence_weight(result.status, confidence_from_ncc(result.ncc_per_view))


def regularise(stats, models, weights, corrected_mm=1.0, prior="difference", centres=None,
               sigma_centre_mm=DEFAULT_DETECTION_SD_MM, predicted=None, sigma_predicted_mm=None,
               prior_sd_scale=DEFORMITY_SD_SCALE, **fit_kw):
    """Fit the spine model to the registered ``models`` {label: VertebraModel} with ``weights`` {label: q}
    (:func:`confidence_weight`) -> :class:`Regularisation`, the landmarks' SD that of a confident registration
    (:data:`SIGMA_LANDMARK_MM`, the one the weights are relative to); ``prior``: see
    :func:`~xdrr_ros.spine.fit.fit_spine` ('difference': a smooth deformity is not pulled towards the
    template's posture), its SDs scaled by ``prior_sd_scale`` (:data:`DEFORMITY_SD_SCALE`);
    ``centres`` {label: (3,) mm}: the body-centre detections the initial models came
    from, an independent observation with SD ``sigma_centre_mm``; ``predicted`` {label: landmarks (4, 3) mm}:
    a prediction of the landmarks with SD ``sigma_predicted_mm`` per axis, given with it (module doc)."""
    poses = {lv: m.pose for lv, m in models.items()}
    observed = {lv: m.landmarks_world() for lv, m in models.items()}
    weights = {lv: float(weights.get(lv, 0.0)) for lv in models}
    landmarks = {lv: (observed[lv], observed[lv]) for lv in models}
    fit_weights = dict(weights)
    if predicted and not sigma_predicted_mm:
        raise ValueError("a prediction needs its SD (sigma_predicted_mm > 0)")
    qp = (SIGMA_LANDMARK_MM / float(sigma_predicted_mm)) ** 2 if predicted else 0.0
    for lv, p in (predicted or {}).items():
        if lv in models:   # one observation at the precision-weighted mean, with the summed precision
            q = weights[lv]
            landmarks[lv] = (observed[lv], (q * observed[lv] + qp * np.asarray(p, float)) / (q + qp))
            fit_weights[lv] = q + qp
    centres = {lv: np.asarray(c, float) for lv, c in (centres or {}).items() if lv in models}
    fit = fit_spine(stats, poses, landmarks=landmarks, centres=centres, weights=fit_weights,
                    sigma_landmark_mm=SIGMA_LANDMARK_MM, sigma_centre_mm=sigma_centre_mm, prior=prior,
                    prior_sd_scale=prior_sd_scale, **fit_kw)
    out, moved = {}, {}
    for lv, pose in fit.poses.items():
        m = models[lv]
        out[lv] = VertebraModel(lv, m.mesh, m.landmarks_local, pose, m.shape_coefficients)
        moved[lv] = float(np.sqrt(((out[lv].landmarks_world() - observed[lv]) ** 2).sum(-1).mean()))
    corrected = [lv for lv in stats.levels if moved.get(lv, 0.0) > corrected_mm]
    return Regularisation(out, moved, corrected, {lv: float(w) for lv, w in weights.items()}, fit.robust_weights)
