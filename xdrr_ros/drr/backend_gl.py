# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The renderer's ``gl`` backend: instanced layered drawing on the shared EGL/OpenGL context (shaders.py)."""
from __future__ import annotations

from collections import OrderedDict

import numpy as np

from . import shaders
from .gl_context import shared_context


def clip_from_pixels(width, height):
    """4x4 acting on rows (u*w, v*w, w, w - w_ref) -> (clip_x, clip_y, clip_w, w - w_ref): pixel centres exact,
    ``x_ndc = (2u + 1) / W - 1``, ``y_ndc = (2v + 1) / H - 1`` (so the first row read back is v = 0)."""
    return np.array([[2.0 / width, 0.0, 1.0 / width - 1.0, 0.0],
                     [0.0, 2.0 / height, 1.0 / height - 1.0, 0.0],
                     [0.0, 0.0, 1.0, 0.0],
                     [0.0, 0.0, 0.0, 1.0]])


class _GLMesh:
    """An object's vertex, index and shape-mode buffers."""

    def __init__(self, ctx, program, obj):
        self.vbo = ctx.buffer(obj.base.astype("f4").tobytes())
        self.ibo = ctx.buffer(obj.faces.astype("u4").tobytes())
        self.vao = ctx.vertex_array(program, [(self.vbo, "3f", "in_pos")], index_buffer=self.ibo,
                                    index_element_size=4)
        padded = np.zeros((max(obj.n_modes, 1), obj.base.shape[0], 4), dtype="f4")
        padded[: obj.n_modes, :, :3] = obj.modes
        self.modes_buf = ctx.buffer(padded.tobytes())

    def release(self):
        for res in (self.vao, self.vbo, self.ibo, self.modes_buf):
            res.release()


class GLBackend:
    """Renders on ``ctx`` (default: the shared EGL context); ``max_layers``: most (pose, view, channel)
    images per draw, larger batches are split into chunks (one readback each)."""

    name = "gl"

    def __init__(self, alphas, max_layers=256, ctx=None):
        import moderngl

        self._mgl = moderngl
        self.ctx = ctx if ctx is not None else shared_context()
        self.max_layers = int(min(max_layers, self.ctx.info["GL_MAX_ARRAY_TEXTURE_LAYERS"]))
        self.program = self.ctx.program(vertex_shader=shaders.VERTEX_SHADER, fragment_shader=shaders.FRAGMENT_SHADER)
        self.program["alpha_outer"].value, self.program["alpha_inner"].value = alphas
        self._u = {k: self.program[k] for k in ("n_outer", "n_views", "n_modes", "layer_base", "layer_pose",
                                                "layer_view", "inst_base", "coef_base")}
        self._inst_buf = self.ctx.buffer(reserve=64 * 64)
        self._coef_buf = self.ctx.buffer(reserve=64 * 4)
        self._meshes = {}                          # id(object) -> _GLMesh
        self._targets = OrderedDict()              # n_layers -> (texture array, framebuffer, host buffer)

    def add_object(self, obj):
        """Upload the object's buffers."""
        self._meshes[id(obj)] = _GLMesh(self.ctx, self.program, obj)

    def release_object(self, obj):
        """Free the object's buffers."""
        self._meshes.pop(id(obj)).release()

    def resize(self):
        """The image size changed: drop the render targets."""
        for tex, fbo, _ in self._targets.values():
            fbo.release()
            tex.release()
        self._targets.clear()

    def draw(self, prepared, g, out):
        """Fill ``out`` (N, V, C, H, W): C = len(prepared) (channels) or 1 (their sum)."""
        n_poses, n_views, n_ch, h, w = out.shape
        to_clip = clip_from_pixels(w, h)
        prepared = [(obj, np.einsum("ij,nvjk->nvik", to_clip, inst), c) for obj, inst, c in prepared]
        chunk = max(1, self.max_layers // (n_views * n_ch))
        for a in range(0, n_poses, chunk):
            b = min(n_poses, a + chunk)
            self._draw_chunk(prepared, a, b, g, out[a:b])

    def _target(self, n_layers, width, height):
        t = self._targets.get(n_layers)
        if t is None:
            tex = self.ctx.texture_array((width, height, n_layers), 1, dtype="f4")
            fbo = self.ctx.framebuffer(color_attachments=[tex])
            host = np.empty((n_layers, height, width), dtype="f4")
            t = self._targets[n_layers] = (tex, fbo, host)
            while len(self._targets) > 4:
                _, (otex, ofbo, _) = self._targets.popitem(last=False)
                ofbo.release()
                otex.release()
        else:
            self._targets.move_to_end(n_layers)
        return t

    @staticmethod
    def _fill(buf, data):
        data = np.ascontiguousarray(data, dtype="f4")
        if data.nbytes > buf.size:
            buf.orphan(max(data.nbytes, 2 * buf.size))
        buf.write(data.tobytes() if data.nbytes else b"")

    def _set_state(self, fbo, n_views, n_ch):
        mgl, u = self._mgl, self._u
        fbo.use()
        self.ctx.enable_only(mgl.BLEND)
        self.ctx.blend_func = mgl.ONE, mgl.ONE
        self.ctx.blend_equation = mgl.FUNC_ADD
        self.ctx.front_face = "cw"        # v points down: faces toward the source wind clockwise on screen
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        u["n_views"].value = n_views
        u["layer_pose"].value = n_views * n_ch
        u["layer_view"].value = n_ch

    def _draw_chunk(self, prepared, a, b, g, out):
        n, n_views, n_ch, h, w = out.shape
        tex, fbo, host = self._target(n * n_views * n_ch, w, h)
        self._set_state(fbo, n_views, n_ch)
        # All objects' instance rows (and coefficients) go into one buffer write each, before any draw.
        self._fill(self._inst_buf, np.concatenate([inst[a:b].reshape(-1, 4) for _, inst, _ in prepared]))
        coefs = [c[a:b].reshape(-1) for _, _, c in prepared if c is not None]
        if coefs:
            self._fill(self._coef_buf, np.concatenate(coefs))
        self._inst_buf.bind_to_storage_buffer(0)
        self._coef_buf.bind_to_storage_buffer(2)
        u, inst_base, coef_base = self._u, 0, 0
        for c, (obj, _, coeffs) in enumerate(prepared):
            mesh = self._meshes[id(obj)]
            mesh.modes_buf.bind_to_storage_buffer(1)
            u["n_outer"].value = obj.n_outer
            u["n_modes"].value = obj.n_modes if coeffs is not None else 0
            u["layer_base"].value = c if n_ch > 1 else 0
            u["inst_base"].value = inst_base
            u["coef_base"].value = coef_base
            mesh.vao.render(self._mgl.TRIANGLES, instances=n * n_views)
            inst_base += n * n_views
            if coeffs is not None:
                coef_base += n * obj.n_modes
        tex.read_into(host)
        np.multiply(host.reshape(n, n_views, n_ch, h, w), g[None, :, None], out=out)

    def release(self):
        """Free the GPU resources (the shared context stays)."""
        for mesh in self._meshes.values():
            mesh.release()
        self._meshes.clear()
        self.resize()
        self._inst_buf.release()
        self._coef_buf.release()
        self.program.release()
