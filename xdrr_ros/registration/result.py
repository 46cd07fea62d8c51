# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The outcome of one vertebra registration: fitted pose and shape, similarities, confidence and status.

Status values equal the message constants ``STATUS_OK = 0``, ``STATUS_LOW_CONFIDENCE = 1``,
``STATUS_FAILED = 2``, ``STATUS_SKIPPED = 3``.

Confidence (in [0, 1]): ``clip(min over views of NCC(DRR(fitted), target), 0, 1)`` — the normalised cross
correlation of raw intensities between the final DRR and the target, whatever metric was optimised, taking
the worse view. A perfect fit on a clean DRR-like target gives ~1; a wrong structure or noise gives < 0.5.
This mapping is not calibrated against registration error; with a calibration
(:mod:`xdrr_ros.registration.calibration`, ``RegistrationConfig.calibration``) the confidence is instead the
calibrated P(landmark RMS < 2 mm) and OK requires it to reach the calibration's threshold
(:func:`classify_calibrated`).

Status rules (:func:`classify`): a blank / non-finite target, a model that does not project into a view or
a non-rigid call without a shape model -> FAILED before optimisation; confidence < ``failed_confidence`` ->
FAILED; confidence < ``low_confidence``, the evaluation cap reached before the parameters stabilised, or a
parameter ending on its bound -> LOW_CONFIDENCE; otherwise OK, with an empty message (as the message
definition says). SKIPPED is set by the caller (e.g. no target patch for this vertebra).
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np


class RegistrationStatus(enum.IntEnum):
    """Outcome class of a registration (values = message constants)."""

    OK = 0
    LOW_CONFIDENCE = 1
    FAILED = 2
    SKIPPED = 3


STATUS_OK, STATUS_LOW_CONFIDENCE, STATUS_FAILED, STATUS_SKIPPED = (int(s) for s in RegistrationStatus)


@dataclass
class RegistrationResult:
    """One vertebra's registration result (poses local -> world, 4x4 mm)."""

    status: RegistrationStatus
    message: str
    pose: np.ndarray                       # fitted pose (4, 4) mm, = initial_pose @ pose_vector_to_matrix(dv)
    initial_pose: np.ndarray               # (4, 4) mm
    parameters: np.ndarray = field(default_factory=lambda: np.zeros(0))  # dv = [t mm, r deg, (s), (u SD)]
    parameter_names: tuple = ()
    shape_coefficients: np.ndarray = field(default_factory=lambda: np.zeros(0))  # u (k,), SD units
    scale: float = 1.0
    metric: str = ""
    similarity_per_view: np.ndarray = field(default_factory=lambda: np.zeros(0))  # S per view at the fit
    cost: float = float("nan")             # paper Eq. 4: sum of the per-view similarities (maximised)
    confidence: float = 0.0
    ncc_per_view: np.ndarray = field(default_factory=lambda: np.zeros(0))
    smoothed_ncc_per_view: np.ndarray = field(default_factory=lambda: np.zeros(0))  # both blurred (calibration)
    at_bound: tuple = ()                   # names of the parameters that ended on their bound
    converged: bool = False
    stop_reason: str = ""
    evaluations: int = 0
    iterations: int = 0
    wall_time_s: float = 0.0
    history: list = field(default_factory=list)       # best -cost of each iteration (minimised, as Fig. 9)
    history_best: list = field(default_factory=list)  # best -cost so far after each iteration
    landmarks_world: np.ndarray | None = None         # (4, 3) fitted landmarks when the model has them
    stages: list = field(default_factory=list)        # per stage: object, downsample, evaluations, seconds

    @property
    def ok(self):
        """True for STATUS_OK."""
        return self.status == RegistrationStatus.OK

    @classmethod
    def skipped(cls, initial_pose, message):
        """A SKIPPED result that keeps the initial pose."""
        p = np.asarray(initial_pose, dtype=float)
        return cls(RegistrationStatus.SKIPPED, message, p.copy(), p.copy())

    @classmethod
    def failed(cls, initial_pose, message, **kw):
        """A FAILED result that keeps the initial pose."""
        p = np.asarray(initial_pose, dtype=float)
        return cls(RegistrationStatus.FAILED, message, p.copy(), p.copy(), **kw)

    def to_dict(self):
        """JSON-ready summary."""
        def arr(x):
            return None if x is None else np.asarray(x, dtype=float).tolist()
        return {
            "status": self.status.name, "status_code": int(self.status), "message": self.message,
            "pose_mm": arr(self.pose), "initial_pose_mm": arr(self.initial_pose),
            "parameters": arr(self.parameters), "parameter_names": list(self.parameter_names),
            "shape_coefficients": arr(self.shape_coefficients), "scale": float(self.scale),
            "metric": self.metric, "similarity_per_view": arr(self.similarity_per_view), "cost": float(self.cost),
            "confidence": float(self.confidence), "ncc_per_view": arr(self.ncc_per_view),
            "smoothed_ncc_per_view": arr(self.smoothed_ncc_per_view), "at_bound": list(self.at_bound),
            "converged": bool(self.converged), "stop_reason": self.stop_reason,
            "evaluations": int(self.evaluations), "iterations": int(self.iterations),
            "wall_time_s": float(self.wall_time_s), "history": [float(h) for h in self.history],
            "landmarks_mm": arr(self.landmarks_world), "stages": list(self.stages),
        }


def confidence_from_ncc(ncc_per_view):
    """Confidence in [0, 1] = clip(min NCC over views, 0, 1) (uncalibrated, see module docstring)."""
    v = np.asarray(ncc_per_view, dtype=float)
    if v.size == 0 or not np.all(np.isfinite(v)):
        return 0.0
    return float(np.clip(v.min(), 0.0, 1.0))


def classify(confidence, converged, at_bound, low_confidence=0.9, failed_confidence=0.3):
    """(status, message) from the confidence and the convergence flags (rules in the module docstring)."""
    if confidence < failed_confidence:
        return RegistrationStatus.FAILED, _too_low(confidence, failed_confidence)
    problems = []
    if confidence < low_confidence:
        problems.append(f"confidence {confidence:.2f} < {low_confidence}")
    if not converged:
        problems.append("evaluation cap reached before the parameters stabilised")
    if at_bound:
        problems.append("parameter(s) at the search bound: " + ", ".join(at_bound))
    if problems:
        return RegistrationStatus.LOW_CONFIDENCE, "; ".join(problems)
    return RegistrationStatus.OK, ""


def _too_low(confidence, failed_confidence):
    """The FAILED message of a raw NCC confidence below ``failed_confidence``."""
    return (f"final similarity too low (confidence {confidence:.2f} < {failed_confidence}): wrong structure or "
            "unusable target")


def classify_calibrated(calibration, features, ncc_confidence, failed_confidence=0.3):
    """(status, message, confidence) with a calibration: confidence = P(error < 2 mm); FAILED below
    ``failed_confidence`` of the raw NCC confidence, OK when the calibration passes the fit."""
    p = float(calibration.probability(features))
    if ncc_confidence < failed_confidence:
        return RegistrationStatus.FAILED, _too_low(ncc_confidence, failed_confidence), p
    if not calibration.ok(features):
        return RegistrationStatus.LOW_CONFIDENCE, calibration.why_not_ok(features), p
    return RegistrationStatus.OK, "", p
