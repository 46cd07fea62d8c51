# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Robust least-squares fit of the spine model to what is known: body centres and/or full landmarks, each
vertebra with a confidence weight.

Unknowns: per vertebra a rigid correction (rotation vector w in world, degrees; translation t, mm) about its
starting body centre c0: ``T = [Exp(w) R0 s, c0 + t]`` (scale s and shape kept). Residuals, each in SD units:

* landmarks: ``sqrt(q h) (c + Exp(w) (P0 - c0) - P_obs) / sigma_landmark`` (P0 = the vertebra's landmarks at
  its starting pose), centres: ``sqrt(q h) (c - c_obs) / sigma_centre``; q = the caller's confidence weight,
  h = the robust weight below. Given with landmarks, a centre is a second, independent observation (a
  detector's body centre): its residual is the body centre of the fitted landmarks (VBC, (SEP + IEP) / 2)
  minus c_obs, weighted by its own ``centre_weights`` instead of q h;
* the spine prior per consecutive pair: the relative transform against the template's mean
  (:class:`~xdrr_ros.spine.model.SpineStatistics`): rotation vector of ``M^-1 T_i^-1 T_i+1`` over the
  rotation SD, relative translation over the translation SD (``prior='mean'``); or (``prior='difference'``,
  used after registration) the change of that deviation from one pair to the next (a deformity that varies
  smoothly along the spine, e.g. a scoliotic curve, costs little; one vertebra off its neighbours costs
  twice) plus the mean term at a small weight; ``prior_sd_scale`` (rotation X / Y / Z, translation X / Y / Z)
  multiplies the statistics' SDs in both terms (a scoliotic spine bends further than a healthy one's
  ranges of motion, which the SDs are);
* weak anchors to the start (``anchor_mm``, ``anchor_deg``) so that a vertebra without data stays defined.

Robustness: iteratively reweighted least squares: after each solve the data weight of a vertebra whose RMS
data residual r exceeds ``huber_k`` sigma is multiplied by ``huber_k sigma / r`` (Huber), ``robust_iterations``
times (scipy ``least_squares``, trust region, sparse finite-difference Jacobian).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix
from scipy.spatial.transform import Rotation

from ..geometry.vertebra_frame import body_centre
from .model import rigid_parts


@dataclass
class SpineFit:
    """Fitted poses ``{label: 4x4}``, the robust weight h per vertebra, its RMS data residual (mm) and the
    solver's evaluation count."""

    poses: dict
    robust_weights: dict
    residual_mm: dict
    evaluations: int


