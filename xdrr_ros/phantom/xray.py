# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Biplanar X-ray simulation from the CT (Beer-Lambert line integrals through HU -> attenuation).

Physics (monochromatic approximation at an effective energy of 60 keV): up to water,
``mu = MU_WATER_PER_MM * (1 + min(HU, 0) / 1000)`` (clamped >= 0), with mu_water(60 keV) = 0.0206 /mm (NIST
XCOM 0.2059 cm^2/g); above water the slope is :data:`BONE_SLOPE` times the CT's own: ``+ BONE_SLOPE *
MU_WATER_PER_MM * max(HU, 0) / 1000``. HU are measured at the CT's effective energy (about 70 keV at 120 kVp),
where ICRU-44 cortical bone (1.92 g/cm^3) is 2.59 x water; at 60 keV it is 2.94 x water (NIST XCOM), so bone
above water attenuates (2.94 - 1) / (2.59 - 1) = 1.22 x more than the CT's line says. Until 2026-12-15 the
phantom used the CT's line (slope 1), which understated bone contrast. Fat and soft tissue keep water's
energy dependence (ratio ~1).

Projector: for a pinhole view, every plane of CT voxels normal to the volume axis most aligned with the beam
maps onto the detector through a homography; each plane is bilinearly resampled onto the detector with
``cv2.warpPerspective`` and weighted by the ray's path length through the slab (spacing / |cos|). This is
Joseph's method (bilinear within planes, one sample per plane along the ray). 1024^2 PA + LAT: a few seconds
on 2 cores.

Detector: I/I0 = exp(-L); optional scatter (a Gaussian-blurred fraction of the primary added), optional
Poisson noise (``photons`` per unexposed pixel, seeded), then log-domain ``-log(I/I0)``; the display image
is that value, unsharp-masked like a clinical radiograph's processing (minus 0.8 x its Gaussian blur of
sigma 30 px at 1024 px, keeps bone edges visible under the thick shoulders), windowed to [0, 1] between its
0.5 and 99.8 percentiles: bone is BRIGHT as on a radiograph.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MU_WATER_PER_MM = 0.0206
BONE_SLOPE = 1.22  # mu above water at 60 keV against the CT's HU line (module doc)


def soft_bone_mu(hu, mu_water=MU_WATER_PER_MM):
    """(soft, bone) attenuation parts (/mm, float32) of HU: ``soft`` = mu_w (1 + min(HU, 0) / 1000) clamped
    at 0 (air to water), ``bone`` = mu_w max(HU, 0) / 1000 (the part above water, at the CT's own slope)."""
    hu = np.asarray(hu, np.float32)
    soft = np.maximum(np.float32(mu_water) * (1.0 + np.minimum(hu, 0.0) / 1000.0), 0.0).astype(np.float32)
    return soft, (np.float32(mu_water) * np.maximum(hu, 0.0) / 1000.0).astype(np.float32)


def hu_to_mu(hu, mu_water=MU_WATER_PER_MM, bone_slope=BONE_SLOPE):
    """HU -> linear attenuation (/mm) at 60 keV, float32: ``soft + bone_slope * bone`` of :func:`soft_bone_mu`."""
    soft, bone = soft_bone_mu(hu, mu_water)
    return soft + np.float32(bone_slope) * bone


@dataclass
class XRayImage:
    """One simulated view: ``line_integral`` (noise-free sum of mu ds), ``log_image`` (-log(I/I0) after
    scatter / noise), ``display`` (float32 in [0, 1], bone bright), the view and the window used."""

    line_integral: np.ndarray
    log_image: np.ndarray
    display: np.ndarray
    view: object
    window: tuple


