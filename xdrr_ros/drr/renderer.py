# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Batched two-layer mesh DRR renderer (paper Eq. 2) on the shared headless EGL context.

Pixel value = sum over the ray's crossings of ``sign * alpha * |X(P) M_i|``, sign -1 entering (surface faces the
source), +1 leaving; alpha ``+1.0`` outer layer, ``-0.9`` inner layer.

How it is computed (see :mod:`xdrr_ros.drr.shaders`):

* For a view ``P = [M | p4]`` a world point X has ``X - S = w * M^-1 (u, v, 1)^T`` (S the source, ``w`` the third
  homogeneous coordinate), so its distance from the source is ``w * g(u, v)`` with ``g = |M^-1 (u, v, 1)|`` the
  same for every crossing of one pixel's ray. ``w`` is linear in world space: perspective-correct interpolation
  of it is exact. The fragments add up ``sign * alpha * (w - w_ref)`` (additive ONE/ONE blending into R32F, no
  depth test, no culling) and the CPU multiplies the sum by the per-view map ``g`` once (no square root per
  fragment). ``w_ref`` (depth of the object's bounding-box centre, per pose and view) keeps float32 accurate;
  it cancels because the signs of each closed layer sum to zero along any ray.
* The clip matrix is built straight from the 3x4 P: ``x_ndc = (2u + 1) / W - 1``, ``y_ndc = (2v + 1) / H - 1``,
  so pixel centres are sampled exactly and the first row read back is ``v = 0`` (array ``[v, u]``, v down).
  ``z_clip = 0``: no near/far clipping; geometry at or behind the source is detected on the CPU and raises
  :class:`GeometryBehindSourceError` (it would silently break the sum).
* Batches: one instanced draw per object renders every (pose, view) pair into its own layer of an R32F texture
  array (``gl_Layer`` from the vertex shader); shape modes are added in the vertex shader from a storage
  buffer with per-pose coefficients; one readback per call. Textures and buffers are pooled across calls.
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


def clip_matrix(view: ProjectionModel):
    """4x4 float64 rows (clip_x, clip_y, clip_z = 0, clip_w) acting on homogeneous world mm, pixel-exact."""
    p = np.asarray(view.p, dtype=float)
    w, h = view.width, view.height
    c = np.zeros((4, 4))
    c[0] = (2.0 / w) * p[0] + (1.0 / w - 1.0) * p[2]
    c[1] = (2.0 / h) * p[1] + (1.0 / h - 1.0) * p[2]
    c[3] = p[2]
    return c


def ray_length_per_depth(view: ProjectionModel):
    """(H, W) float64 map ``g(u, v) = |M^-1 (u, v, 1)|``: distance from the source per unit of ``w``."""
    u, v = np.meshgrid(np.arange(view.width, dtype=float), np.arange(view.height, dtype=float))
    uvw = np.stack([u, v, np.ones_like(u)], axis=-1)
    d = uvw @ np.linalg.inv(np.asarray(view.p, dtype=float)[:, :3]).T
    return np.linalg.norm(d, axis=-1)


class _Object:
    """GPU resources of one two-layer mesh (and its optional shape basis)."""

    def __init__(self, ctx, program, mesh, modes):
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
        self.n_outer = n
        self.base = np.concatenate([outer, inner])                     # (2N, 3) float64, local frame
        lo, hi = self.base.min(0), self.base.max(0)
        self.centre = 0.5 * (lo + hi)
        self.corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                                 for z in (lo[2], hi[2])])
        self.vbo = ctx.buffer(self.base.astype("f4").tobytes())
        idx = np.concatenate([faces, faces + n]).astype("u4")
        self.ibo = ctx.buffer(idx.tobytes())
        self.vao = ctx.vertex_array(program, [(self.vbo, "3f", "in_pos")], index_buffer=self.ibo,
                                    index_element_size=4)
        self.n_triangles = 2 * faces.shape[0]
        if modes is None:
            self.modes = np.zeros((0, 2 * n, 3))
            self.modes_buf = ctx.buffer(reserve=16)
        else:
            m = np.asarray(modes, dtype=float)
            if m.ndim != 4 or m.shape[1:] != (2, n, 3):
                raise ValueError(f"modes must be (k, 2, {n}, 3), got {m.shape}")
            self.modes = m.reshape(m.shape[0], 2 * n, 3)
            padded = np.zeros((m.shape[0], 2 * n, 4), dtype="f4")
            padded[..., :3] = self.modes
            self.modes_buf = ctx.buffer(padded.tobytes() if m.shape[0] else b"\0" * 16)
        self.n_modes = self.modes.shape[0]
        self.mode_norm = (np.linalg.norm(self.modes, axis=-1).max(axis=1) if self.n_modes
                          else np.zeros(0))

    def release(self):
        for res in (self.vao, self.vbo, self.ibo, self.modes_buf):
            res.release()


