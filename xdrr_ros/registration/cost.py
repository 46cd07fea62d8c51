# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The registration cost (paper Eq. 4) and the parameter vector of one vertebra (paper Eq. 5).

``Cost(v) = sum_{i in views} S(DRR_i(v), target_i)`` (maximised), with the candidate pose
``T(v) = T0 @ pose_vector_to_matrix([t, r, s])`` — a perturbation about the vertebra's own local frame
(origin at the body centre), T0 the initial pose — and the shape ``Shape(u)`` of the renderer's linear modes.
A whole population is rendered in ONE batched renderer call for all views.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.pose import pose_vector_to_matrix
from ..similarity import make_metric

MODES = ("rigid", "scale", "nonrigid")


@dataclass(frozen=True)
class Parametrisation:
    """Layout of the optimised vector dv: [tx, ty, tz (mm), rx, ry, rz (deg)] (+ [s]) (+ [u_1..u_k] (SD)).

    ``mode``: 'rigid' (6), 'scale' (7: + uniform scale s, stored as s itself, 1 = unchanged),
    'nonrigid' (7 + k: scale and the first k shape coefficients). ``n_modes``: the shape modes of the
    rendered object; ``fixed_shape``: a rigid or scale fit's shape, held fixed (coefficients in SD, the
    missing trailing ones 0; empty: the object as added, no coefficients rendered)."""

    mode: str = "rigid"
    n_modes: int = 0
    fixed_shape: tuple = ()

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        if self.mode == "nonrigid" and self.n_modes <= 0:
            raise ValueError("non-rigid registration needs a shape model with at least one mode")
        if self.fixed_shape and self.mode == "nonrigid":
            raise ValueError("a non-rigid fit optimises the shape: it takes no fixed_shape")
        if len(self.fixed_shape) > self.n_modes:
            raise ValueError(f"fixed_shape has {len(self.fixed_shape)} coefficients, the object {self.n_modes} modes")

    @property
    def has_scale(self):
        """Whether dv carries the scale s."""
        return self.mode != "rigid"

    @property
    def k(self):
        """Number of shape coefficients in dv."""
        return self.n_modes if self.mode == "nonrigid" else 0

    @property
    def size(self):
        """Length of dv."""
        return 6 + int(self.has_scale) + self.k

    @property
    def names(self):
        """Parameter names in dv order."""
        n = ["tx", "ty", "tz", "rx", "ry", "rz"] + (["s"] if self.has_scale else [])
        return tuple(n + [f"u{i + 1}" for i in range(self.k)])

    def identity(self):
        """dv of the initial pose and mean shape."""
        x = np.zeros(self.size)
        if self.has_scale:
            x[6] = 1.0
        return x

    def per_kind(self, translation, rotation, scale, shape):
        """A vector in dv layout with one value per kind of parameter."""
        return np.array([translation] * 3 + [rotation] * 3 + ([scale] if self.has_scale else [])
                        + [shape] * self.k, dtype=float)

    def poses(self, initial_pose, dv):
        """dv (N, d) -> candidate poses (N, 4, 4) = T0 @ pose_vector_to_matrix(dv[:, :6 or 7])."""
        dv = np.atleast_2d(dv)
        local = pose_vector_to_matrix(dv[:, :7] if self.has_scale else dv[:, :6])
        return np.asarray(initial_pose, dtype=float)[None] @ local

    def shape_coefficients(self, dv):
        """dv (N, d) -> shape coefficients (N, n_modes): optimised (non-rigid) or the fixed shape; None for
        rigid / scale without a fixed shape."""
        dv = np.atleast_2d(dv)
        if self.k:
            return dv[:, 7:7 + self.k]
        if not self.fixed_shape:
            return None
        u = np.zeros(self.n_modes)
        u[:len(self.fixed_shape)] = self.fixed_shape
        return np.repeat(u[None], len(dv), axis=0)


def _same_views(a, b):
    return len(a) == len(b) and all(x is y for x, y in zip(a, b))


class RegistrationCost:
    """Paper Eq. 4 for one vertebra on one renderer set-up.

    ``renderer`` holds object ``name`` (added with the shape modes for non-rigid); ``views`` matching
    ``targets`` (V, H, W) are set on it before a render when it holds others (None: it holds them).
    ``weights`` (V, H, W) or None: the optional weight map per view. One multi-view metric
    (``similarity.make_metric``, target statistics precomputed once); :meth:`scores` gives the (N, V) per-view
    similarities of a population, :meth:`__call__` their sum (N,). ``auxiliary``: None or
    (metric name, targets (V, H, W), weight): each view's score plus weight x that metric of the same DRR
    against the second target (the X-ray patch), one render for both. ``n_evaluations`` counts candidate
    evaluations."""

    def __init__(self, renderer, name, targets, initial_pose, parametrisation, metric="NCC", weights=None,
                 auxiliary=None, views=None):
        self.renderer = renderer
        self.views = None if views is None else list(views)
        self.name = name
        self.targets = np.asarray(targets, dtype=np.float32)
        if self.targets.ndim != 3:
            raise ValueError(f"targets must be (V, H, W), got {self.targets.shape}")
        self.initial_pose = np.asarray(initial_pose, dtype=float)
        self.param = parametrisation
        self.metric_name = metric
        w = None if weights is None else np.asarray(weights, dtype=np.float32)
        self.metric = make_metric(metric, self.targets, weights=w)  # (V, H, W): target statistics once
        self.auxiliary = None
        if auxiliary is not None:
            name_aux, targets_aux, weight = auxiliary
            self.auxiliary = (make_metric(name_aux, np.asarray(targets_aux, dtype=np.float32)), float(weight))
        self.n_evaluations = 0

    @property
    def auxiliary_weight(self):
        """The weight of the second target in the scores (0 without one)."""
        return 0.0 if self.auxiliary is None else self.auxiliary[1]

    def render(self, dv):
        """DRRs (N, V, H, W) of the candidates dv (N, d), one batched renderer call."""
        dv = np.atleast_2d(dv)
        if self.views is not None and not _same_views(self.renderer.views, self.views):
            self.renderer.set_views(self.views)
        poses = self.param.poses(self.initial_pose, dv)
        coeffs = self.param.shape_coefficients(dv)
        if coeffs is None:
            return self.renderer.render(self.name, poses)
        return self.renderer.render(self.name, poses, coeffs)

    def scores_of_images(self, images):
        """Per-view similarities (N, V) of rendered images (N, V, H, W)."""
        s = np.asarray(self.metric.score_views(images), dtype=float).reshape(images.shape[0], -1)
        if self.auxiliary is not None:
            metric, weight = self.auxiliary
            s = s + weight * np.asarray(metric.score_views(images), dtype=float).reshape(s.shape)
        return s

    def scores(self, dv):
        """Per-view similarities (N, V) of the candidates dv (N, d)."""
        images = self.render(dv)
        self.n_evaluations += images.shape[0]
        return self.scores_of_images(images)

    def __call__(self, dv):
        """Eq. 4 cost (N,) (higher is better)."""
        return self.scores(dv).sum(axis=1)