def line_integrals(mu, affine, view):
    """Sum of mu * ds (H, W) float32 along each pixel's ray, mu (I, J, K) /mm on the voxel grid ``affine``
    (voxel -> world mm), view: ProjectionModel."""
    import cv2

    mu = np.asarray(mu, np.float32)
    a = np.asarray(affine, float)
    cols = a[:3, :3]
    spacing = np.linalg.norm(cols, axis=0)
    # volume axis most aligned with the beam
    m = int(np.argmax(np.abs(view.principal_axis() @ (cols / spacing))))
    others = [k for k in range(3) if k != m]
    e_row, e_col = cols[:, others[0]], cols[:, others[1]]  # slice array [row=others[0], col=others[1]]
    p = view.p
    out = np.zeros((view.height, view.width), np.float32)
    planes = np.ascontiguousarray(np.moveaxis(mu, m, 0))  # planes[s] = slice s along axis m
    nonempty = planes.reshape(len(planes), -1).max(axis=1) > 0
    for s in range(mu.shape[m]):
        sl = planes[s]
        if not nonempty[s]:
            continue
        origin = a[:3, 3] + cols[:, m] * s
        # (x = col, y = row, 1) -> detector homogeneous
        h = p @ np.array([[*e_col, 0.0], [*e_row, 0.0], [*origin, 1.0]]).T
        out += cv2.warpPerspective(sl, h, (view.width, view.height),
                                   flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
    # path length per slab: spacing_m / |cos(ray, axis m)|
    vv, uu = np.mgrid[0:view.height, 0:view.width]
    _, d = view.pixel_rays(np.stack([uu, vv], axis=-1).astype(float))
    cosang = np.abs(d @ (cols[:, m] / spacing[m]))
    return out * (spacing[m] / cosang).astype(np.float32)


def detector_response(line_integral, photons=None, scatter_fraction=0.0, scatter_sigma_px=40.0, rng=None):
    """Line integrals -> measured -log(I/I0) with optional scatter and Poisson noise (float32)."""
    import cv2

    primary = np.exp(-np.asarray(line_integral, np.float64))
    total = primary
    if scatter_fraction > 0:
        total = primary + scatter_fraction * cv2.GaussianBlur(primary, (0, 0), scatter_sigma_px)
        total /= 1.0 + scatter_fraction  # unattenuated pixels stay at I/I0 = 1
    if photons:
        rng = np.random.default_rng(0) if rng is None else rng
        total = np.maximum(rng.poisson(total * photons), 1) / float(photons)
    return (-np.log(total)).astype(np.float32)


def display_image(log_image, window=None, percentiles=(0.5, 99.8), unsharp=0.8, unsharp_sigma_px=None):
    """Unsharp-mask and window -log(I/I0) to [0, 1] (bone bright) -> (display float32, (lo, hi)).
    ``unsharp_sigma_px`` defaults to 30 px per 1024 px of image width."""
    import cv2

    img = np.asarray(log_image, np.float32)
    if unsharp:
        sigma = unsharp_sigma_px or 30.0 * img.shape[1] / 1024.0
        img = img - np.float32(unsharp) * cv2.GaussianBlur(img, (0, 0), sigma)
    if window is None:
        lo, hi = np.percentile(img, percentiles)
    else:
        lo, hi = window
    return np.clip((img - lo) / max(hi - lo, 1e-6), 0.0, 1.0).astype(np.float32), (float(lo), float(hi))


def simulate_xray(mu, affine, view, photons=None, scatter_fraction=0.0, seed=0, window=None):
    """One view -> :class:`XRayImage` (``photons=None``: noise-free)."""
    li = line_integrals(mu, affine, view)
    log_img = detector_response(li, photons, scatter_fraction, rng=np.random.default_rng(seed))
    disp, win = display_image(log_img, window)
    return XRayImage(li, log_img, disp, view, win)


def simulate_biplanar(mu, affine, views, photons=None, scatter_fraction=0.0, seed=0):
    """{name: XRayImage} for each view (seed offset per view)."""
    return {name: simulate_xray(mu, affine, v, photons, scatter_fraction, seed + 7919 * i)
            for i, (name, v) in enumerate(views.items())}
