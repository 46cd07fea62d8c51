# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Loader of the C rasteriser ``raster.c`` (the renderer's ``cpu`` backend).

``raster.c`` is compiled at install time into the extension file ``xdrr_ros/drr/_raster*.so`` (setup.py:
``pip install``, ``colcon build``, or ``python setup.py build_ext --inplace`` in a checkout) and called
through ctypes, which releases the GIL, so several threads can each render a share of the images.
"""
from __future__ import annotations

import ctypes
import enum
import importlib.util
import os
import threading

import numpy as np

from .errors import GeometryBehindSourceError

EXTENSION = f"{__package__}._raster"
_lock = threading.Lock()
_lib = None
_error = None


class RasterUnavailable(RuntimeError):
    """The rasteriser extension was not built (no C compiler at install time) or does not load."""


class RasterStatus(enum.IntEnum):
    """Return codes of ``xdrr_raster`` (``enum xdrr_raster_status`` in raster.h)."""

    OK = 0
    COORDINATES_TOO_LARGE = 1
    OUT_OF_MEMORY = 2
    BEHIND_SOURCE = 3


def extension_path():
    """Path of the built extension, or None."""
    spec = importlib.util.find_spec(EXTENSION)
    return None if spec is None else spec.origin


def _load():
    path = extension_path()
    if path is None:
        raise RasterUnavailable(f"{EXTENSION} is not built: install the package (pip install / colcon build) or run "
                                "`python setup.py build_ext --inplace` with a C compiler present")
    fn = ctypes.CDLL(path).xdrr_raster
    p = ctypes.c_void_p
    fn.argtypes = [ctypes.c_int, p, p, ctypes.c_int, p, ctypes.c_int, p, p, ctypes.c_int, p, ctypes.c_int,
                   ctypes.c_double, ctypes.c_double, ctypes.c_int, ctypes.c_int, p, p]
    fn.restype = ctypes.c_int
    return fn


def library():
    """The ``xdrr_raster`` ctypes function (loaded once); raises :class:`RasterUnavailable`."""
    global _lib, _error
    with _lock:
        if _lib is None and _error is None:
            try:
                _lib = _load()
            except (OSError, RasterUnavailable) as exc:
                _error = RasterUnavailable(str(exc))
        if _lib is None:
            raise _error
        return _lib


def available():
    """Whether the extension loads."""
    try:
        library()
        return True
    except RasterUnavailable:
        return False


def default_threads():
    """CPUs this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def check_status(status):
    """Raise the Python error of a non-OK :class:`RasterStatus`."""
    status = RasterStatus(status)
    if status == RasterStatus.BEHIND_SOURCE:
        raise GeometryBehindSourceError("geometry at or behind the source")
    if status == RasterStatus.COORDINATES_TOO_LARGE:
        raise ValueError("geometry projects more than 2**20 pixels from the image origin")
    if status == RasterStatus.OUT_OF_MEMORY:
        raise MemoryError("cpu rasteriser: out of memory")


def _ptr(a):
    return a.ctypes.data_as(ctypes.c_void_p)


def raster(rows, view_of, base, modes, coefs, faces, n_outer_faces, alphas, g, out, pool=None, threads=1):
    """Render images into ``out`` (n, H, W) float32; raises on a non-OK status (:func:`check_status`).

    rows (n, 4, 4) float64: u*w, v*w, w and w - w_ref rows on local homogeneous points; view_of (n,) int32:
    index into ``g`` (V, H, W) float32; base (nv, 3) float64; modes (k, nv, 3) float64; coefs (n, k) float64;
    faces (nf, 3) int32 (the first ``n_outer_faces`` with ``alphas[0]``, the rest ``alphas[1]``). With a
    ``pool`` (ThreadPoolExecutor) the images are shared out over ``threads`` calls."""
    fn = library()
    n = rows.shape[0]
    h, w = g.shape[1:]
    k = modes.shape[0]
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    view_of = np.ascontiguousarray(view_of, dtype=np.int32)
    coefs = np.ascontiguousarray(coefs if k else np.zeros((n, 1)), dtype=np.float64)
    assert out.dtype == np.float32 and out.flags.c_contiguous and out.shape == (n, h, w)

    def work(idx):
        a, b = int(idx[0]), int(idx[-1]) + 1
        return fn(b - a, _ptr(rows[a:b]), _ptr(view_of[a:b]), base.shape[0], _ptr(base), k, _ptr(modes),
                  _ptr(coefs[a:b]), faces.shape[0], _ptr(faces), int(n_outer_faces), float(alphas[0]),
                  float(alphas[1]), w, h, _ptr(g), _ptr(out[a:b]))

    parts = np.array_split(np.arange(n), min(max(1, threads), n)) if n else []
    statuses = list(pool.map(work, parts)) if pool is not None and len(parts) > 1 else [work(p) for p in parts]
    check_status(max(statuses, default=RasterStatus.OK))       # the most severe code wins, as in one call
