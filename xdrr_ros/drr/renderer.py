# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Batched two-layer mesh DRR renderer (paper Eq. 2): an EGL/OpenGL backend and a C CPU backend.

Pixel value = sum over the ray's crossings of ``sign * alpha * |X(P) M_i|``, sign -1 entering (surface faces the
source), +1 leaving; alpha ``+1.0`` outer layer, ``-0.9`` inner layer.

How it is computed (both backends; GL in :mod:`xdrr_ros.drr.shaders`, CPU in ``raster.c``):

* For a view ``P = [M | p4]`` a world point X has ``X - S = w * M^-1 (u, v, 1)^T`` (S the source, ``w`` the third
  homogeneous coordinate), so its distance from the source is ``w * g(u, v)`` with ``g = |M^-1 (u, v, 1)|`` the
  same for every crossing of one pixel's ray. ``w`` is linear in world space: perspective-correct interpolation
  of it is exact. Crossings add up ``sign * alpha * (w - w_ref)`` and the sum is multiplied by the per-view map
  ``g`` once (no square root per fragment). ``w_ref`` (depth of the object's bounding-box centre, per pose and
  view) keeps float32 accurate; it cancels because the signs of each closed layer sum to zero along any ray.
* Pixel centres are sampled exactly and the image is ``[v, u]`` with v down (row 0 = v = 0). Geometry at or
  behind the source (depth < ``near_mm``) is detected on the CPU and raises :class:`GeometryBehindSourceError`
  (it would silently break the sum).
* ``gl``: clip matrix built straight from the 3x4 P (``x_ndc = (2u + 1) / W - 1``, ``y_ndc = (2v + 1) / H - 1``,
  ``z_clip = 0``: no near/far clipping), additive ONE/ONE blending into R32F, no depth test, no culling, facing
  from ``gl_FrontFacing``; one instanced draw per object renders every (pose, view) pair into its own layer of
  an R32F texture array (``gl_Layer`` from the vertex shader; a tiled atlas measured no faster), shape modes
  added in the vertex shader from a storage buffer with per-pose coefficients, one readback per call, textures
  and buffers pooled across calls.
* ``cpu``: the same rules in C (exact integer edge functions on vertices snapped to 1/256 pixel, top-left tie
  rule, 1/w plane through the unsnapped projections, double accumulation), 4 pixels per step, images shared
  out over threads. On this project's 2-core machine with llvmpipe it needs 3-6x less CPU per DRR than ``gl``.
* Faces are reordered along a Morton curve once in :meth:`MeshDRRRenderer.add_object` (cache locality).

The backends (:class:`~xdrr_ros.drr.backend_gl.GLBackend`, :class:`~xdrr_ros.drr.backend_cpu.CPUBackend`)
share one interface: ``add_object(obj)`` / ``release_object(obj)`` (GPU buffers or nothing), ``resize()``
(the image size changed), ``draw(prepared, g, out)`` (fill ``out`` (N, V, C, H, W) from the checked
per-(pose, view) rows of each object) and ``release()``. Everything else (views, objects, checks) is here.
"""
from __future__ import annotations

import logging
import os

import numpy as np

from ..geometry.projection import ProjectionModel
from . import cpu_raster, gl_context
from .errors import GeometryBehindSourceError

ALPHA_OUTER = 1.0
ALPHA_INNER = -0.9
BACKENDS = ("gl", "cpu")
_log = logging.getLogger(__name__)

__all__ = ["ALPHA_INNER", "ALPHA_OUTER", "BACKENDS", "GeometryBehindSourceError", "MeshDRRRenderer",
           "choose_backend", "locality_order", "ray_length_per_depth"]


def ray_length_per_depth(view: ProjectionModel):
    """(H, W) float64 map ``g(u, v) = |M^-1 (u, v, 1)|``: distance from the source per unit of ``w``."""
    u, v = np.meshgrid(np.arange(view.width, dtype=float), np.arange(view.height, dtype=float))
    uvw = np.stack([u, v, np.ones_like(u)], axis=-1)
    d = uvw @ np.linalg.inv(np.asarray(view.p, dtype=float)[:, :3]).T
    return np.linalg.norm(d, axis=-1)


def _morton3(q):
    """Interleave the low 10 bits of (M, 3) non-negative ints into Morton codes."""
    q = q.astype(np.uint64)
    out = np.zeros(q.shape[0], dtype=np.uint64)
    for bit in range(10):
        for axis in range(3):
            out |= ((q[:, axis] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(3 * bit + axis)
    return out


def locality_order(vertices, faces):
    """(vertex permutation, re-indexed faces): faces sorted along a Morton curve of their centroids and
    vertices renumbered by first use. Drawing order does not change the image (up to float32 summation
    order) but llvmpipe's vertex cache and tile binning work less: ~10-25% less CPU per DRR measured."""
    c = vertices[faces].mean(axis=1)
    span = max(float(np.ptp(c, axis=0).max()), 1e-12)
    order = np.argsort(_morton3(((c - c.min(0)) / span * 1023).astype(np.int64)), kind="stable")
    f = faces[order]
    uniq, first = np.unique(f.ravel(), return_index=True)
    perm = uniq[np.argsort(first)]
    if perm.size < vertices.shape[0]:                            # unreferenced vertices go last
        perm = np.concatenate([perm, np.setdiff1d(np.arange(vertices.shape[0]), perm)])
    new_id = np.empty_like(perm)
    new_id[perm] = np.arange(perm.size)
    return perm, new_id[f]


