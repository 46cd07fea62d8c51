# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""One headless OpenGL 4.5 context per process through EGL (Mesa llvmpipe on CPU, the vendor's EGL on a GPU).

llvmpipe maps fresh memory for every draw; raising glibc's mmap/trim thresholds once per process keeps those
pages and roughly halves the time per DRR (measured on this machine, see platform notes).
"""
from __future__ import annotations

import ctypes
import ctypes.util
import threading

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_EGL_EXTENSIONS = 0x3055
_EGL_SOFTWARE_DEVICE = "EGL_MESA_device_software"
_lock = threading.Lock()
_context = None


def raise_malloc_thresholds():
    """Raise glibc's mmap / trim thresholds (64 MiB / 256 MiB) once; True when both took effect."""
    libc_name = ctypes.util.find_library("c")
    if not libc_name:
        return False
    libc = ctypes.CDLL(libc_name)
    if not hasattr(libc, "mallopt"):
        return False
    ok_mmap = libc.mallopt(_M_MMAP_THRESHOLD, 64 * 1024 * 1024)
    ok_trim = libc.mallopt(_M_TRIM_THRESHOLD, 256 * 1024 * 1024)
    return bool(ok_mmap and ok_trim)


def shared_context():
    """The process-wide moderngl context (created on first use; GL 4.5 core through EGL)."""
    global _context
    with _lock:
        if _context is None:
            import moderngl

            raise_malloc_thresholds()
            _context = moderngl.create_standalone_context(backend="egl", require=450)
        return _context


def renderer_name():
    """GL_RENDERER of the shared context, e.g. 'llvmpipe (LLVM 15.0.6, 256 bits)'."""
    return shared_context().info["GL_RENDERER"]


def egl_device_extensions():
    """Extension strings of the EGL devices (EGL_EXT_device_enumeration), one per device, asked without
    creating a display or a context; [] when libEGL or the extension is missing."""
    name = ctypes.util.find_library("EGL") or "libEGL.so.1"
    try:
        egl = ctypes.CDLL(name)
    except OSError:
        return []
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    query_addr = egl.eglGetProcAddress(b"eglQueryDevicesEXT")
    string_addr = egl.eglGetProcAddress(b"eglQueryDeviceStringEXT")
    if not query_addr or not string_addr:
        return []
    query = ctypes.CFUNCTYPE(ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p),
                             ctypes.POINTER(ctypes.c_int))(query_addr)
    string = ctypes.CFUNCTYPE(ctypes.c_char_p, ctypes.c_void_p, ctypes.c_int)(string_addr)
    n = ctypes.c_int(0)
    if not query(0, None, ctypes.byref(n)) or n.value <= 0:
        return []
    devices = (ctypes.c_void_p * n.value)()
    if not query(n.value, devices, ctypes.byref(n)):
        return []
    return [(string(d, _EGL_EXTENSIONS) or b"").decode() for d in devices[:n.value]]


def hardware_gpu():
    """Whether EGL lists a device that is not Mesa's software rasteriser (no context is created)."""
    return any(_EGL_SOFTWARE_DEVICE not in ext.split() for ext in egl_device_extensions())
