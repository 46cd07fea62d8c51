# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Calibrated failure detection: the probability that a fit's landmark RMS is below 2 mm.

Features of a finished fit (:func:`fit_features`, names in :data:`FEATURES`): the minimum and the mean over
views of the raw-intensity NCC between the final DRR and the target, the gap between the views' NCC, the
minimum over views of the NCC after both are smoothed (Gaussian, :data:`SMOOTH_SIGMA_PX`: noise lowers the raw
NCC of a correct fit, not the smoothed one), the largest translation (mm) and rotation (deg) moved from the
start as a share of the search range, whether a parameter ended on its bound and whether the parameters
stabilised. :class:`ConfidenceCalibration` scores a fit by the smoothed NCC of its worse view, gates out fits
on a bound or not stabilised, and maps the score to P(error < 2 mm) by isotonic regression; it is fitted by
:func:`fit_calibration` on registrations whose true error is known (``xdrr evaluate failures``: good fits
and injected faults on phantom variants). The OK threshold (:func:`ok_threshold`) lets at most
``max_false_ok`` of the calibration set's bad fits (error >= 2 mm) pass, midway to the next good fit; OK
needs, besides, P(error < 2 mm) >= ``min_ok_probability`` (:data:`MIN_OK_PROBABILITY`): just above the
threshold, between the last block with bad fits and the first all-good one, where no calibration fit lies,
the interpolated probability may be as low as 0.58 (2026-12-22: a node's 3.9 mm fit was OK there). A
logistic model on all the features was tried first and measured worse on held-out variants (it trusted the
blurred translator outputs' high smoothed NCC; docs/reliability.md, failure detection). A calibration holds
for the metric, mode and X-ray target weight it was fitted on (:meth:`applies_to`); :func:`load_calibration`
reads a shipped one (beside this module: ``calibration.json`` for rigid fits of a vertebra's own mesh,
``calibration_nonrigid.json`` for the pipeline's non-rigid fits of a level's mean shape) or a file.
"""
from __future__ import annotations

import json
import pathlib
from dataclasses import asdict, dataclass, field

import numpy as np

FEATURES = ("ncc_min", "ncc_mean", "ncc_gap", "smoothed_ncc_min", "translation_share", "rotation_share",
            "at_bound", "converged")
SMOOTH_SIGMA_PX = 2.0
PSEUDO_COUNTS = 2.0   # of the isotonic blocks (:func:`isotonic`): P(error < 2 mm) never 0 or 1 from finite data
SCORE_FEATURE = "smoothed_ncc_min"
MIN_OK_PROBABILITY = 0.9   # an OK fit is at least this likely to be within 2 mm
SHIPPED_CALIBRATIONS = {"rigid": pathlib.Path(__file__).with_name("calibration.json"),
                        "nonrigid": pathlib.Path(__file__).with_name("calibration_nonrigid.json")}


class CalibrationError(ValueError):
    """A calibration file that is missing or malformed."""


def smoothed(images, sigma=SMOOTH_SIGMA_PX):
    """Images (..., H, W) blurred by a Gaussian of ``sigma`` px (float32)."""
    import cv2

    a = np.asarray(images, np.float32)
    flat = a.reshape(-1, *a.shape[-2:])
    return np.stack([cv2.GaussianBlur(im, (0, 0), sigma) for im in flat]).reshape(a.shape)


def fit_features(ncc_per_view, smoothed_ncc_per_view, parameters, at_bound, converged, translation_range_mm,
                 rotation_range_deg):
    """Feature vector (len(FEATURES),) of a fit; ``parameters`` = dv (t mm, r deg, ...)."""
    ncc = np.nan_to_num(np.asarray(ncc_per_view, float), nan=-1.0)
    ncc_s = np.nan_to_num(np.asarray(smoothed_ncc_per_view, float), nan=-1.0)
    dv = np.asarray(parameters, float)
    t_share = float(np.abs(dv[:3]).max()) / translation_range_mm if dv.size >= 3 else 0.0
    r_share = float(np.abs(dv[3:6]).max()) / rotation_range_deg if dv.size >= 6 else 0.0
    return np.array([ncc.min(), ncc.mean(), ncc.max() - ncc.min(), ncc_s.min(), t_share, r_share,
                     float(bool(at_bound)), float(bool(converged))])


def result_features(result, translation_range_mm, rotation_range_deg):
    """:func:`fit_features` of a :class:`~xdrr_ros.registration.result.RegistrationResult` (a fit that never
    ran, e.g. FAILED on a blank target, has NCC -1 everywhere)."""
    none = [-1.0, -1.0]
    return fit_features(result.ncc_per_view if len(result.ncc_per_view) else none,
                        result.smoothed_ncc_per_view if len(result.smoothed_ncc_per_view) else none,
                        result.parameters, result.at_bound, result.converged, translation_range_mm,
                        rotation_range_deg)


def gate_failures(features):
    """{reason: failed (n,)} of the gates on feature vectors (n, F) or (F,): a fit that fails one never passes."""
    f = np.atleast_2d(np.asarray(features, float))
    return {"parameter(s) at the search bound": f[:, FEATURES.index("at_bound")] > 0.5,
            "evaluation cap reached before the parameters stabilised": f[:, FEATURES.index("converged")] < 0.5}


def score_and_gate(features):
    """(score (n,), gated out (n,)) of feature vectors (n, F) or (F,): the smoothed NCC of the worse view,
    and whether the fit fails a gate (:func:`gate_failures`: it ended on a bound or did not stabilise)."""
    f = np.atleast_2d(np.asarray(features, float))
    return f[:, FEATURES.index(SCORE_FEATURE)], np.any(list(gate_failures(f).values()), axis=0)


@dataclass(frozen=True)
class ConfidenceCalibration:
    """P(error < 2 mm) of a fit from its score (the smoothed NCC of the worse view) with the OK threshold.

    A fit that ended on a bound or did not stabilise gets probability 0 (gated out). Otherwise the
    probability is the isotonic (non-decreasing) regression of 'good' on the score over the calibration fits,
    each block's share smoothed by :data:`PSEUDO_COUNTS` (``knots``: score -> probability, linear in between);
    OK needs ``score >= score_threshold`` and that probability at least ``min_ok_probability``."""

    knots_score: tuple
    knots_probability: tuple
    score_threshold: float
    metric: str = "NCC"
    mode: str = "rigid"
    features: tuple = FEATURES
    provenance: dict = field(default_factory=dict)
    min_ok_probability: float = MIN_OK_PROBABILITY
    auxiliary_weight: float = 0.0   # the X-ray target's weight of the fits it was fitted on (0: none)

    def probability(self, features):
        """P(error < 2 mm) of feature vectors (n, F) -> (n,), or (F,) -> float."""
        score, gated = score_and_gate(features)
        p = np.where(gated, 0.0, np.interp(score, self.knots_score, self.knots_probability))
        return float(p[0]) if np.ndim(features) == 1 else p

    def ok(self, features):
        """True where a fit passes: not gated out, its score at least the threshold and its probability at
        least ``min_ok_probability``."""
        score, gated = score_and_gate(features)
        likely = np.atleast_1d(self.probability(features)) >= self.min_ok_probability
        ok = ~gated & (score >= self.score_threshold) & likely
        return bool(ok[0]) if np.ndim(features) == 1 else ok

    def why_not_ok(self, features):
        """Why a fit (F,) does not pass ('' when it does)."""
        score = score_and_gate(features)[0][0]
        problems = [why for why, failed in gate_failures(features).items() if failed[0]]
        if score < self.score_threshold:
            problems.append(f"smoothed NCC {score:.3f} < {self.score_threshold:.3f}")
        elif self.probability(features) < self.min_ok_probability:
            problems.append(f"below P {self.min_ok_probability:.2f} (smoothed NCC {score:.3f} just above the "
                            f"threshold {self.score_threshold:.3f})")
        return (f"calibrated P(error < 2 mm) {self.probability(features):.2f}: " + "; ".join(problems)
                if problems else "")

    def applies_to(self, metric, mode, auxiliary_weight=0.0):
        """True when fitted for this metric, registration mode and weight of the auxiliary (X-ray) target
        (0: fits without one)."""
        return (metric.upper() == self.metric.upper() and mode == self.mode
                and abs(float(auxiliary_weight) - self.auxiliary_weight) < 1e-9)

    def to_json(self):
        """The calibration as a JSON string."""
        return json.dumps(asdict(self), indent=1)

    @classmethod
    def from_json(cls, text):
        """Inverse of :meth:`to_json`."""
        d = json.loads(text)
        if tuple(d.get("features", ())) != FEATURES:
            raise CalibrationError(f"calibration features {d.get('features')} are not {list(FEATURES)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


def applicable(calibrations, metric, mode, auxiliary_weight=0.0):
    """The calibration among ``calibrations`` (one, a tuple of them, or None) fitted for ``metric``, ``mode``
    and ``auxiliary_weight`` (:meth:`ConfidenceCalibration.applies_to`), or None."""
    several = calibrations if isinstance(calibrations, (tuple, list)) else (calibrations,)
    return next((c for c in several if c is not None and c.applies_to(metric, mode, auxiliary_weight)), None)


def isotonic(x, y, pseudo_counts=0.0):
    """Knots (x, p) of the non-decreasing least-squares fit of y on x (pool adjacent violators; equal
    neighbours pool too, so each block is a level of the fit). With ``pseudo_counts`` a > 0 each block's mean
    s / n becomes (s + a / 2) / (n + a) (a = 2: Laplace's rule of succession, so that a finite block of
    all-good or all-bad fits claims neither 1 nor 0), made non-decreasing again where a small block would
    overtake a larger one."""
    order = np.argsort(x, kind="stable")
    xs, ys = np.asarray(x, float)[order], np.asarray(y, float)[order]
    blocks = []  # [sum y, count, first x, last x]
    for xi, yi in zip(xs, ys):
        blocks.append([yi, 1, xi, xi])
        while len(blocks) > 1 and blocks[-2][0] / blocks[-2][1] >= blocks[-1][0] / blocks[-1][1]:  # ties pool too
            s, n, _, hi = blocks.pop()
            blocks[-1][0] += s
            blocks[-1][1] += n
            blocks[-1][3] = hi
    kx = [v for b in blocks for v in (b[2], b[3])]
    kp = [(b[0] + 0.5 * pseudo_counts) / (b[1] + pseudo_counts) for b in blocks for _ in range(2)]
    return np.array(kx), np.maximum.accumulate(np.array(kp))


def ok_threshold(scores, good, max_false_ok):
    """The OK threshold on ``scores``: at most ``max_false_ok`` of the bad fits (``good == False``) at or above
    it, placed midway between the highest bad score that must be excluded and the next good score above it
    (the widest margin for unseen fits either way). Scores of gated fits may be -inf."""
    s, good = np.asarray(scores, float), np.asarray(good, bool)
    bad = np.sort(s[~good])[::-1]
    allowed = int(np.floor(max_false_ok * len(bad)))
    if len(bad) == 0 or allowed >= len(bad) or not np.isfinite(bad[allowed]):
        return float(np.min(s[np.isfinite(s)])) if np.isfinite(s).any() else 0.0
    limit = bad[allowed]  # above it at most `allowed` bad fits remain
    above = s[good & (s > limit)]
    return float(0.5 * (limit + above.min())) if above.size else float(np.nextafter(limit, np.inf))


def fit_calibration(features, good, max_false_ok=0.05, metric="NCC", mode="rigid", provenance=None,
                    auxiliary_weight=0.0):
    """A :class:`ConfidenceCalibration` from features (n, F) and truth (error < 2 mm) of n fits (made with
    the auxiliary target weighted ``auxiliary_weight``)."""
    x, y = np.asarray(features, float), np.asarray(good, bool)
    if x.ndim != 2 or x.shape[1] != len(FEATURES) or len(x) != len(y) or len(x) < 2:
        raise ValueError(f"need features (n >= 2, {len(FEATURES)}) and n labels, got {x.shape}, {y.shape}")
    score, gated = score_and_gate(x)
    kx, kp = (isotonic(score[~gated], y[~gated], PSEUDO_COUNTS) if (~gated).any()
              else (np.array([0.0, 1.0]), np.zeros(2)))
    thr = ok_threshold(np.where(gated, -np.inf, score), y, max_false_ok)
    info = {"max_false_ok": max_false_ok, "n": len(x), "n_good": int(y.sum()), "n_gated": int(gated.sum())}
    return ConfidenceCalibration(tuple(kx), tuple(kp), thr, metric, mode, FEATURES,
                                 {**(provenance or {}), **info}, auxiliary_weight=float(auxiliary_weight))


def load_calibration(path=None, mode="rigid"):
    """The calibration in ``path`` (default: the one shipped for ``mode``, :data:`SHIPPED_CALIBRATIONS`);
    :class:`CalibrationError` when unusable."""
    if not path and mode not in SHIPPED_CALIBRATIONS:
        raise CalibrationError(f"no calibration is shipped for mode {mode!r} (only {sorted(SHIPPED_CALIBRATIONS)})")
    path = pathlib.Path(path) if path else SHIPPED_CALIBRATIONS[mode]
    try:
        return ConfidenceCalibration.from_json(path.read_text())
    except OSError as exc:
        raise CalibrationError(f"no confidence calibration at {path}: {exc.strerror}") from None
    except (ValueError, TypeError, KeyError) as exc:
        raise CalibrationError(f"confidence calibration {path} is malformed: {exc}") from None
