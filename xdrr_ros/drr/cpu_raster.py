# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Loader of the C rasteriser ``raster.c`` (the renderer's ``cpu`` backend): compiled once with the system C
compiler (``$CC``, cc, gcc or clang; ``-O3``, plus ``-mavx2 -mfma`` where the CPU has them) into
``xdrr_ros.cache_dir()/drr`` (keyed by a hash of the source and flags), called through ctypes from a small thread
pool (ctypes releases the GIL; each thread renders a share of the images).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np

_SOURCE = pathlib.Path(__file__).with_name("raster.c")
_FLAGS = ["-O3", "-fno-math-errno", "-fPIC", "-shared"]
# The 4-wide pixel loop (GCC vector extensions) runs ~1.8x faster with AVX2 than with the SSE2 baseline.
_SIMD_FLAGS = ["-mavx2", "-mfma"]
_lock = threading.Lock()
_lib = None
_error = None
_pool = None
_pool_size = 0


class RasterUnavailable(RuntimeError):
    """No C compiler, or the rasteriser failed to build or load."""


def _compiler():
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def _cpu_has_avx2():
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("flags"):
                    flags = set(line.split(":", 1)[1].split())
                    return {"avx2", "fma"} <= flags
    except OSError:
        pass
    return False


def build_flags():
    """Compiler flags used here (AVX2 + FMA where /proc/cpuinfo lists them)."""
    return _FLAGS + (_SIMD_FLAGS if _cpu_has_avx2() else [])


def _build():
    from .. import cache_dir

    src = _SOURCE.read_bytes()
    cc = _compiler()
    if cc is None:
        raise RasterUnavailable("no C compiler (cc/gcc/clang) on PATH")
    flags = build_flags()
    key = hashlib.sha256(src + " ".join(flags).encode() + sys.platform.encode()
                         + os.uname().machine.encode()).hexdigest()[:16]
    out_dir = cache_dir() / "drr"
    out_dir.mkdir(parents=True, exist_ok=True)
    so = out_dir / f"xdrr_raster_{key}.so"
    if not so.exists():
        with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
            tmp_so = pathlib.Path(tmp) / so.name
            res = subprocess.run([cc, *flags, "-o", str(tmp_so), str(_SOURCE), "-lm"], capture_output=True,
                                 text=True)
            if res.returncode != 0:
                raise RasterUnavailable(f"building raster.c failed: {res.stderr.strip()[:500]}")
            os.replace(tmp_so, so)                                  # atomic: concurrent builders are fine
        for old in out_dir.glob("xdrr_raster_*.so"):                # builds of older sources / other flags
            if old != so:
                try:
                    old.unlink()
                except OSError:
                    pass
    lib = ctypes.CDLL(str(so))
    fn = lib.xdrr_raster
    p = ctypes.c_void_p
    fn.argtypes = [ctypes.c_int, p, p, ctypes.c_int, p, ctypes.c_int, p, p, ctypes.c_int, p, ctypes.c_int,
                   ctypes.c_double, ctypes.c_double, ctypes.c_int, ctypes.c_int, p, p]
    fn.restype = ctypes.c_int
    return lib


def library():
    """The loaded ctypes library (built on first use); raises :class:`RasterUnavailable`."""
    global _lib, _error
    with _lock:
        if _lib is None and _error is None:
            try:
                _lib = _build()
            except (OSError, RasterUnavailable) as exc:
                _error = RasterUnavailable(str(exc))
        if _lib is None:
            raise _error
        return _lib


def available():
    try:
        library()
        return True
    except RasterUnavailable:
        return False


def default_threads():
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _executor(n):
    global _pool, _pool_size
    with _lock:
        if _pool is None or _pool_size != n:
            if _pool is not None:
                _pool.shutdown(wait=False)
            _pool = ThreadPoolExecutor(max_workers=n, thread_name_prefix="xdrr-raster")
            _pool_size = n
        return _pool


def _ptr(a):
    return a.ctypes.data_as(ctypes.c_void_p)


def raster(rows, view_of, base, modes, coefs, faces, n_outer_faces, alpha_outer, alpha_inner, g, out,
           threads=None):
    """Render images into ``out`` (n, H, W) float32.

    rows (n, 4, 4) float64: u*w, v*w, w and w - w_ref rows on local homogeneous points; view_of (n,) int32:
    index into ``g`` (V, H, W) float32; base (nv, 3) float64; modes (k, nv, 3) float64; coefs (n, k) float64;
    faces (nf, 3) int32. Returns the C status (0 ok, 1 coordinates too large, 2 out of memory, 3 w <= 0)."""
    lib = library()
    n = rows.shape[0]
    h, w = g.shape[1:]
    k = modes.shape[0]
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    view_of = np.ascontiguousarray(view_of, dtype=np.int32)
    coefs = np.ascontiguousarray(coefs if k else np.zeros((n, 1)), dtype=np.float64)
    assert out.dtype == np.float32 and out.flags.c_contiguous and out.shape == (n, h, w)
    threads = default_threads() if threads is None else max(1, int(threads))
    parts = np.array_split(np.arange(n), min(threads, n)) if n else []

    def work(idx):
        a, b = int(idx[0]), int(idx[-1]) + 1
        return lib.xdrr_raster(b - a, _ptr(rows[a:b]), _ptr(view_of[a:b]), base.shape[0], _ptr(base), k,
                               _ptr(modes), _ptr(coefs[a:b]), faces.shape[0], _ptr(faces), int(n_outer_faces),
                               float(alpha_outer), float(alpha_inner), w, h, _ptr(g), _ptr(out[a:b]))

    if len(parts) <= 1:
        return max([work(p) for p in parts], default=0)
    return max(_executor(len(parts)).map(work, parts))
