# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Errors of the DRR renderer shared by its backends."""


class GeometryBehindSourceError(ValueError):
    """Part of an object lies at or behind the X-ray source (depth below ``near_mm``) in some view."""
