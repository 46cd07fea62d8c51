# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Automatic vertebra landmarks (left/right pedicle centres, superior/inferior endplate centres) from a
vertebra's label voxels, and the local frame (paper Eq. 6-8) through
:func:`xdrr_ros.geometry.vertebra_frame.vertebra_frame`.

Method (all in a running frame: a = anterior, l = patient left, c = cranial; start from the hints, by
default the LPS axes -y, +x, +z, or the spine tangent given by the caller):

1. **Canal.** Project the label voxels along c onto a 1 mm (a, l) grid, close one cell, fill holes; the
   largest enclosed hole is the vertebral foramen (spinal canal). Its centroid is the canal centre, its most
   anterior cell the posterior wall of the body. If the ring does not close in the full projection (tilted
   or incomplete arch), 10 mm slabs along c are tried and the largest hole among them is used.
2. **Body.** The label voxels anterior to the canal's anterior edge (+0.5 mm).
3. **Endplates.** The body voxels are binned on a 1.5 mm (a, l) grid; inside the central 70 % of the body's
   footprint radius (away from the rim) each bin's most cranial / most caudal voxel, pushed out by half the
   voxel's extent along c, is a point of the superior / inferior endplate surface. SEP / IEP are the
   centroids of those points.
4. **Refine.** c <- mean of the two endplate planes' normals (least-squares planes through the surface
   points; optionally averaged with a prior direction, see ``prior_weight``), a <- body centroid - canal
   centre made orthogonal to c; repeat 1-3 (3 iterations). SEP - IEP is then parallel to c, so the frame's
   Z (Eq. 6) is the mean endplate normal through the body.
5. **Pedicles.** On each side of the canal (sign of l - l_canal, lateral offset below the canal half-width +
   15 mm, height between the IEP and SEP levels, which leaves out the articular processes), the voxels are
   cut into 2 mm thick slabs normal to a, stepping 0.5 mm from the canal centre to the body's posterior
   wall. The slab holding the fewest voxels is the narrowest cross-section of the posterior
   connection, i.e. the pedicle isthmus; its centroid is the pedicle centre.

Landmark order (as everywhere): left pedicle, right pedicle, superior endplate, inferior endplate.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ..geometry.vertebra_frame import vertebra_frame


class LandmarkDetectionError(ValueError):
    """The label geometry does not show a vertebral canal / body / pedicles."""


@dataclass
class LandmarkResult:
    """Landmarks (4, 3) world mm, the local -> world frame (4x4), the body voxel mask (n,) over the input
    points, the canal centre (3,) and the pedicle-isthmus cross-section areas (2,) mm²."""

    landmarks: np.ndarray
    frame: np.ndarray
    body: np.ndarray
    canal_centre: np.ndarray
    pedicle_areas: np.ndarray


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _basis(cranial, anterior):
    c = _unit(cranial)
    a = _unit(anterior - np.dot(anterior, c) * c)
    l_ = np.cross(c, a)
    return a, l_, c


def _largest_hole(qa, ql, cell):
    """Largest enclosed hole of the (qa, ql) occupancy -> (centre a, centre l, front a, half width l,
    area mm²) or None."""
    ia = np.floor((qa - qa.min()) / cell).astype(int) + 2
    il = np.floor((ql - ql.min()) / cell).astype(int) + 2
    occ = np.zeros((ia.max() + 3, il.max() + 3), bool)
    occ[ia, il] = True
    occ = ndimage.binary_closing(occ, iterations=1, border_value=0) | occ
    holes = ndimage.binary_fill_holes(occ) & ~occ
    lab, n = ndimage.label(holes)
    if n == 0:
        return None
    sizes = ndimage.sum(holes, lab, index=np.arange(1, n + 1))
    k = int(np.argmax(sizes)) + 1
    area = sizes[k - 1] * cell * cell
    if area < 20.0:
        return None
    cells = np.argwhere(lab == k)
    ca = (cells[:, 0] - 2 + 0.5) * cell + qa.min()
    cl = (cells[:, 1] - 2 + 0.5) * cell + ql.min()
    return ca.mean(), cl.mean(), ca.max() + 0.5 * cell, 0.5 * (cl.max() - cl.min() + cell), area


def _canal(q, cell=1.0, slab=10.0):
    hole = _largest_hole(q[:, 0], q[:, 1], cell)
    if hole is not None:
        return hole
    best = None
    for z0 in np.arange(q[:, 2].min(), q[:, 2].max() - slab / 2, slab / 2):
        sel = (q[:, 2] >= z0) & (q[:, 2] < z0 + slab)
        if sel.sum() < 50:
            continue
        h = _largest_hole(q[sel, 0], q[sel, 1], cell)
        if h is not None and (best is None or h[4] > best[4]):
            best = h
    if best is None:
        raise LandmarkDetectionError("no vertebral canal (enclosed hole) found in the label")
    return best