class _Object:
    """One two-layer mesh (and its optional shape basis) in the renderer's layout (the backends read it)."""

    def __init__(self, mesh, modes):
        outer = np.asarray(mesh.outer, dtype=float)
        inner = np.asarray(mesh.inner, dtype=float)
        faces = np.asarray(mesh.faces)
        if outer.ndim != 2 or outer.shape[1] != 3 or inner.shape != outer.shape:
            raise ValueError(f"outer/inner must both be (N, 3), got {outer.shape} and {inner.shape}")
        if faces.ndim != 2 or faces.shape[1] != 3 or faces.size == 0:
            raise ValueError(f"faces must be (M, 3), got {faces.shape}")
        n = outer.shape[0]
        if faces.min() < 0 or faces.max() >= n:
            raise ValueError("face indices out of range")
        if not (np.all(np.isfinite(outer)) and np.all(np.isfinite(inner))):
            raise ValueError("mesh vertices must be finite")
        self.n_outer = n
        perm, faces = locality_order(outer, faces)
        outer, inner = outer[perm], inner[perm]
        self.base = np.ascontiguousarray(np.concatenate([outer, inner]))   # (2N, 3) float64, local frame
        lo, hi = self.base.min(0), self.base.max(0)
        self.centre = 0.5 * (lo + hi)
        self.corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                                 for z in (lo[2], hi[2])])
        self.faces = np.ascontiguousarray(np.concatenate([faces, faces + n]), dtype=np.int32)
        self.n_outer_faces = faces.shape[0]
        self.n_triangles = 2 * faces.shape[0]
        if modes is None:
            self.modes = np.zeros((0, 2 * n, 3))
        else:
            m = np.asarray(modes, dtype=float)
            if m.ndim != 4 or m.shape[1:] != (2, n, 3) or not np.all(np.isfinite(m)):
                raise ValueError(f"modes must be finite (k, 2, {n}, 3), got {m.shape}")
            self.modes = np.ascontiguousarray(m[:, :, perm].reshape(m.shape[0], 2 * n, 3))
        self.n_modes = self.modes.shape[0]
        self.mode_norm = (np.linalg.norm(self.modes, axis=-1).max(axis=1) if self.n_modes
                          else np.zeros(0))


def choose_backend():
    """The backend ``"auto"`` means: ``$XDRR_DRR_BACKEND`` if set; ``"gl"`` when EGL lists a hardware GPU
    (asked without creating a context); else ``"cpu"`` when the C rasteriser extension is built (faster than
    Mesa's llvmpipe); else ``"gl"`` on llvmpipe, with a warning."""
    forced = os.environ.get("XDRR_DRR_BACKEND", "").strip().lower()
    if forced:
        return forced
    try:
        if gl_context.hardware_gpu():
            return "gl"
    except Exception:  # noqa: BLE001 - no usable EGL at all: the CPU rasteriser is the only option
        return "cpu"
    if cpu_raster.available():
        return "cpu"
    _log.warning("xdrr_ros: the C rasteriser extension (%s) is missing, so DRRs are rendered with EGL on "
                 "llvmpipe, 4-5x slower; rebuild the package with a C compiler present", cpu_raster.EXTENSION)
    return "gl"


