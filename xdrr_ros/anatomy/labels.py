# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Vertebra labels, ordered cranial -> caudal everywhere in xdrr_ros."""
from __future__ import annotations

from ..text import shown

LEVELS = tuple([f"C{i}" for i in range(1, 8)] + [f"T{i}" for i in range(1, 13)]
               + [f"L{i}" for i in range(1, 6)] + ["S1"])


class UnknownVertebraError(ValueError):
    """A label that is not one of LEVELS."""


def level_index(label):
    """Position of a label in LEVELS (0 = C1); raises UnknownVertebraError."""
    try:
        return LEVELS.index(label)
    except ValueError:
        raise UnknownVertebraError(f"unknown vertebra label {shown(label)}; expected one of C1..C7, T1..T12, "
                                   "L1..L5, S1") from None


def neighbours(label):
    """(superior, inferior) neighbour labels; None past either end of the spine."""
    i = level_index(label)
    return (LEVELS[i - 1] if i > 0 else None, LEVELS[i + 1] if i + 1 < len(LEVELS) else None)


def sort_cranial_to_caudal(labels):
    """Labels sorted cranial -> caudal."""
    return sorted(labels, key=level_index)
