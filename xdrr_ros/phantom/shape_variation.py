# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Seeded anatomical variation of one vertebra: a smooth displacement field local to the vertebra, so that
phantom variants carry vertebra shapes other than the CT's own (and held-out variants shapes the translator
never saw).

The field acts in the vertebra's LOCAL frame (mm; X anterior, Y left, Z cranial, origin at the body centre):

    D(x) = x + (S - I) x + wedge(x) + sum_j a_j exp(-|x - c_j|^2 / (2 rho^2))

* ``S = diag(1 + e_x, 1 + e_y, 1 + e_z)``: body depth / width / height changes, e ~ N(0, cv) clipped at 2 SD,
  cv = 6 % (depth, width) and 5 % (height): the order of the inter-subject coefficients of variation of
  vertebral body dimensions in Panjabi et al. (Spine 1991;16:888-901, 1992;17:299-306);
* ``wedge``: anterior-posterior height difference, z -> z (1 + w x / 20 mm), w ~ N(0, 0.04) (a few degrees of
  wedging, as in scoliotic and kyphotic vertebrae);
* local bumps: ``n_bumps`` Gaussian bumps centred on random surface points, radius ``rho`` = 8 mm, amplitude
  per axis N(0, ``bump_mm`` = 1.0 mm): process lengths, endplate relief, pedicle shape.

It is deliberately NOT drawn from the registration's MLS/PCA shape model (``anatomy/shape_model.py``), so
fitting that model cannot reproduce the truth exactly. The map is applied to the mesh (both layers) and the
landmarks alike (:func:`deform_model`); volumes use the inverse (:meth:`ShapeVariation.inverse`, fixed-point
iteration, exact to < 1e-3 mm for these amplitudes).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..anatomy.vertebra import TwoLayerMesh, VertebraModel
from ..geometry.pose import apply_transform
from ..geometry.vertebra_frame import vertebra_frame

WEDGE_LENGTH_MM = 20.0


@dataclass(frozen=True)
class ShapeVariation:
    """Parameters of one vertebra's displacement field (see module doc)."""

    axis_scale: np.ndarray      # (3,) 1 + e per local axis
    wedge: float
    centres: np.ndarray         # (n, 3) local mm
    amplitudes: np.ndarray      # (n, 3) mm
    radius_mm: float

    def displacement(self, x):
        """D(x) - x for local points (n, 3) mm."""
        x = np.asarray(x, float)
        d = x * (self.axis_scale - 1.0)
        d[:, 2] += x[:, 2] * self.wedge * x[:, 0] / WEDGE_LENGTH_MM
        if len(self.centres):
            c = self.centres
            r2 = (x * x).sum(1)[:, None] + (c * c).sum(1)[None] - 2.0 * x @ c.T
            d += np.exp(-0.5 / self.radius_mm ** 2 * r2) @ self.amplitudes
        return d

    def __call__(self, x):
        """D(x) for local points (n, 3) mm."""
        return np.asarray(x, float) + self.displacement(x)

    def inverse(self, y, iterations=4):
        """D^-1(y) by the fixed-point iteration x <- y - (D(x) - x)."""
        y = np.asarray(y, float)
        x = y.copy()
        for _ in range(iterations):
            x = y - self.displacement(x)
        return x


def random_shape_variation(surface_points, rng, amplitude=1.0, cv=(0.06, 0.06, 0.05), wedge_sd=0.04,
                           n_bumps=6, bump_mm=1.0, radius_mm=8.0):
    """A seeded :class:`ShapeVariation` for a vertebra whose local outer surface is ``surface_points``;
    ``amplitude`` scales every SD (1.0: the published variation)."""
    cv = amplitude * np.asarray(cv, float)
    wedge_sd, bump_mm = amplitude * wedge_sd, amplitude * bump_mm
    e = np.clip(rng.normal(0.0, cv), -2 * cv, 2 * cv)
    wedge = float(np.clip(rng.normal(0.0, wedge_sd), -2 * wedge_sd, 2 * wedge_sd))
    pts = np.asarray(surface_points, float)
    centres = pts[rng.choice(len(pts), size=n_bumps, replace=False)] if n_bumps else np.zeros((0, 3))
    amplitudes = np.clip(rng.normal(0.0, bump_mm, (n_bumps, 3)), -2 * bump_mm, 2 * bump_mm)
    return ShapeVariation(1.0 + e, wedge, centres, amplitudes, float(radius_mm))


def identity_variation():
    """The field D(x) = x."""
    return ShapeVariation(np.ones(3), 0.0, np.zeros((0, 3)), np.zeros((0, 3)), 1.0)


def deform_model(model, variation):
    """The VertebraModel deformed by ``variation`` (applied in its local frame), re-framed from its deformed
    landmarks (Eq. 6-8), so the result is again a model in its own local frame with a world pose.
    Returns (model, frame change F: new local -> old local)."""
    outer, inner = variation(model.mesh.outer), variation(model.mesh.inner)
    landmarks = variation(model.landmarks_local)
    frame = vertebra_frame(landmarks)
    to_new = np.linalg.inv(frame)
    mesh = TwoLayerMesh(apply_transform(to_new, outer), apply_transform(to_new, inner), model.mesh.faces,
                        model.mesh.thickness)
    return VertebraModel(model.label, mesh, apply_transform(to_new, landmarks), model.pose @ frame,
                         model.shape_coefficients), frame