def _make_backend(backend, max_layers, threads, ctx):
    alphas = (ALPHA_OUTER, ALPHA_INNER)
    if backend == "cpu":
        from .backend_cpu import CPUBackend

        return CPUBackend(alphas, threads)
    from .backend_gl import GLBackend

    return GLBackend(alphas, max_layers, ctx)


def _as_poses(poses):
    poses = np.asarray(poses, dtype=float)
    poses = poses[None] if poses.ndim == 2 else poses
    if poses.ndim != 3 or poses.shape[1:] != (4, 4) or not np.all(np.isfinite(poses)):
        raise ValueError(f"poses must be finite (N, 4, 4), got shape {poses.shape}")
    return poses


class MeshDRRRenderer:
    """Renders two-layer meshes into DRRs for a set of views (all the same width/height).

    ``views``: the first views (optional: :meth:`set_views` before the first render). ``backend``: ``"gl"``
    (the shared EGL context: instanced layered drawing, see the module doc), ``"cpu"`` (the C rasteriser of
    :mod:`xdrr_ros.drr.cpu_raster`, same conventions, several threads; 3-6x less CPU per DRR than llvmpipe
    here, no EGL needed) or ``"auto"`` (:func:`choose_backend`: a hardware GPU's EGL first).
    ``near_mm``: geometry closer to the source than this (along the principal axis, mm) raises
    :class:`GeometryBehindSourceError`. ``max_layers`` (GL): most (pose, view, channel) images per draw; larger
    batches are split into chunks (each one readback). ``threads`` (cpu): worker threads (default: CPUs).
    Not thread-safe: use one renderer per thread.
    """

    def __init__(self, views=None, *, backend="auto", near_mm=1.0, max_layers=256, threads=None, ctx=None):
        if backend == "auto":
            backend = choose_backend()
        if backend not in BACKENDS:
            raise ValueError(f"backend must be 'auto', 'gl' or 'cpu', got {backend!r}")
        self._backend = _make_backend(backend, max_layers, threads, ctx)
        self.backend = backend
        self.near_mm = float(near_mm)
        self._objects: dict[str, _Object] = {}
        self.views, self._g = [], np.zeros((0, 0, 0), dtype="f4")
        self.width = self.height = 0
        if views is not None:
            self.set_views(views)

    # --- configuration ----------------------------------------------------------------------------------
    def set_views(self, views):
        """Replace the views (cheap: only CPU matrices and the per-pixel ray-length maps change)."""
        views = list(views)
        if not views:
            raise ValueError("need at least one view")
        for v in views:
            if not isinstance(v, ProjectionModel):
                raise TypeError(f"views must be ProjectionModel, got {type(v).__name__}")
        size = (views[0].width, views[0].height)
        if any((v.width, v.height) != size for v in views):
            raise ValueError("all views must have the same width and height")
        if self.views and (self.width, self.height) != size:
            self._backend.resize()
        old = {id(v): g for v, g in zip(self.views, self._g)}
        self.views = views
        self.width, self.height = size
        self._proj = np.stack([np.vstack([v.p, v.p[2:3]]) for v in views])           # (V, 4, 4)
        self._depth_norm = np.array([np.linalg.norm(v.p[2, :3]) for v in views])    # w per mm of depth
        self._g = np.stack([old.get(id(v)) if id(v) in old else ray_length_per_depth(v).astype("f4")
                            for v in views])                                          # (V, H, W)

    def add_object(self, name, mesh, modes=None):
        """Upload a :class:`~xdrr_ros.anatomy.vertebra.TwoLayerMesh` (local frame, mm) under ``name``;
        ``modes`` (k, 2, N, 3): linear shape basis added as ``sum_k u_k modes[k]`` (outer, inner)."""
        obj = _Object(mesh, modes)
        if name in self._objects:
            self.remove_object(name)
        self._backend.add_object(obj)
        self._objects[name] = obj

    def remove_object(self, name):
        """Drop object ``name``."""
        self._backend.release_object(self._objects.pop(name))

    @property
    def object_names(self):
        """Names of the objects added."""
        return tuple(self._objects)

    def n_triangles(self, name):
        """Triangles drawn per DRR of ``name`` (both layers)."""
        return self._objects[name].n_triangles

    # --- rendering --------------------------------------------------------------------------------------
    def render(self, name, poses, shape_coefficients=None):
        """DRRs of object ``name`` at ``poses`` (N, 4, 4) mm (local -> world) in every view:
        (N, V, H, W) float32. ``shape_coefficients`` (N, k) weights the object's shape modes."""
        return self._render([(name, poses, shape_coefficients)], channels=False)

    def render_objects(self, items, combine="sum"):
        """Several objects at once: ``items`` = [(name, poses (N, 4, 4)), ...] or (name, poses, coeffs), all
        the same N. ``combine="sum"`` -> (N, V, H, W) (their DRRs added); ``"channels"`` -> (N, V, C, H, W)."""
        if combine not in ("sum", "channels"):
            raise ValueError(f"combine must be 'sum' or 'channels', got {combine!r}")
        items = [tuple(it) + (None,) * (3 - len(it)) for it in items]
        if not items:
            raise ValueError("need at least one object")
        return self._render(items, channels=combine == "channels")

    def _render(self, items, channels):
        if not self.views:
            raise ValueError("no views: call set_views() first")
        prepared, n_poses = [], None
        for name, poses, coeffs in items:
            if name not in self._objects:
                raise KeyError(f"unknown object {name!r}; add it with add_object()")
            obj, poses = self._objects[name], _as_poses(poses)
            if n_poses is not None and poses.shape[0] != n_poses:
                raise ValueError("all objects must have the same number of poses")
            n_poses = poses.shape[0]
            coeffs = self._check_coefficients(obj, coeffs, n_poses)
            prepared.append((obj, self._instances(obj, poses, coeffs), coeffs))
        out = np.empty((n_poses, len(self.views), len(items) if channels else 1, self.height, self.width),
                       dtype="f4")
        self._backend.draw(prepared, self._g, out)
        return out if channels else out[:, :, 0]

    def _check_coefficients(self, obj, coeffs, n):
        if coeffs is None or obj.n_modes == 0:
            if coeffs is not None and np.size(coeffs) and np.any(np.asarray(coeffs) != 0):
                raise ValueError("shape coefficients given for an object without modes")
            return None
        c = np.asarray(coeffs, dtype=float)
        if c.ndim == 1:
            c = np.broadcast_to(c, (n, c.shape[0]))
        if c.shape != (n, obj.n_modes) or not np.all(np.isfinite(c)):
            raise ValueError(f"shape_coefficients must be finite ({n}, {obj.n_modes}), got {c.shape}")
        return c

    def _instances(self, obj, poses, coeffs):
        """Per (pose, view) rows (N, V, 4, 4) float64 on local homogeneous points: u*w, v*w, w, w - w_ref
        (w_ref = depth of the object's bounding-box centre); raises if geometry is too close to the source."""
        rows = np.einsum("vij,njk->nvik", self._proj, poses)        # (N, V, 4, 4)
        # (einsum, not matmul: a BLAS call would wake OpenBLAS threads that then spin against the rasteriser)
        rows[:, :, 3, 3] = -np.einsum("nvj,j->nv", rows[:, :, 3, :3], obj.centre)
        self._check_depth(obj, rows[:, :, 2], coeffs)
        return rows

    def _check_depth(self, obj, wrow, coeffs):
        """Raise if any vertex (shape modes included) has depth < near_mm in some view (conservative box test
        first, exact per-vertex test only where the box test fails)."""
        norm = self._depth_norm[None, :]
        depth = np.einsum("nvj,cj->nvc", wrow, obj.corners).min(-1) / norm            # (N, V)
        if coeffs is not None:
            slack = np.einsum("nk,k->n", np.abs(coeffs), obj.mode_norm)               # (N,)
            depth = depth - slack[:, None] * np.linalg.norm(wrow[..., :3], axis=-1) / norm
        bad = np.argwhere(~(depth > self.near_mm))
        for n, v in bad:
            pts = obj.base if coeffs is None else obj.base + np.tensordot(coeffs[n], obj.modes, axes=1)
            d = (pts @ wrow[n, v, :3] + wrow[n, v, 3]).min() / norm[0, v]
            if not d > self.near_mm:
                raise GeometryBehindSourceError(
                    f"pose {n}: geometry at depth {d:.3g} mm (< near_mm = {self.near_mm}) in view {v}")

    def release(self):
        """Free the backend's resources (GPU buffers, worker threads; the shared GL context stays)."""
        for obj in self._objects.values():
            self._backend.release_object(obj)
        self._objects.clear()
        self._backend.release()