class _Problem:
    """Residuals of the fit over the labels ``levels`` (consecutive subset of the statistics' levels), evaluated
    for all vertebrae and pairs at once (the solver's finite differences call them hundreds of times)."""

    def __init__(self, stats, levels, poses, landmarks, centres, sigmas):
        self.stats, self.levels, self.sigmas = stats, list(levels), sigmas
        parts = [rigid_parts(poses[lv]) for lv in self.levels]
        self.r0 = np.array([p[0] for p in parts])
        self.c0 = np.array([p[1] for p in parts])
        self.s = np.array([p[2] for p in parts])
        idx = [i for i, lv in enumerate(self.levels) if landmarks and lv in landmarks]
        self.lm_index = np.array(idx, int)
        self.lm_start = np.array([landmarks[self.levels[i]][0] for i in idx], float).reshape(-1, 4, 3)
        self.lm_obs = np.array([landmarks[self.levels[i]][1] for i in idx], float).reshape(-1, 4, 3)
        idx = [i for i, lv in enumerate(self.levels) if centres and lv in centres]
        self.c_index = np.array(idx, int)
        self.c_obs = np.array([centres[self.levels[i]] for i in idx], float).reshape(-1, 3)
        # the point a centre datum moves: the body centre (VBC) at the start pose of a vertebra with landmarks,
        # else the pose centre c0 (which moves to c)
        start_vbc = {i: body_centre(p0) for i, p0 in zip(self.lm_index, self.lm_start)}
        self.c_start = np.array([start_vbc.get(i, self.c0[i]) for i in idx], float).reshape(-1, 3)
        pairs = [(i, i + 1, stats.pair_index(a, b)) for i, (a, b) in enumerate(zip(self.levels, self.levels[1:]))
                 if stats.pair_index(a, b) is not None]
        self.pairs = np.array(pairs, int).reshape(-1, 3)
        self.adjacent_pairs = np.array([a for a in range(len(pairs) - 1) if pairs[a][1] == pairs[a + 1][0]], int)
        k = self.pairs[:, 2]
        self.mean_rot_t = np.transpose(stats.mean_relative[k, :3, :3], (0, 2, 1))
        self.mean_trans = stats.mean_relative[k, :3, 3]
        self.pair_sd = np.concatenate([stats.rotation_sd_deg[k], stats.translation_sd_mm[k]], axis=1)
        self.pair_sd = self.pair_sd * sigmas["prior_sd_scale"]
        self.data_weight = np.ones(len(self.levels))
        self.centre_weight = np.ones(len(self.levels))

    def poses(self, x):
        """Rigid rotations (n, 3, 3) and centres (n, 3) at the unknowns x (6n,)."""
        x = x.reshape(-1, 6)
        rot = Rotation.from_rotvec(np.deg2rad(x[:, :3])).as_matrix() @ self.r0
        return rot, self.c0 + x[:, 3:]

    def _moved(self, rot, c, index, points):
        """Points (m, k, 3) given at the start poses of vertebrae ``index`` (m,), moved with their corrections."""
        delta = rot[index] @ np.transpose(self.r0[index], (0, 2, 1))
        return c[index, None] + np.einsum("mij,mkj->mki", delta, points - self.c0[index, None])

    def _data(self, rot, c):
        lm = self._moved(rot, c, self.lm_index, self.lm_start) - self.lm_obs
        lm *= (np.sqrt(self.data_weight[self.lm_index]) / self.sigmas["landmark"])[:, None, None]
        ce = self._moved(rot, c, self.c_index, self.c_start[:, None])[:, 0] - self.c_obs
        ce *= (np.sqrt(self.centre_weight[self.c_index]) / self.sigmas["centre"])[:, None]
        return [lm.ravel(), ce.ravel()]

    def deviations(self, rot, c):
        """Per pair: the relative transform's deviation from the template's mean, in SD units (pairs, 6)."""
        if not len(self.pairs):
            return np.zeros((0, 6))
        i, j = self.pairs[:, 0], self.pairs[:, 1]
        rot_i_t = np.transpose(rot[i], (0, 2, 1))
        drot = Rotation.from_matrix(self.mean_rot_t @ rot_i_t @ rot[j]).as_rotvec(degrees=True)
        rel_t = np.einsum("pij,pj->pi", rot_i_t, c[j] - c[i]) / self.s[i, None]
        return np.concatenate([drot, rel_t - self.mean_trans], axis=1) / self.pair_sd

    def _prior(self, rot, c):
        dev = self.deviations(rot, c)
        out = [self.sigmas["mean_weight"] * dev.ravel()]
        if self.sigmas["difference"]:
            a = self.adjacent_pairs
            out.append(((dev[a + 1] - dev[a]) / np.sqrt(2.0)).ravel())
        return out

    def residuals(self, x):
        """All residuals (SD units) at x."""
        rot, c = self.poses(x)
        xr = x.reshape(-1, 6)
        anchors = [xr[:, 3:].ravel() / self.sigmas["anchor_mm"], (xr[:, :3] / self.sigmas["anchor_deg"]).ravel()]
        return np.concatenate(self._data(rot, c) + self._prior(rot, c) + anchors)

    def sparsity(self):
        """Jacobian sparsity pattern (residual rows x 6n unknowns)."""
        blocks = [(12, [i]) for i in self.lm_index] + [(3, [i]) for i in self.c_index]
        blocks += [(6, [i, j]) for i, j, _ in self.pairs]
        if self.sigmas["difference"]:
            blocks += [(6, [self.pairs[a][0], self.pairs[a][1], self.pairs[a + 1][1]]) for a in self.adjacent_pairs]
        n = len(self.levels)
        rows = sum(b[0] for b in blocks) + 6 * n
        pattern = lil_matrix((rows, 6 * n), dtype=int)
        r = 0
        for size, idx in blocks:
            for i in idx:
                pattern[r:r + size, 6 * i:6 * i + 6] = 1
            r += size
        for i in range(n):  # anchors: translations then rotations
            pattern[r + 3 * i:r + 3 * i + 3, 6 * i + 3:6 * i + 6] = 1
            pattern[r + 3 * n + 3 * i:r + 3 * n + 3 * i + 3, 6 * i:6 * i + 3] = 1
        return pattern

    def data_rms_mm(self, x):
        """{index: RMS data distance (mm)} at x: of the landmarks where given, else of the centre."""
        rot, c = self.poses(x)
        out = {int(i): float(np.linalg.norm(c[i] - obs)) for i, obs in zip(self.c_index, self.c_obs)}
        lm = self._moved(rot, c, self.lm_index, self.lm_start) - self.lm_obs
        out.update({int(i): float(r) for i, r in zip(self.lm_index, np.sqrt((lm ** 2).sum(-1).mean(-1)))})
        return out


