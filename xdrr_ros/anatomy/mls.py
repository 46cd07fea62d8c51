# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Affine moving least squares (MLS) deformation in 3D (Schaefer, McPhail, Warren, SIGGRAPH 2006, Sec. 2.1).

For a point v with rest handles p_i and deformed handles q_i, weights ``w_i = 1 / (|p_i - v|^2 + eps)^alpha``,
centroids ``p* = sum w_i p_i / sum w_i`` (q* likewise), ``p^_i = p_i - p*``, the affine MLS map is

    f(v) = (v - p*) (sum_i w_i p^_i^T p^_i)^-1 (sum_j w_j p^_j^T q^_j) + q*.

For fixed rest handles and a fixed point, f is LINEAR in the deformed handles:
``f(v) = sum_j A_j(v) q_j`` with ``A_j = (v - p*) M^-1 w_j p^_j^T + w_j / sum w`` (scalars; ``sum_j A_j = 1``).
:func:`mls_weight_matrix` precomputes the (N_points, N_handles) matrix A once, so deforming a mesh is one
matrix product ``A @ q`` — and a linear shape model in the handles is a linear shape model of the mesh.
Properties (tested): handles at rest reproduce every point exactly; a global affine map of the handles moves
every point by the same map. Needs at least 4 non-coplanar handles.
"""
from __future__ import annotations

import numpy as np


def mls_weight_matrix(points, rest_handles, alpha=1.0, eps=1e-6, chunk=8192):
    """Points (N, 3), rest handles (H, 3) -> A (N, H) with ``deformed_points = A @ deformed_handles``.

    ``alpha`` is the weight falloff exponent (Schaefer et al.; 1 = inverse squared distance), ``eps`` (mm^2)
    regularises points that sit on a handle."""
    pts = np.asarray(points, dtype=float)
    p = np.asarray(rest_handles, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 4:
        raise ValueError(f"need at least 4 rest handles (H, 3), got {p.shape}")
    if np.linalg.matrix_rank(p - p.mean(0), tol=1e-6 * max(np.ptp(p), 1.0)) < 3:
        raise ValueError("rest handles are coplanar: the affine MLS moment matrix is singular")
    out = np.empty((pts.shape[0], p.shape[0]))
    for s in range(0, pts.shape[0], chunk):
        v = pts[s:s + chunk]                                         # (n, 3)
        d2 = ((v[:, None, :] - p[None]) ** 2).sum(-1)                # (n, H)
        w = 1.0 / (d2 + eps) ** alpha
        wsum = w.sum(1, keepdims=True)
        p_star = (w @ p) / wsum                                      # (n, 3)
        p_hat = p[None] - p_star[:, None, :]                         # (n, H, 3)
        moment = np.einsum("nh,nhi,nhj->nij", w, p_hat, p_hat)       # (n, 3, 3)
        x = np.linalg.solve(moment, (v - p_star)[..., None])[..., 0]  # (v - p*) M^-1, M symmetric
        out[s:s + chunk] = w * np.einsum("ni,nhi->nh", x, p_hat) + w / wsum
    return out


def mls_deform(points, rest_handles, deformed_handles, alpha=1.0):
    """Deform points (N, 3) by affine MLS from rest to deformed handles (H, 3) -> (N, 3)."""
    return mls_weight_matrix(points, rest_handles, alpha) @ np.asarray(deformed_handles, dtype=float)
