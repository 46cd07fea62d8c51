# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Two-layer (cortical / cancellous) vertebra mesh, paper Eq. 1: V_int = V - t * N / |N| (inward), same
faces for both layers."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cortical_thickness import (THICKNESS_RANGE_MM, classify_regions, clamp_thin_walls, thickness_map, vertex_normals,
                                 wall_thickness)
from .vertebra import TwoLayerMesh


@dataclass
class TwoLayerReport:
    """What :func:`build_two_layer` found: region per vertex, wall thickness (mm, inward ray), vertices
    flagged as thinner than twice the cortical thickness (thickness clamped there)."""

    region: np.ndarray
    wall: np.ndarray
    thin_flagged: np.ndarray


def inner_layer(outer, faces, thickness):
    """Eq. 1: inner vertices = outer - thickness x unit vertex normal (outward normals, so inward)."""
    outer = np.asarray(outer, float)
    return outer - np.asarray(thickness, float)[:, None] * vertex_normals(outer, faces)


def build_two_layer(outer_local, faces, landmarks_local, region_thickness=None, seed=0):
    """Outer mesh in the vertebra local frame (CCW from outside) + landmarks -> (TwoLayerMesh, report):
    regions, TPS thickness map, thin-wall clamp, inner layer."""
    outer = np.asarray(outer_local, float)
    faces = np.asarray(faces, np.int32)
    normals = vertex_normals(outer, faces)
    region = classify_regions(outer, normals, landmarks_local)
    t = thickness_map(outer, region, region_thickness, seed=seed)
    # only walls thinner than 2 x the thickest cortex matter for the clamp: local faces suffice
    wall = wall_thickness(outer, faces, normals, max_distance=2.0 * THICKNESS_RANGE_MM[1] + 0.5)
    t, flagged = clamp_thin_walls(t, wall)
    inner = outer - t[:, None] * normals
    return TwoLayerMesh(outer, inner, faces, t), TwoLayerReport(region, wall, flagged)


def winding_number(vertices, faces, points, chunk=64):
    """Generalised winding number (P,) of points w.r.t. a closed mesh (1 inside, 0 outside; Jacobson et al.
    2013, van Oosterom-Strackee solid angles)."""
    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    pts = np.asarray(points, float)
    out = np.empty(len(pts))
    for s in range(0, len(pts), chunk):
        a = v[f[:, 0]][None] - pts[s:s + chunk, None]
        b = v[f[:, 1]][None] - pts[s:s + chunk, None]
        c = v[f[:, 2]][None] - pts[s:s + chunk, None]
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        det = np.einsum("pfk,pfk->pf", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("pfk,pfk->pf", a, b) * lc + np.einsum("pfk,pfk->pf", b, c) * la
               + np.einsum("pfk,pfk->pf", c, a) * lb)
        out[s:s + chunk] = np.arctan2(det, den).sum(axis=1) / (2 * np.pi)
    return out