def fit_spine(stats, poses, landmarks=None, centres=None, weights=None, sigma_landmark_mm=1.0,
              sigma_centre_mm=1.5, anchor_mm=20.0, anchor_deg=20.0, robust_iterations=3, huber_k=2.5,
              prior="mean", mean_weight=None, centre_weights=None, prior_sd_scale=1.0):
    """Fit the spine model (see module doc) -> :class:`SpineFit`.

    ``poses`` {label: 4x4 start pose} (the labels fitted, a consecutive run of ``stats.levels``);
    ``landmarks`` {label: (P0 (4, 3) the model's landmarks in world at its start pose, P_obs (4, 3))};
    ``centres`` {label: observed body centre (3,)}; ``weights`` {label: confidence weight >= 0} (default 1);
    ``centre_weights`` {label: weight} of the centres when landmarks are given too (default 1; without
    landmarks the centres are the data and take ``weights``).
    ``prior``: 'mean' (deviation from the template's mean) or 'difference' (the change of that deviation from
    one pair to the next, plus the mean term times ``mean_weight``, default 0.2); ``prior_sd_scale``: scalar or
    (6,), module doc; ``anchor_deg`` may be per world axis (3,)."""
    levels = [lv for lv in stats.levels if lv in poses]
    if prior not in ("mean", "difference"):
        raise ValueError(f"prior must be 'mean' or 'difference', got {prior!r}")
    difference = prior == "difference"
    sigmas = {"landmark": sigma_landmark_mm, "centre": sigma_centre_mm, "anchor_mm": anchor_mm,
              "anchor_deg": np.asarray(anchor_deg, float), "difference": difference,
              "prior_sd_scale": np.broadcast_to(np.asarray(prior_sd_scale, float), (6,)),
              "mean_weight": (0.2 if difference else 1.0) if mean_weight is None else float(mean_weight)}
    prob = _Problem(stats, levels, poses, landmarks, centres, sigmas)
    q = np.array([max(float((weights or {}).get(lv, 1.0)), 0.0) for lv in levels])
    h = np.ones(len(levels))
    x, nfev, pattern = np.zeros(6 * len(levels)), 0, prob.sparsity()
    sigma = sigma_landmark_mm if len(prob.lm_index) else sigma_centre_mm
    qc = np.array([max(float((centre_weights or {}).get(lv, 1.0)), 0.0) for lv in levels])
    for _ in range(max(1, int(robust_iterations))):
        prob.data_weight = q * h
        prob.centre_weight = qc if len(prob.lm_index) else prob.data_weight
        sol = least_squares(prob.residuals, x, jac_sparsity=pattern, method="trf", x_scale=1.0, xtol=1e-8)
        x, nfev = sol.x, nfev + sol.nfev
        r = prob.data_rms_mm(x)
        h_new = np.ones(len(levels))
        for i, ri in r.items():
            if ri > huber_k * sigma:
                h_new[i] = huber_k * sigma / ri
        if np.allclose(h_new, h, atol=1e-3):
            break
        h = h_new
    rot, c = prob.poses(x)
    out = {}
    for i, lv in enumerate(levels):
        t = np.eye(4)
        t[:3, :3], t[:3, 3] = rot[i] * prob.s[i], c[i]
        out[lv] = t
    r = prob.data_rms_mm(x)
    return SpineFit(out, {lv: float(h[i]) for i, lv in enumerate(levels)},
                    {lv: r.get(i, float("nan")) for i, lv in enumerate(levels)}, int(nfev))
