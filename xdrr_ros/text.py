# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Short renderings of untrusted strings for error messages: a 10 kB label, encoding or frame id from a
message must not flood the log nor the ``/diagnostics`` topic."""
from __future__ import annotations

#: Characters of an untrusted string kept in a message.
MAX_SHOWN = 40


def shown(text, limit: int = MAX_SHOWN, quoted: bool = True) -> str:
    """``repr(text)`` (``quoted``) or the text itself; a longer string is cut to ``limit`` characters and its
    length given."""
    s = str(text)
    cut = s if len(s) <= limit else s[:limit]
    out = repr(cut) if quoted else cut
    return out if cut is s else f"{out}... ({len(s)} characters)"
