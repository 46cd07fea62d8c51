# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Cortical thickness map over a vertebra surface (paper Sec. III.B, Fig. 3B).

Regions are found on the outer mesh in the vertebra LOCAL frame (X anterior, Y left, Z cranial, origin VBC)
from the four landmarks, each gets a literature cortical thickness, and a thin-plate spline
(``scipy.interpolate.RBFInterpolator(kernel='thin_plate_spline')``) through sampled control vertices gives
a smooth map over all vertices. Then :func:`clamp_thin_walls` flags vertices whose local wall (inward ray to
the opposite surface) is thinner than twice the thickness and clamps the thickness there.

Literature values (mm) used as defaults (:data:`REGION_THICKNESS_MM`):

* endplates 0.6 - Edwards et al. 2001 (Spine 26:218, human thoracolumbar endplates 0.4-0.8 mm, thinnest
  centrally) and Silva et al. 1994 (J Bone Miner Res 9:1089, "cortical" endplate shell ~0.35-0.7 mm);
* vertebral body wall (shell) 0.5 - Silva et al. 1994 (0.38 +- 0.06 mm); Ritzel et al. 1997 (0.2-0.6 mm);
* pedicles 1.2 - Kothe et al. 1996 (Spine 21:264, pedicle cortex ~1.0-1.5 mm, medial wall thickest) and
  Hirano et al. 1997 (Spine 22:2504, pedicle cortical shell ~1 mm);
* posterior elements (laminae, processes) 1.0 - order of the pedicle/laminar cortex (1.0-1.5 mm reported
  for laminae); a model choice, the DRR weights it with the same alpha.
