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
"""
from __future__ import annotations

from collections import OrderedDict

import numpy as np

from ..geometry.projection import ProjectionModel
from . import shaders
from .gl_context import shared_context

ALPHA_OUTER = 1.0
ALPHA_INNER = -0.9


class GeometryBehindSourceError(ValueError):
    """Part of an object lies at or behind the X-ray source (depth below ``near_mm``) in some view."""


def _clip_from_pixels(width, height):
    """4x4 acting on rows (u*w, v*w, w, w - w_ref) -> (clip_x, clip_y, clip_w, w - w_ref): pixel centres exact,
    ``x_ndc = (2u + 1) / W - 1``, ``y_ndc = (2v + 1) / H - 1`` (so the first row read back is v = 0)."""
    return np.array([[2.0 / width, 0.0, 1.0 / width - 1.0, 0.0],
                     [0.0, 2.0 / height, 1.0 / height - 1.0, 0.0],
                     [0.0, 0.0, 1.0, 0.0],
                     [0.0, 0.0, 0.0, 1.0]])


def clip_matrix(view: ProjectionModel):
    """4x4 float64 rows (clip_x, clip_y, clip_z = 0, clip_w) acting on homogeneous world mm, pixel-exact."""
    p = np.asarray(view.p, dtype=float)
    c = np.zeros((4, 4))
    m = _clip_from_pixels(view.width, view.height)
    c[0], c[1], c[3] = m[0, :3] @ p, m[1, :3] @ p, p[2]
    return c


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
    """One two-layer mesh (and its optional shape basis): CPU arrays, plus GPU buffers for the GL backend."""

    def __init__(self, mesh, modes, ctx=None, program=None):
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
        self._gl = []
        if ctx is not None:
            self.vbo = ctx.buffer(self.base.astype("f4").tobytes())
            self.ibo = ctx.buffer(self.faces.astype("u4").tobytes())
            self.vao = ctx.vertex_array(program, [(self.vbo, "3f", "in_pos")], index_buffer=self.ibo,
                                        index_element_size=4)
            padded = np.zeros((max(self.n_modes, 1), 2 * n, 4), dtype="f4")
            padded[: self.n_modes, :, :3] = self.modes
            self.modes_buf = ctx.buffer(padded.tobytes())
            self._gl = [self.vao, self.vbo, self.ibo, self.modes_buf]

    def release(self):
        for res in self._gl:
            res.release()
        self._gl = []


SOFTWARE_GL_RENDERERS = ("llvmpipe", "softpipe", "swrast", "software")


def choose_backend():
    """The backend ``"auto"`` means: ``$XDRR_DRR_BACKEND`` if set; ``"gl"`` when EGL gives a hardware GPU;
    else ``"cpu"`` when the C rasteriser builds (faster than Mesa's llvmpipe); else ``"gl"`` on llvmpipe."""
    import os

    from . import cpu_raster

    forced = os.environ.get("XDRR_DRR_BACKEND", "").strip().lower()
    if forced:
        return forced
    try:
        from .gl_context import renderer_name

        if not any(word in renderer_name().lower() for word in SOFTWARE_GL_RENDERERS):
            return "gl"
    except Exception:  # noqa: BLE001 - no usable EGL at all: the CPU rasteriser is the only option
        return "cpu"
    return "cpu" if cpu_raster.available() else "gl"


class MeshDRRRenderer:
    """Renders two-layer meshes into DRRs for a set of views (all the same width/height).

    ``backend``: ``"gl"`` (the shared EGL context: instanced layered drawing, see the module doc), ``"cpu"``
    (the C rasteriser of :mod:`xdrr_ros.drr.cpu_raster`, same conventions, several threads; 3-6x less CPU per
    DRR than llvmpipe here, no EGL needed) or ``"auto"`` (:func:`choose_backend`: a hardware GPU's EGL first).
    ``near_mm``: geometry closer to the source than this (along the principal axis, mm) raises
    :class:`GeometryBehindSourceError`. ``max_layers`` (GL): most (pose, view, channel) images per draw; larger
    batches are split into chunks (each one readback). ``threads`` (cpu): worker threads (default: CPUs).
    Not thread-safe: use one renderer per thread.
    """

    def __init__(self, views, *, backend="auto", near_mm=1.0, max_layers=256, threads=None, ctx=None):
        if backend == "auto":
            backend = choose_backend()
        if backend not in ("gl", "cpu"):
            raise ValueError(f"backend must be 'auto', 'gl' or 'cpu', got {backend!r}")
        self.backend = backend
        self.near_mm = float(near_mm)
        self.threads = threads
        self._objects: dict[str, _Object] = {}
        self._targets: OrderedDict = OrderedDict()    # n_layers -> (texture array, framebuffer, host buffer)
        self.ctx = None
        if backend == "cpu":
            from . import cpu_raster
            from .gl_context import raise_malloc_thresholds

            cpu_raster.library()                      # build now: fail early with RasterUnavailable
            raise_malloc_thresholds()                 # reuse freed output buffers instead of fresh mmaps
            self.max_layers = int(max_layers)
        else:
            import moderngl

            self._mgl = moderngl
            self.ctx = ctx if ctx is not None else shared_context()
            self.max_layers = int(min(max_layers, self.ctx.info["GL_MAX_ARRAY_TEXTURE_LAYERS"]))
            self.program = self.ctx.program(vertex_shader=shaders.VERTEX_SHADER,
                                            fragment_shader=shaders.FRAGMENT_SHADER)
            self.program["alpha_outer"].value = ALPHA_OUTER
            self.program["alpha_inner"].value = ALPHA_INNER
            self._u = {k: self.program[k] for k in ("n_outer", "n_views", "n_modes", "layer_base",
                                                    "layer_pose", "layer_view", "inst_base", "coef_base")}
            self._inst_buf = self.ctx.buffer(reserve=64 * 64)
            self._coef_buf = self.ctx.buffer(reserve=64 * 4)
        self.views = []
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
        if self.views and (self.views[0].width, self.views[0].height) != size:
            self._release_targets()
        old = {id(v): g for v, g in zip(self.views, getattr(self, "_g", []))}
        self.views = views
        self.width, self.height = size
        self._proj = np.stack([np.vstack([v.p, v.p[2:3]]) for v in views])           # (V, 4, 4)
        self._to_clip = np.stack([_clip_from_pixels(v.width, v.height) for v in views])
        self._depth_norm = np.array([np.linalg.norm(v.p[2, :3]) for v in views])    # w per mm of depth
        self._g = np.stack([old.get(id(v)) if id(v) in old else ray_length_per_depth(v).astype("f4")
                            for v in views])                                          # (V, H, W)

    def add_object(self, name, mesh, modes=None):
        """Upload a :class:`~xdrr_ros.anatomy.vertebra.TwoLayerMesh` (local frame, mm) under ``name``;
        ``modes`` (k, 2, N, 3): linear shape basis added as ``sum_k u_k modes[k]`` (outer, inner)."""
        if name in self._objects:
            self._objects.pop(name).release()
        if self.backend == "gl":
            self._objects[name] = _Object(mesh, modes, self.ctx, self.program)
        else:
            self._objects[name] = _Object(mesh, modes)

    def remove_object(self, name):
        self._objects.pop(name).release()

    @property
    def object_names(self):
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
        prepared = []
        n_poses = None
        for name, poses, coeffs in items:
            if name not in self._objects:
                raise KeyError(f"unknown object {name!r}; add it with add_object()")
            obj = self._objects[name]
            poses = np.asarray(poses, dtype=float)
            if poses.ndim == 2:
                poses = poses[None]
            if poses.ndim != 3 or poses.shape[1:] != (4, 4) or not np.all(np.isfinite(poses)):
                raise ValueError(f"poses must be finite (N, 4, 4), got shape {poses.shape}")
            if n_poses is None:
                n_poses = poses.shape[0]
            elif poses.shape[0] != n_poses:
                raise ValueError("all objects must have the same number of poses")
            coeffs = self._check_coefficients(obj, coeffs, poses.shape[0])
            inst = self._instances(obj, poses, coeffs)
            prepared.append((obj, inst, coeffs))
        n_views, n_ch = len(self.views), (len(items) if channels else 1)
        h, w = self.height, self.width
        if self.backend == "cpu":
            return self._render_cpu(prepared, n_poses, channels)
        prepared = [(obj, np.einsum("vij,nvjk->nvik", self._to_clip, inst), c) for obj, inst, c in prepared]
        out = np.empty((n_poses, n_views, n_ch, h, w), dtype="f4")
        per_pose = n_views * n_ch
        chunk = max(1, self.max_layers // per_pose)
        for a in range(0, n_poses, chunk):
            b = min(n_poses, a + chunk)
            self._draw_chunk(prepared, a, b, n_ch, out[a:b])
        return out if channels else out[:, :, 0]

    def _render_cpu(self, prepared, n_poses, channels):
        from . import cpu_raster

        n_views, h, w = len(self.views), self.height, self.width
        n_img = n_poses * n_views
        view_of = np.tile(np.arange(n_views, dtype=np.int32), n_poses)
        out = np.empty((n_poses, n_views, len(prepared) if channels else 1, h, w), dtype="f4")
        tmp = None
        for c, (obj, inst, coeffs) in enumerate(prepared):
            if len(prepared) == 1:
                dst = out.reshape(n_img, h, w)
            else:
                tmp = np.empty((n_img, h, w), dtype="f4") if tmp is None else tmp
                dst = tmp
            coefs = (np.repeat(coeffs, n_views, axis=0) if coeffs is not None
                     else np.zeros((n_img, 0)))
            modes = obj.modes if coeffs is not None else obj.modes[:0]
            status = cpu_raster.raster(inst.reshape(n_img, 4, 4), view_of, obj.base, modes, coefs, obj.faces,
                                       obj.n_outer_faces, ALPHA_OUTER, ALPHA_INNER, self._g, dst,
                                       threads=self.threads)
            if status == 3:
                raise GeometryBehindSourceError("geometry at or behind the source")
            if status == 1:
                raise ValueError("geometry projects more than 2**20 pixels from the image origin")
            if status != 0:
                raise RuntimeError(f"cpu rasteriser failed with status {status}")
            if dst is tmp:
                if channels:
                    out[:, :, c] = tmp.reshape(n_poses, n_views, h, w)
                elif c == 0:
                    out[:, :, 0] = tmp.reshape(n_poses, n_views, h, w)
                else:
                    out[:, :, 0] += tmp.reshape(n_poses, n_views, h, w)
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

    def _target(self, n_layers):
        t = self._targets.get(n_layers)
        if t is None:
            tex = self.ctx.texture_array((self.width, self.height, n_layers), 1, dtype="f4")
            fbo = self.ctx.framebuffer(color_attachments=[tex])
            host = np.empty((n_layers, self.height, self.width), dtype="f4")
            t = self._targets[n_layers] = (tex, fbo, host)
            while len(self._targets) > 4:
                _, (otex, ofbo, _) = self._targets.popitem(last=False)
                ofbo.release()
                otex.release()
        else:
            self._targets.move_to_end(n_layers)
        return t

    def _release_targets(self):
        for tex, fbo, _ in self._targets.values():
            fbo.release()
            tex.release()
        self._targets.clear()

    @staticmethod
    def _fill(buf, data):
        data = np.ascontiguousarray(data, dtype="f4")
        if data.nbytes > buf.size:
            buf.orphan(max(data.nbytes, 2 * buf.size))
        buf.write(data.tobytes() if data.nbytes else b"")

    def _draw_chunk(self, prepared, a, b, n_ch, out):
        mgl, ctx = self._mgl, self.ctx
        n, n_views = b - a, len(self.views)
        tex, fbo, host = self._target(n * n_views * n_ch)
        fbo.use()
        ctx.enable_only(mgl.BLEND)
        ctx.blend_func = mgl.ONE, mgl.ONE
        ctx.blend_equation = mgl.FUNC_ADD
        ctx.front_face = "cw"        # v points down: faces toward the source wind clockwise on screen
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        u = self._u
        u["n_views"].value = n_views
        u["layer_pose"].value = n_views * n_ch
        u["layer_view"].value = n_ch
        # All objects' instance rows (and coefficients) go into one buffer write each, before any draw.
        self._fill(self._inst_buf, np.concatenate([inst[a:b].reshape(-1, 4) for _, inst, _ in prepared]))
        coefs = [c[a:b].reshape(-1) for _, _, c in prepared if c is not None]
        if coefs:
            self._fill(self._coef_buf, np.concatenate(coefs))
        self._inst_buf.bind_to_storage_buffer(0)
        self._coef_buf.bind_to_storage_buffer(2)
        inst_base = coef_base = 0
        for c, (obj, _, coeffs) in enumerate(prepared):
            obj.modes_buf.bind_to_storage_buffer(1)
            u["n_outer"].value = obj.n_outer
            u["n_modes"].value = obj.n_modes if coeffs is not None else 0
            u["layer_base"].value = c if n_ch > 1 else 0
            u["inst_base"].value = inst_base
            u["coef_base"].value = coef_base
            obj.vao.render(mgl.TRIANGLES, instances=n * n_views)
            inst_base += n * n_views
            if coeffs is not None:
                coef_base += n * obj.n_modes
        tex.read_into(host)
        np.multiply(host.reshape(n, n_views, n_ch, self.height, self.width), self._g[None, :, None],
                    out=out)

    def release(self):
        """Free the GPU resources (the shared context stays)."""
        for obj in self._objects.values():
            obj.release()
        self._objects.clear()
        if self.backend == "gl":
            self._release_targets()
            self._inst_buf.release()
            self._coef_buf.release()
            self.program.release()
