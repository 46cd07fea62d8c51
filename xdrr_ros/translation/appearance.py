# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""X-ray appearance: the randomised radiograph formation used for training patches, and the one input
normalisation shared by training and inference.

Training patches are formed from two line-integral images of the phantom (crops of the full detector image,
:mod:`xdrr_ros.translation.dataset`): ``soft`` = the integral of mu_w (1 + min(HU, 0) / 1000) (water and
soft tissue) and ``bone`` = the integral of mu_w max(HU, 0) / 1000 (the part above water). Per sample
(:class:`AppearanceRanges`, all uniform unless said):

* line integral ``L = soft_scale * soft + bone_scale * bone`` (soft-tissue thickness, the HU -> mu slope of
  bone: 0.8-1.7 spans effective energies from above the CT's to about 50 keV, around the phantom's standard
  1.22 at 60 keV, :data:`xdrr_ros.phantom.xray.BONE_SLOPE`), primary ``exp(-L)``;
* scatter: a Gaussian-blurred fraction of the primary added (fraction, sigma in patch pixels);
* Poisson noise with a log-uniform photon count per pixel;
* detector / focal-spot blur (Gaussian sigma);
* ``-log(I/I0)``, then the processing of clinical radiographs: a large-scale unsharp mask (dynamic range
  compression) and a small-scale one (edge enhancement: real radiographs are much sharper than a DRR of a
  2.5 mm-slice CT);
* windowing between random low / high percentiles, clipped, and a gamma.

Every display convention then goes through :func:`normalise_patch`, the network's input normalisation:
bone bright (an image whose convention is bone dark is negated first, ``bone_bright=False``), optionally
high-passed (the patch minus its Gaussian blur of ``highpass_sigma_px``, mirrored at the border: the weights'
``input_highpass_px``; 0 = off), then z-scored over the patch (mean 0, SD 1; a flat patch gives zeros) and
clipped to +-``CLIP_SD``. Z-scoring makes the result independent of the image's offset and scale (8/16-bit,
float, any window).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CLIP_SD = 5.0


def normalise_patch(patch, bone_bright=True, highpass_sigma_px=0.0):
    """Network input from an X-ray patch (H, W) of any display convention -> float32, optionally high-passed,
    z-scored, clipped."""
    x = np.asarray(patch, np.float32)
    if not bone_bright:
        x = -x
    if highpass_sigma_px > 0:
        x = x - _blur(x, highpass_sigma_px)
    mean = x.mean(axis=(-2, -1), keepdims=True)
    sd = x.std(axis=(-2, -1), keepdims=True)
    z = np.where(sd > 1e-6, (x - mean) / np.maximum(sd, 1e-6), 0.0)
    return np.clip(z, -CLIP_SD, CLIP_SD).astype(np.float32)


@dataclass(frozen=True)
class AppearanceRanges:
    """Ranges of the randomised formation (see module doc). Sigmas in patch pixels."""

    soft_scale: tuple = (0.75, 1.35)
    bone_scale: tuple = (0.8, 1.7)
    scatter_fraction: tuple = (0.0, 0.35)
    scatter_sigma_px: tuple = (8.0, 30.0)
    log10_photons: tuple = (3.8, 5.7)
    blur_sigma_px: tuple = (0.0, 1.3)
    compression: tuple = (0.0, 0.9)
    compression_sigma_px: tuple = (8.0, 25.0)
    sharpen: tuple = (0.0, 2.0)
    sharpen_sigma_px: tuple = (0.7, 2.5)
    low_percentile: tuple = (0.0, 3.0)
    high_percentile: tuple = (97.0, 100.0)
    gamma: tuple = (0.6, 1.6)


def _blur(img, sigma):
    import cv2

    return cv2.GaussianBlur(img, (0, 0), float(sigma)) if sigma > 0.05 else img


def randomised_xray(soft, bone, rng, ranges=AppearanceRanges()):
    """One randomised radiograph patch (float32, bone bright, [0, 1]) from the line-integral crops."""
    u = lambda key: rng.uniform(*getattr(ranges, key))  # noqa: E731 - local shorthand
    line = u("soft_scale") * np.asarray(soft, np.float64) + u("bone_scale") * np.asarray(bone, np.float64)
    intensity = np.exp(-line)
    f = u("scatter_fraction")
    if f > 0:
        intensity = (intensity + f * _blur(intensity, u("scatter_sigma_px"))) / (1.0 + f)
    photons = 10.0 ** u("log10_photons")
    intensity = np.maximum(rng.poisson(intensity * photons), 1) / photons
    img = _blur((-np.log(intensity)).astype(np.float32), u("blur_sigma_px"))
    img = img - np.float32(u("compression")) * _blur(img, u("compression_sigma_px"))
    img = img + np.float32(u("sharpen")) * (img - _blur(img, u("sharpen_sigma_px")))
    lo, hi = np.percentile(img, [u("low_percentile"), u("high_percentile")])
    img = np.clip((img - lo) / max(hi - lo, 1e-6), 0.0, 1.0)
    return (img ** np.float32(u("gamma"))).astype(np.float32)