class MeshDRRRenderer:
    """Renders two-layer meshes into DRRs for a set of views (all the same width/height).

    ``near_mm``: geometry closer to the source than this (along the principal axis, mm) raises
    :class:`GeometryBehindSourceError`. ``max_layers``: most (pose, view, channel) images rendered per draw;
    larger batches are split into chunks (each chunk still one readback).
    """

    def __init__(self, views, *, near_mm=1.0, max_layers=256, ctx=None):
        import moderngl

        self._mgl = moderngl
        self.ctx = ctx if ctx is not None else shared_context()
        self.near_mm = float(near_mm)
        self.max_layers = int(min(max_layers, self.ctx.info["GL_MAX_ARRAY_TEXTURE_LAYERS"]))
        self.program = self.ctx.program(vertex_shader=shaders.VERTEX_SHADER,
                                        fragment_shader=shaders.FRAGMENT_SHADER)
        self.program["alpha_outer"].value = ALPHA_OUTER
        self.program["alpha_inner"].value = ALPHA_INNER
        self._u = {k: self.program[k] for k in ("n_outer", "n_views", "n_modes", "layer_base",
                                                "layer_pose", "layer_view", "inst_base", "coef_base")}
        self._objects: dict[str, _Object] = {}
        self._targets: OrderedDict = OrderedDict()    # n_layers -> (texture array, framebuffer, host buffer)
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
        self._clip = np.stack([clip_matrix(v) for v in views])                       # (V, 4, 4)
        self._depth_norm = np.array([np.linalg.norm(v.p[2, :3]) for v in views])    # w per mm of depth
        self._g = np.stack([old.get(id(v)) if id(v) in old else ray_length_per_depth(v).astype("f4")
                            for v in views])                                          # (V, H, W)

    def add_object(self, name, mesh, modes=None):
        """Upload a :class:`~xdrr_ros.anatomy.vertebra.TwoLayerMesh` (local frame, mm) under ``name``;
        ``modes`` (k, 2, N, 3): linear shape basis added as ``sum_k u_k modes[k]`` (outer, inner)."""
        if name in self._objects:
            self._objects.pop(name).release()
        self._objects[name] = _Object(self.ctx, self.program, mesh, modes)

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
        out = np.empty((n_poses, n_views, n_ch, h, w), dtype="f4")
        per_pose = n_views * n_ch
        chunk = max(1, self.max_layers // per_pose)
        for a in range(0, n_poses, chunk):
            b = min(n_poses, a + chunk)
            self._draw_chunk(prepared, a, b, n_ch, out[a:b])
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
        """Per (pose, view) rows (N, V, 4, 4) float64: clip_x, clip_y, clip_w, clip_w - w_ref; depth guard."""
        m = np.einsum("vij,njk->nvik", self._clip, poses)            # (N, V, 4, 4)
        rows = np.empty_like(m)
        rows[:, :, 0] = m[:, :, 0]
        rows[:, :, 1] = m[:, :, 1]
        rows[:, :, 2] = m[:, :, 3]
        rows[:, :, 3] = m[:, :, 3]
        rows[:, :, 3, 3] -= m[:, :, 3, :3] @ obj.centre + m[:, :, 3, 3]
        self._check_depth(obj, rows[:, :, 2], coeffs)
        return rows

    def _check_depth(self, obj, wrow, coeffs):
        """Raise if any vertex (shape modes included) has depth < near_mm in some view (conservative box test
        first, exact per-vertex test only where the box test fails)."""
        norm = self._depth_norm[None, :]
        depth = np.einsum("nvj,cj->nvc", wrow, obj.corners).min(-1) / norm            # (N, V)
        if coeffs is not None:
            slack = np.abs(coeffs) @ obj.mode_norm                                     # (N,)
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
        self._release_targets()
        self._inst_buf.release()
        self._coef_buf.release()
        self.program.release()
