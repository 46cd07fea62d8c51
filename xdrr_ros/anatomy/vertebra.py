# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The data a vertebra carries through the core: its two-layer mesh and landmarks in its local frame, and
its pose (local -> world, mm)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..geometry.pose import apply_transform


@dataclass
class TwoLayerMesh:
    """Paper Eq. 1: an external (periosteal) layer and an internal (endosteal) layer with the same faces.

    ``outer`` and ``inner`` are (N, 3) float64 vertices in mm; ``faces`` (M, 3) int32 wind counter-clockwise
    seen from outside (right-hand normals point outward) for both layers. ``thickness`` (N,) is the cortical
    thickness used to build ``inner`` from ``outer``.
    """

    outer: np.ndarray
    inner: np.ndarray
    faces: np.ndarray
    thickness: np.ndarray | None = None

    def transformed(self, t):
        """This mesh moved by a 4x4 transform (mm)."""
        return TwoLayerMesh(apply_transform(t, self.outer), apply_transform(t, self.inner), self.faces,
                            self.thickness)


@dataclass
class VertebraModel:
    """One vertebra: label, two-layer mesh and landmarks (4, 3) in the local frame (paper Eq. 6-8; origin at
    the body centre), pose local -> world (4x4 mm, may carry a uniform scale), shape coefficients."""

    label: str
    mesh: TwoLayerMesh
    landmarks_local: np.ndarray
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    shape_coefficients: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def landmarks_world(self):
        """Landmarks (4, 3) in world mm."""
        return apply_transform(self.pose, self.landmarks_local)

    def mesh_world(self):
        """The two-layer mesh in world mm."""
        return self.mesh.transformed(self.pose)
