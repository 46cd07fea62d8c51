# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Per-vertebra X-ray patches, the same geometry at training and at run time.

A patch is the square of :func:`xdrr_ros.geometry.patch.vertebra_patch_transform` (centred on the model's
projected body centre, side = the body's largest dimension dilated to take in both neighbours, turned upright
along the vertebra's projected axis for weights trained so; at run time the model is the *initial* one, off
by several mm) resampled to ``size`` x ``size``. The 3x3 transform A
(full-image pixels -> patch pixels) is kept with the patch: the registration's patch view is
``view.with_patch_transform(A, size, size)``, so a world point projects to the same patch pixel in the crop,
in the translator's output and in the registration's DRR.

Resampling is bilinear after a Gaussian pre-filter of sigma 0.4 / s full-image pixels where the patch
samples the image more coarsely (s < 1 patch pixel per full pixel), applied only around the patch.
"""
from __future__ import annotations

import numpy as np


def crop_patch(image, a, size):
    """``image`` (H, W) resampled into the (size, size) patch of the affine 3x3 ``a`` (full -> patch px);
    outside the image: edge values."""
    import cv2

    img = np.asarray(image, np.float32)
    a = np.asarray(a, float)
    s = float(np.sqrt(abs(np.linalg.det(a[:2, :2]))))
    corners = np.linalg.inv(a) @ np.array([[0, 0, 1], [size - 1, 0, 1], [0, size - 1, 1],
                                           [size - 1, size - 1, 1]], float).T
    corners = corners[:2] / corners[2]
    margin = 4 + int(np.ceil(2.0 / max(s, 1e-3)))
    u0 = int(np.clip(np.floor(corners[0].min()) - margin, 0, img.shape[1] - 1))
    v0 = int(np.clip(np.floor(corners[1].min()) - margin, 0, img.shape[0] - 1))
    u1 = int(np.clip(np.ceil(corners[0].max()) + margin + 1, u0 + 1, img.shape[1]))
    v1 = int(np.clip(np.ceil(corners[1].max()) + margin + 1, v0 + 1, img.shape[0]))
    region = img[v0:v1, u0:u1]
    if s < 1.0:
        region = cv2.GaussianBlur(region, (0, 0), 0.4 / s)
    shifted = a @ np.array([[1.0, 0.0, u0], [0.0, 1.0, v0], [0.0, 0.0, 1.0]])
    return cv2.warpAffine(region, shifted[:2], (size, size), flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_REPLICATE)


def endplate_homography(size, superior_deg, inferior_deg, half_extent=None):
    """3x3 patch -> patch homography that turns the top and bottom edges of the central body square
    (half side ``half_extent``, default size / 4) by the given angles about their midpoints (the paper's
    corner movements, changing the apparent endplate orientations)."""
    import cv2

    c = (size - 1) / 2.0
    q = size / 4.0 if half_extent is None else half_extent
    src = np.array([[c - q, c - q], [c + q, c - q], [c + q, c + q], [c - q, c + q]], np.float32)
    dst = src.copy()
    for rows, deg in (((0, 1), superior_deg), ((2, 3), inferior_deg)):
        t = np.deg2rad(deg)
        mid = src[list(rows)].mean(axis=0)
        rot = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
        dst[list(rows)] = (src[list(rows)] - mid) @ rot.T + mid
    return cv2.getPerspectiveTransform(src, dst.astype(np.float32))


def warp_patch(patch, h):
    """A (..., size, size) patch (channels first) warped by the patch homography ``h`` (bilinear, edge values
    outside, the same for X-ray and DRR channels so that the pair stays identical)."""
    import cv2

    p = np.asarray(patch, np.float32)
    size = p.shape[-1]
    flat = p.reshape(-1, p.shape[-2], size)
    out = [cv2.warpPerspective(ch, h, (size, size), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
           for ch in flat]
    return np.stack(out).reshape(p.shape)


def elastic_field(size, rms_px, correlation_px, rng):
    """A smooth random displacement field (2, size, size) in patch px: white noise blurred by a Gaussian of
    ``correlation_px``, scaled to an RMS displacement of ``rms_px`` per axis (seeded by ``rng``)."""
    import cv2

    noise = rng.standard_normal((2, size, size)).astype(np.float32)
    field = np.stack([cv2.GaussianBlur(n, (0, 0), correlation_px, borderType=cv2.BORDER_REFLECT) for n in noise])
    return field * (rms_px / max(float(np.sqrt((field ** 2).mean())), 1e-12))


def warp_elastic(patch, field):
    """A (..., size, size) patch sampled at pixel + ``field`` (2, size, size: du, dv) (bilinear, edge values
    outside), the same for X-ray and DRR channels so that the pair stays identical; ``field`` None: the patch
    as it is."""
    import cv2

    p = np.asarray(patch, np.float32)
    if field is None:
        return p
    size = p.shape[-1]
    v, u = np.mgrid[0:size, 0:size].astype(np.float32)
    map_u, map_v = u + field[0], v + field[1]
    flat = p.reshape(-1, p.shape[-2], size)
    out = [cv2.remap(ch, map_u, map_v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE) for ch in flat]
    return np.stack(out).reshape(p.shape)
