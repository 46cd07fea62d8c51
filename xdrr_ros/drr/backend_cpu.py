# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The renderer's ``cpu`` backend: the C rasteriser (:mod:`xdrr_ros.drr.cpu_raster`) on a thread pool."""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from . import cpu_raster
from .gl_context import raise_malloc_thresholds


class CPUBackend:
    """Renders with ``raster.c``; ``threads`` workers (default: the CPUs) in one pool per backend."""

    name = "cpu"

    def __init__(self, alphas, threads=None):
        cpu_raster.library()                      # fail early with RasterUnavailable
        raise_malloc_thresholds()                 # reuse freed output buffers instead of fresh mmaps
        self.alphas = alphas
        self.threads = cpu_raster.default_threads() if threads is None else max(1, int(threads))
        self._pool = (ThreadPoolExecutor(max_workers=self.threads, thread_name_prefix="xdrr-raster")
                      if self.threads > 1 else None)

    def add_object(self, obj):
        """Nothing to upload: the rasteriser reads the object's CPU arrays."""

    def release_object(self, obj):
        """Nothing to free."""

    def resize(self):
        """Nothing is sized by the views."""

    def draw(self, prepared, g, out):
        """Fill ``out`` (N, V, C, H, W): C = len(prepared) (channels) or 1 (their sum)."""
        n_poses, n_views, n_ch, h, w = out.shape
        n_img = n_poses * n_views
        view_of = np.tile(np.arange(n_views, dtype=np.int32), n_poses)
        single = len(prepared) == 1
        tmp = None if single else np.empty((n_img, h, w), dtype="f4")
        for c, (obj, inst, coeffs) in enumerate(prepared):
            dst = out.reshape(n_img, h, w) if single else tmp
            base, modes, coefs = _shaped(obj, coeffs, n_views, n_img)
            cpu_raster.raster(inst.reshape(n_img, 4, 4), view_of, base, modes, coefs, obj.faces,
                              obj.n_outer_faces, self.alphas, g, dst, pool=self._pool, threads=self.threads)
            if single:
                continue
            images = tmp.reshape(n_poses, n_views, h, w)
            if n_ch > 1 or c == 0:
                out[:, :, c if n_ch > 1 else 0] = images
            else:
                out[:, :, 0] += images

    def release(self):
        """Stop the worker threads."""
        if self._pool is not None:
            self._pool.shutdown(wait=False)
            self._pool = None


def _shaped(obj, coeffs, n_views, n_img):
    """(base vertices, modes, per-image coefficients) for the rasteriser; one shape for the whole batch (a fit
    at a fixed shape) is applied to the base once instead of per image."""
    if coeffs is None:
        return obj.base, obj.modes[:0], np.zeros((n_img, 0))
    if np.all(coeffs == coeffs[:1]):
        return obj.base + np.tensordot(coeffs[0], obj.modes, axes=1), obj.modes[:0], np.zeros((n_img, 0))
    return obj.base, obj.modes, np.repeat(coeffs, n_views, axis=0)
