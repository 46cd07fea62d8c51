# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Float64 numpy ray caster of the two-layer mesh DRR (paper Eq. 2), for tests only (slow).

Same value as :class:`xdrr_ros.drr.renderer.MeshDRRRenderer`: per pixel-centre ray from the source, the sum over
all ray/triangle intersections (Moller-Trumbore, every triangle) of ``sign * alpha * t`` with ``t`` the distance
from the source, sign -1 where the triangle faces the source (entering), +1 leaving, alpha +1.0 outer, -0.9
inner. Rays are processed in image tiles against the triangles whose projected bounding box overlaps the
tile (an exact pre-selection, it only skips triangles that cannot be hit).
"""
from __future__ import annotations

import numpy as np

from .renderer import ALPHA_INNER, ALPHA_OUTER


def _layer_hits(origin, dirs, tri, alpha):
    """Sum of sign * alpha * t over rays (R, 3) x triangles (T, 3, 3) -> (R,)."""
    if tri.shape[0] == 0:
        return np.zeros(dirs.shape[0])
    v0, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    normal = np.cross(e1, e2)                                   # outward (CCW seen from outside)
    pvec = np.cross(dirs[:, None, :], e2[None])                 # (R, T, 3)
    det = np.einsum("rtk,tk->rt", pvec, e1)
    ok = np.abs(det) > 1e-300
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tvec = origin - v0                                          # (T, 3)
    uu = np.einsum("rtk,tk->rt", pvec, tvec) * inv
    qvec = np.cross(tvec, e1)                                   # (T, 3)
    vv = np.einsum("rk,tk->rt", dirs, qvec) * inv
    tt = (qvec * e2).sum(-1)[None] * inv
    hit = ok & (uu >= 0) & (vv >= 0) & (uu + vv <= 1) & (tt > 0)
    sign = np.where(dirs @ normal.T < 0, -1.0, 1.0)             # facing the source -> entering
    return alpha * np.where(hit, sign * tt, 0.0).sum(1)


def ray_cast_drr(outer, inner, faces, view, tile=16):
    """DRR (H, W) float64 of a two-layer mesh already in world mm (outer, inner (N, 3); faces (M, 3))."""
    outer = np.asarray(outer, dtype=float)
    inner = np.asarray(inner, dtype=float)
    faces = np.asarray(faces)
    h, w = view.height, view.width
    u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    src, dirs = view.pixel_rays(np.stack([u, v], axis=-1))
    if np.any(view.homogeneous(np.concatenate([outer, inner]))[:, 2] <= 0):
        raise ValueError("reference ray caster: geometry at or behind the source")
    out = np.zeros((h, w))
    layers = []
    for verts, alpha in ((outer, ALPHA_OUTER), (inner, ALPHA_INNER)):
        tri = verts[faces]                                      # (M, 3, 3)
        uv = view.project(tri)                                  # (M, 3, 2)
        layers.append((tri, uv.min(1), uv.max(1), alpha))
    for v0 in range(0, h, tile):
        for u0 in range(0, w, tile):
            v1, u1 = min(h, v0 + tile), min(w, u0 + tile)
            d = dirs[v0:v1, u0:u1].reshape(-1, 3)
            acc = np.zeros(d.shape[0])
            for tri, lo, hi, alpha in layers:
                sel = ((hi[:, 0] >= u0 - 0.5) & (lo[:, 0] <= u1 - 0.5) &
                       (hi[:, 1] >= v0 - 0.5) & (lo[:, 1] <= v1 - 0.5))
                acc += _layer_hits(src, d, tri[sel], alpha)
            out[v0:v1, u0:u1] = acc.reshape(v1 - v0, u1 - u0)
    return out


class ReferenceDRRRenderer:
    """Same call style as :class:`~xdrr_ros.drr.renderer.MeshDRRRenderer`, float64 output, slow."""

    def __init__(self, views):
        self.set_views(views)
        self._objects = {}

    def set_views(self, views):
        self.views = list(views)

    def add_object(self, name, mesh, modes=None):
        n = np.asarray(mesh.outer).shape[0]
        m = None if modes is None else np.asarray(modes, dtype=float).reshape(-1, 2, n, 3)
        self._objects[name] = (np.asarray(mesh.outer, float), np.asarray(mesh.inner, float),
                               np.asarray(mesh.faces), m)

    def render(self, name, poses, shape_coefficients=None):
        """(N, V, H, W) float64."""
        outer, inner, faces, modes = self._objects[name]
        poses = np.asarray(poses, dtype=float).reshape(-1, 4, 4)
        out = np.zeros((poses.shape[0], len(self.views), self.views[0].height, self.views[0].width))
        for i, t in enumerate(poses):
            o, n_ = outer, inner
            if shape_coefficients is not None and modes is not None:
                c = np.asarray(shape_coefficients, dtype=float)[i]
                o = o + np.tensordot(c, modes[:, 0], axes=1)
                n_ = n_ + np.tensordot(c, modes[:, 1], axes=1)
            ow = o @ t[:3, :3].T + t[:3, 3]
            iw = n_ @ t[:3, :3].T + t[:3, 3]
            for j, view in enumerate(self.views):
                out[i, j] = ray_cast_drr(ow, iw, faces, view)
        return out
