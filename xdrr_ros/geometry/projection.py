# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Pinhole projection of a calibrated X-ray view.

A view is a 3x4 matrix P mapping homogeneous world points (millimetres, frame ``xray_world``) to homogeneous
pixels: ``[u*w, v*w, w] = P @ [x, y, z, 1]``. Pixel convention as in OpenCV / ROS ``CameraInfo``: u grows to
the right (image column), v grows downwards (image row), the centre of the top-left pixel is (0, 0), so
``image[v, u]``. ``w > 0`` for points in front of the source. At the ROS boundary ``CameraInfo.p`` holds the
same matrix acting on metres (see :func:`ProjectionModel.from_camera_info` / :meth:`camera_info_p`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .units import projection_m_to_mm, projection_mm_to_m


#: The two views of a biplanar system, spelled as in the messages (``DrrPatch.view_name``, topic names).
VIEW_NAMES = ("pa", "lat")


class DegenerateProjectionError(ValueError):
    """A projection matrix that cannot describe an X-ray view (rank < 3, non-finite, source at infinity)."""


def _rq(m):
    """RQ decomposition of a 3x3 matrix with a positive-diagonal upper-triangular factor."""
    flip = np.flipud(np.eye(3))
    q, r = np.linalg.qr((flip @ m).T)
    r = flip @ r.T @ flip
    q = flip @ q.T
    signs = np.diag(np.sign(np.diag(r)))
    return r @ signs, signs @ q


@dataclass(frozen=True)
class ProjectionModel:
    """One calibrated view: ``p`` (3x4, world mm -> pixels) and the detector size in pixels."""

    p: np.ndarray
    width: int
    height: int

    def __post_init__(self):
        p = np.asarray(self.p, dtype=float)
        if p.shape != (3, 4) or not np.all(np.isfinite(p)):
            raise DegenerateProjectionError(f"P must be a finite 3x4 matrix, got shape {p.shape}")
        if np.linalg.matrix_rank(p[:, :3], tol=1e-9 * max(np.abs(p).max(), 1e-300)) < 3:
            raise DegenerateProjectionError("P[:, :3] is singular: the source would lie at infinity")
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise DegenerateProjectionError(f"detector size must be positive, got {self.width}x{self.height}")
        # Normalise the overall sign so that points in front of the source have w > 0.
        if np.linalg.det(p[:, :3]) < 0:
            p = -p
        p.setflags(write=False)
        object.__setattr__(self, "p", p)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    # --- construction ---------------------------------------------------------------------------------
    @classmethod
    def from_krt(cls, k, r, t, width, height):
        """P = K [R | t] with K intrinsics (pixels), R world->source rotation, t in mm."""
        k = np.asarray(k, dtype=float)
        rt = np.hstack([np.asarray(r, dtype=float), np.asarray(t, dtype=float).reshape(3, 1)])
        return cls(k @ rt, width, height)

    @classmethod
    def from_camera_info(cls, p_row_major_m, width, height):
        """From ``CameraInfo.p`` (12 numbers, row-major, acting on metres) and its width/height."""
        p_m = np.asarray(p_row_major_m, dtype=float).reshape(3, 4)
        return cls(projection_m_to_mm(p_m), width, height)

    def camera_info_p(self):
        """This projection as ``CameraInfo.p``: 12 row-major numbers acting on world points in metres."""
        return projection_mm_to_m(self.p).reshape(12)

    def krt(self):
        """Decompose into (K, R, t) with P proportional to K [R | t]: K upper triangular with positive
        diagonal and K[2, 2] = 1, R a proper rotation (world -> source frame), t in mm."""
        k, r = _rq(self.p[:, :3])  # det(P[:, :3]) > 0 and diag(K) > 0 make R proper
        t = np.linalg.solve(k, self.p[:, 3])
        return k / k[2, 2], r, t

    # --- geometry -------------------------------------------------------------------------------------
    @property
    def source_position(self):
        """X-ray source (camera centre) in world mm: the right null space of P."""
        return -np.linalg.solve(self.p[:, :3], self.p[:, 3])

    def project(self, points):
        """World points (..., 3) mm -> pixels (..., 2)."""
        h = self.homogeneous(points)
        return h[..., :2] / h[..., 2:3]

    def homogeneous(self, points):
        """World points (..., 3) -> homogeneous pixels (..., 3); the last coordinate is the depth w."""
        pts = np.asarray(points, dtype=float)
        return pts @ self.p[:, :3].T + self.p[:, 3]

    def pixel_rays(self, uv):
        """Pixels (..., 2) -> (source (3,), unit directions (..., 3)) of the rays through them, pointing away
        from the source."""
        uv = np.asarray(uv, dtype=float)
        uvw = np.concatenate([uv, np.ones(uv.shape[:-1] + (1,))], axis=-1)
        d = np.linalg.solve(self.p[:, :3], uvw.reshape(-1, 3).T).T.reshape(uvw.shape)
        return self.source_position, d / np.linalg.norm(d, axis=-1, keepdims=True)

    def with_patch_transform(self, a, width, height):
        """The view seen through a 3x3 pixel transform ``a`` (full image pixels -> patch pixels)."""
        return ProjectionModel(np.asarray(a, dtype=float) @ self.p, width, height)

    def principal_axis(self):
        """Unit vector from the source towards the detector along the optical axis (third row of P)."""
        axis = self.p[2, :3]
        return axis / np.linalg.norm(axis)
