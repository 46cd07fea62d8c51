# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Peak resident memory of one call (Linux): ``VmHWM`` of ``/proc/self/status``, reset before the call by
writing ``5`` to ``/proc/self/clear_refs`` (which resets ``resource.getrusage``'s ``ru_maxrss`` too, so
that no longer gives the process's lifetime peak once this is used)."""
from __future__ import annotations

STATUS = "/proc/self/status"
CLEAR_REFS = "/proc/self/clear_refs"


def status_bytes(field: str) -> int:
    """A memory field of ``/proc/self/status`` (``VmRSS``, ``VmHWM``, ...) in bytes."""
    with open(STATUS, encoding="ascii") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1]) * 1024
    raise KeyError(field)


def can_reset_peak() -> bool:
    """True where the peak (``VmHWM``) can be reset, so :func:`peak_increase` measures one call."""
    try:
        reset_peak()
        return True
    except OSError:
        return False


def reset_peak():
    """Reset ``VmHWM`` to the current resident size."""
    with open(CLEAR_REFS, "w", encoding="ascii") as f:
        f.write("5")


def peak_increase(fn):
    """Run ``fn()``; returns (its result, the peak resident size during the call minus the resident size
    before it, in bytes)."""
    reset_peak()
    before = status_bytes("VmRSS")
    result = fn()
    return result, max(0, status_bytes("VmHWM") - before)
