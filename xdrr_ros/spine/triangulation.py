# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Triangulation of points picked in both views (e.g. body centres clicked by a user without a detector).

Linear (DLT) solution from the two 3x4 projections, refined by minimising the reprojection error in both
views (Gauss-Newton, scipy ``least_squares``). Reported per point: the RMS reprojection residual (pixels,
over the two views) and the gap between the two back-projected rays (mm, their closest distance): picks that
do not correspond to one 3D point show up in both.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares


@dataclass
class Triangulation:
    """Points (n, 3) world mm, RMS reprojection residual (n,) px, ray gap (n,) mm."""

    points: np.ndarray
    residual_px: np.ndarray
    ray_gap_mm: np.ndarray


def _dlt(views, uvs):
    rows = []
    for view, (u, v) in zip(views, uvs):
        p = view.p
        rows += [u * p[2] - p[0], v * p[2] - p[1]]
    _, _, vt = np.linalg.svd(np.array(rows))
    x = vt[-1]
    return x[:3] / x[3]


def _ray_gap(views, uvs):
    (s0, d0), (s1, d1) = (v.pixel_rays(np.asarray(uv, float)) for v, uv in zip(views, uvs))
    n = np.cross(d0, d1)
    norm = np.linalg.norm(n)
    if norm < 1e-12:  # parallel rays: distance of s1 from ray 0
        w = s1 - s0
        return float(np.linalg.norm(w - (w @ d0) * d0))
    return float(abs((s1 - s0) @ n) / norm)


def triangulate(views, picks):
    """Triangulate ``picks`` = (uv in view 0 (n, 2), uv in view 1 (n, 2)) through ``views`` (two
    ProjectionModels) -> :class:`Triangulation`."""
    if len(views) != 2 or len(picks) != 2:
        raise ValueError("triangulation needs exactly two views and two sets of picks")
    uv0, uv1 = (np.asarray(p, float).reshape(-1, 2) for p in picks)
    if len(uv0) != len(uv1):
        raise ValueError(f"{len(uv0)} picks in one view, {len(uv1)} in the other")
    pts, res, gaps = [], [], []
    for a, b in zip(uv0, uv1):
        x0 = _dlt(views, (a, b))

        def reprojection(x, a=a, b=b):
            return np.concatenate([views[0].project(x) - a, views[1].project(x) - b])

        sol = least_squares(reprojection, x0, method="lm")
        pts.append(sol.x)
        res.append(float(np.sqrt((sol.fun ** 2).reshape(2, 2).sum(-1).mean())))
        gaps.append(_ray_gap(views, (a, b)))
    return Triangulation(np.array(pts), np.array(res), np.array(gaps))


def centres_from_picks(views, picks):
    """Body centres picked in both views ``picks`` {label: (uv in view 0 (2,), uv in view 1 (2,))} ->
    ({label: world point (3,)}, {label: (residual px, ray gap mm)}), for :func:`~xdrr_ros.spine.initial_models`."""
    labels = list(picks)
    if not labels:
        return {}, {}
    tri = triangulate(views, ([picks[lv][0] for lv in labels], [picks[lv][1] for lv in labels]))
    return ({lv: tri.points[i] for i, lv in enumerate(labels)},
            {lv: (float(tri.residual_px[i]), float(tri.ray_gap_mm[i])) for i, lv in enumerate(labels)})