"""
from __future__ import annotations

import numpy as np

from ..geometry.vertebra_frame import LEFT_PEDICLE, RIGHT_PEDICLE

REGION_NAMES = ("endplate", "body_wall", "pedicle", "posterior")
ENDPLATE, BODY_WALL, PEDICLE, POSTERIOR = range(4)
REGION_THICKNESS_MM = {"endplate": 0.6, "body_wall": 0.5, "pedicle": 1.2, "posterior": 1.0}
THICKNESS_RANGE_MM = (0.2, 2.0)


def vertex_normals(vertices, faces):
    """Per-vertex normals: the (area-weighted) sum of the normals of the faces in the vertex ring, unit
    length (paper Sec. III.B)."""
    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n = np.zeros_like(v)
    for k in range(3):
        np.add.at(n, f[:, k], fn)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.maximum(norm, 1e-12)


def classify_regions(vertices_local, normals_local, landmarks_local, pedicle_radius_mm=7.0,
                     endplate_normal_cos=0.7):
    """Region index (N,) per vertex (ENDPLATE, BODY_WALL, PEDICLE, POSTERIOR) in the local frame.

    body = anterior of the pedicles' mean X + 3 mm (the posterior body wall); endplates = body vertices whose
    normal is within ~45 deg of +-Z and that lie beyond 30 % of the half body height; pedicles = within
    ``pedicle_radius_mm`` of either pedicle landmark; the rest = posterior elements."""
    v = np.asarray(vertices_local, float)
    n = np.asarray(normals_local, float)
    lm = np.asarray(landmarks_local, float)
    x_back = 0.5 * (lm[LEFT_PEDICLE, 0] + lm[RIGHT_PEDICLE, 0]) + 3.0
    half_h = 0.5 * abs(lm[2, 2] - lm[3, 2])
    body = v[:, 0] > x_back
    region = np.full(len(v), POSTERIOR, np.int8)
    region[body] = BODY_WALL
    region[body & (np.abs(n[:, 2]) > endplate_normal_cos) & (np.abs(v[:, 2]) > 0.3 * half_h)] = ENDPLATE
    d_ped = np.minimum(np.linalg.norm(v - lm[LEFT_PEDICLE], axis=1), np.linalg.norm(v - lm[RIGHT_PEDICLE], axis=1))
    region[d_ped < pedicle_radius_mm] = PEDICLE
    return region


def thickness_map(vertices, region, region_thickness=None, n_controls=400, smoothing=2.0, seed=0):
    """Thin-plate-spline interpolated thickness (N,) mm from per-region values at ``n_controls`` seeded
    control vertices (stratified per region), clipped to THICKNESS_RANGE_MM."""
    from scipy.interpolate import RBFInterpolator

    values = dict(REGION_THICKNESS_MM, **(region_thickness or {}))
    per_region = np.array([values[name] for name in REGION_NAMES])
    v = np.asarray(vertices, float)
    rng = np.random.default_rng(seed)
    ctrl = []
    for r in range(len(REGION_NAMES)):
        idx = np.flatnonzero(region == r)
        if len(idx):
            k = max(4, int(round(n_controls * len(idx) / len(v))))
            ctrl.append(rng.choice(idx, size=min(k, len(idx)), replace=False))
    ctrl = np.concatenate(ctrl)
    tps = RBFInterpolator(v[ctrl], per_region[region[ctrl]], kernel="thin_plate_spline", smoothing=smoothing)
    return np.clip(tps(v), *THICKNESS_RANGE_MM)


def _moller_trumbore(o, d, p0, e1, e2, eps=1e-9):
    """Ray parameters t (..., F) of rays o, d (..., 1, 3) against triangles (..., F, 3); inf where missed."""
    pvec = np.cross(d, e2)
    det = np.sum(pvec * e1, axis=-1)
    ok = np.abs(det) > eps
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tvec = o - p0
    u = np.sum(tvec * pvec, axis=-1) * inv
    qvec = np.cross(tvec, e1)
    w = np.sum(qvec * d, axis=-1) * inv
    t = np.sum(qvec * e2, axis=-1) * inv
    hit = ok & (u >= 0) & (w >= 0) & (u + w <= 1) & (t > 1e-4)
    return np.where(hit, t, np.inf)


def ray_mesh_distance(origins, directions, vertices, faces, max_distance=None, chunk=128):
    """Distance along each ray (origins (R, 3), unit directions (R, 3)) to its first crossing of the mesh
    (Moller-Trumbore, numpy); inf where it misses. With ``max_distance`` only the faces near each origin (a
    k-d tree of face centroids, radius max_distance + the largest face radius) are tested and hits farther
    than max_distance count as misses (much faster)."""
    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    origins = np.asarray(origins, float)
    directions = np.asarray(directions, float)
    p0, e1, e2 = v[f[:, 0]], v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]
    out = np.full(len(origins), np.inf)
    if max_distance is None:
        for s in range(0, len(origins), chunk):
            t = _moller_trumbore(origins[s:s + chunk, None], directions[s:s + chunk, None], p0[None], e1[None],
                                 e2[None])
            out[s:s + chunk] = t.min(axis=1)
        return out
    from scipy.spatial import cKDTree

    centroid = v[f].mean(axis=1)
    radius = np.linalg.norm(v[f] - centroid[:, None], axis=2).max()
    lists = cKDTree(centroid).query_ball_point(origins, r=max_distance + radius)
    k = max(1, max(len(x) for x in lists))
    idx = np.full((len(origins), k), len(f), np.int64)
    for i, x in enumerate(lists):
        idx[i, :len(x)] = x
    pad = lambda a: np.vstack([a, np.full((1, 3), np.nan)])  # noqa: E731 - padded face gives no hit
    p0, e1, e2 = pad(p0), pad(e1), pad(e2)
    with np.errstate(invalid="ignore"):
        for s in range(0, len(origins), 4 * chunk):
            sl = idx[s:s + 4 * chunk]
            t = _moller_trumbore(origins[s:s + 4 * chunk, None], directions[s:s + 4 * chunk, None], p0[sl],
                                 e1[sl], e2[sl])
            out[s:s + 4 * chunk] = np.nan_to_num(t, nan=np.inf).min(axis=1)
    out[out > max_distance] = np.inf
    return out


def wall_thickness(vertices, faces, normals=None, offset_mm=1e-3, max_distance=None):
    """Local wall thickness (N,) mm at each vertex: distance from the vertex along the inward normal to the
    next crossing of the surface (inf if none, or farther than ``max_distance``)."""
    v = np.asarray(vertices, float)
    n = vertex_normals(v, faces) if normals is None else np.asarray(normals, float)
    return ray_mesh_distance(v - offset_mm * n, -n, v, faces, max_distance=max_distance) + offset_mm


def clamp_thin_walls(thickness, wall, factor=2.0, keep_fraction=0.45):
    """Flag vertices whose wall is thinner than ``factor`` x thickness and clamp their thickness to
    ``keep_fraction`` x wall there (so the inner layers of the two sides cannot cross).
    Returns (thickness (N,), flagged (N,) bool)."""
    t = np.asarray(thickness, float).copy()
    flagged = np.asarray(wall, float) < factor * t
    t[flagged] = keep_fraction * np.asarray(wall, float)[flagged]
    return t, flagged