def _endplates(qb, half_extent_c, cell=1.5, core=0.7):
    """Superior / inferior endplate centres (local running-frame coords) of the body points qb."""
    centre = qb[:, :2].mean(axis=0)
    rel = qb[:, :2] - centre
    radius = np.sqrt((rel ** 2).sum(axis=1))
    r_body = np.percentile(radius, 95)
    ia = np.floor(rel[:, 0] / cell).astype(int)
    il = np.floor(rel[:, 1] / cell).astype(int)
    key = (ia - ia.min()) * (il.max() - il.min() + 1) + (il - il.min())
    order = np.argsort(key, kind="stable")
    key_s = key[order]
    starts = np.r_[0, np.flatnonzero(np.diff(key_s)) + 1]
    zc = qb[order, 2]
    zmax = np.maximum.reduceat(zc, starts)
    zmin = np.minimum.reduceat(zc, starts)
    ba = np.add.reduceat(qb[order, 0], starts) / np.diff(np.r_[starts, len(order)])
    bl = np.add.reduceat(qb[order, 1], starts) / np.diff(np.r_[starts, len(order)])
    rb = np.hypot(ba - centre[0], bl - centre[1])
    sel = rb <= core * r_body
    if sel.sum() < 5:
        raise LandmarkDetectionError("vertebral body too small for endplate detection")
    sup_pts = np.stack([ba[sel], bl[sel], zmax[sel] + half_extent_c], axis=1)
    inf_pts = np.stack([ba[sel], bl[sel], zmin[sel] - half_extent_c], axis=1)
    normals = []
    for pts in (sup_pts, inf_pts):
        n = np.linalg.svd(pts - pts.mean(axis=0), full_matrices=False)[2][2]
        normals.append(n if n[2] > 0 else -n)
    return sup_pts.mean(axis=0), inf_pts.mean(axis=0), _unit(normals[0] + normals[1])


def _pedicle(q, side, canal, height_range, step=0.5, slab=2.0, margin=15.0):
    ca, cl, front, half_w, _ = canal
    lat = (q[:, 1] - cl) * side
    sel = (lat > 0) & (lat < half_w + margin) & (q[:, 2] >= height_range[0]) & (q[:, 2] <= height_range[1])
    qs = q[sel]
    best = None
    for a0 in np.arange(ca, front + 1e-9, step):
        m = np.abs(qs[:, 0] - a0) <= slab / 2
        n = int(m.sum())
        if n >= 3 and (best is None or n < best[0]):
            best = (n, qs[m].mean(axis=0))
    if best is None:
        raise LandmarkDetectionError("no pedicle found on one side of the canal")
    return best[1], best[0]


def detect_landmarks(points, voxel_size, cranial_hint=(0.0, 0.0, 1.0), anterior_hint=(0.0, -1.0, 0.0),
                     iterations=3, prior_weight=0.0):
    """Landmarks of one vertebra from its label voxel centres.

    points: (n, 3) world mm (LPS) voxel centres; voxel_size: (3,) mm along the world axes (the voxel grid
    is assumed axis-aligned, as the CT's); hints: rough cranial / anterior directions in world.
    prior_weight: weight of ``cranial_hint`` against the measured endplate normal (1.0: the cranial axis
    is the bisector of the two; use it with the spine tangent from the neighbours' centroids, it damps the
    +-10 deg scatter that the 2.5 mm slices leave in the endplate planes).
    Returns :class:`LandmarkResult` (landmarks in world mm, frame local -> world)."""
    p = np.asarray(points, dtype=float)
    vox = np.asarray(voxel_size, dtype=float)
    c_hint = _unit(np.asarray(cranial_hint, float))
    a, l_, c = _basis(c_hint, np.asarray(anterior_hint, float))
    origin = p.mean(axis=0)
    for _ in range(iterations):
        basis = np.stack([a, l_, c], axis=1)  # columns
        q = (p - origin) @ basis
        canal = _canal(q)
        body = q[:, 0] > canal[2] + 0.5
        if body.sum() < 100:
            raise LandmarkDetectionError("no vertebral body anterior to the canal")
        half_c = 0.5 * float(np.abs(c) @ vox)
        sup, inf, normal = _endplates(q[body], half_c)
        canal_w = origin + basis @ np.array([canal[0], canal[1], 0.5 * (sup[2] + inf[2])])
        body_c = p[body].mean(axis=0)
        a, l_, c = _basis(_unit(basis @ normal) + prior_weight * c_hint, body_c - canal_w)
    basis = np.stack([a, l_, c], axis=1)
    q = (p - origin) @ basis
    canal = _canal(q)
    body = q[:, 0] > canal[2] + 0.5
    half_c = 0.5 * float(np.abs(c) @ vox)
    sup, inf, _ = _endplates(q[body], half_c)
    lp, n_l = _pedicle(q, +1, canal, (inf[2], sup[2]))
    rp, n_r = _pedicle(q, -1, canal, (inf[2], sup[2]))
    lm_q = np.stack([lp, rp, sup, inf])
    landmarks = origin + lm_q @ basis.T
    canal_centre = origin + basis @ np.array([canal[0], canal[1], 0.5 * (sup[2] + inf[2])])
    # cross-section area = voxel count x voxel volume / slab thickness
    areas = np.array([n_l, n_r], float) * float(np.prod(vox)) / 2.0
    return LandmarkResult(landmarks, vertebra_frame(landmarks), body, canal_centre, areas)
