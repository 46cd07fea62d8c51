# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Image similarity metrics of the registration (paper Eq. 4), batched over N candidates against one target.

``make_metric(name, target, weights=None)`` with ``target`` (H, W) or (V, H, W) (V views) precomputes the
target's statistics once; ``metric.score(batch)`` with ``batch`` (N, H, W) / (N, V, H, W) returns (N,) scores,
higher is better, summed over the views (Eq. 4); ``metric.score_views(batch)`` returns the (N, V) per-view
scores. ``weights`` (H, W) or (V, H, W), >= 0, turns every mean / variance / histogram into a weighted one
(a weight map of ones gives the unweighted scores). All scores are finite for blank (constant) images.

Definitions (``w`` the weights, sums over the pixels of one view):

* ``SSD``: ``-sum w (x - t)^2 / sum w`` (negated weighted mean squared difference).
* ``NCC``: ``sum w (x - mx)(t - mt) / sqrt(sum w (x - mx)^2 * sum w (t - mt)^2)``; 0 when either image is
  constant (variance <= 1e-12 of its mean square). Invariant to ``a x + b`` (a > 0).
* ``NCC_GRAD``: mean of the NCC of the x-gradient images and of the y-gradient images (Penney's gradient
  correlation); gradients are central differences on the interior pixels (H-2, W-2).
* ``NGI``: Pluim's gradient information normalised by the target's own:
  ``sum w cos^2(a) min(|gt|, |gx|) / sum w |gt|`` with ``a`` the angle between the two gradients (Pluim's
  weighting (cos 2a + 1) / 2 = cos^2 a; cos^2 = 0 where a gradient vanishes). 1 at the target itself and at most
  1; 0 for a blank target.
* ``NMI``: ``(H(A) + H(B)) / H(A, B)`` from a joint histogram of ``bins`` x ``bins`` (default 32) bins, each
  image binned over its own [min, max] (weighted pixels only); 2 for identical non-constant images, 1 when
  the joint entropy is 0 (both constant).
"""
from __future__ import annotations

import numpy as np

METRICS = ("SSD", "NCC", "NGI", "NCC_GRAD", "NMI")
_CONST_REL = 1e-12


def _as_views(img, what):
    a = np.asarray(img)
    if a.ndim == 2:
        a = a[None]
    if a.ndim != 3:
        raise ValueError(f"{what} must be (H, W) or (V, H, W), got shape {a.shape}")
    return a


def _gradients(img):
    """Central differences on the interior: (..., H, W) -> gx, gy (..., H-2, W-2)."""
    gx = 0.5 * (img[..., 1:-1, 2:] - img[..., 1:-1, :-2])
    gy = 0.5 * (img[..., 2:, 1:-1] - img[..., :-2, 1:-1])
    return gx, gy


class Metric:
    """Base: target (V, H, W), optional weights; subclasses implement ``_prepare`` (target statistics, once)
    and ``_score`` (batch (N, V, H, W) -> (N, V) per-view scores)."""

    name = ""

    def __init__(self, target, weights=None):
        t = _as_views(target, "target").astype(np.float64)
        if not np.all(np.isfinite(t)):
            raise ValueError("target must be finite")
        self.n_views, self.height, self.width = t.shape
        self.target = t
        if weights is None:
            self.weights = None
        else:
            w = np.asarray(weights, dtype=np.float64)
            if w.ndim == 2:
                w = np.broadcast_to(w, t.shape)
            if w.shape != t.shape or not np.all(np.isfinite(w)) or np.any(w < 0):
                raise ValueError(f"weights must be finite, >= 0 and (H, W) or {t.shape}")
            self.weights = np.ascontiguousarray(w)
        self._prepare()

    def _prepare(self):
        pass

    def _batch(self, batch):
        b = np.asarray(batch)
        if b.ndim == 2 or (b.ndim == 3 and self.n_views > 1):
            b = b[None]
        if b.ndim == 3:
            b = b[:, None]
        if b.ndim != 4 or b.shape[1:] != (self.n_views, self.height, self.width):
            raise ValueError(f"batch must be (N, {self.n_views}, {self.height}, {self.width}) "
                             f"(or without the view axis for one view), got {np.shape(batch)}")
        return b

    def score_views(self, batch):
        """Per-view scores (N, V), higher is better."""
        return self._score(self._batch(batch))

    def score(self, batch):
        """Scores (N,) summed over the views (paper Eq. 4), higher is better."""
        return self.score_views(batch).sum(axis=1)

    __call__ = score


class _NCCCore:
    """Weighted NCC of a batch (N, V, P) float32 against a fixed target (V, P)."""

    def __init__(self, target, weights):
        v, p = target.shape
        self.w = None if weights is None else weights.reshape(v, p)
        w = np.ones((v, p)) if self.w is None else self.w
        sw = w.sum(1)
        self.sw = np.where(sw > 0, sw, 1.0)
        mt = (w * target).sum(1) / self.sw
        d = target - mt[:, None]
        var = (w * d * d).sum(1)
        ok = var > _CONST_REL * np.maximum((w * target * target).sum(1), 1e-300)
        self.that = np.where(ok[:, None], w * d / np.sqrt(np.where(ok, var, 1.0))[:, None], 0.0)
        self.w32 = None if self.w is None else self.w.astype(np.float32)
        self._that32 = np.ascontiguousarray(self.that, dtype=np.float32)
        self._wn32 = np.ascontiguousarray(w / self.sw[:, None], dtype=np.float32)

    def __call__(self, x):
        """(N, V, P) -> (N, V). Three float32 passes give sum(w x t_hat), the weighted mean and the weighted
        mean square; rows whose variance would lose more than 3 digits to cancellation (near-constant images,
        large offsets) are redone in float64 with two passes."""
        n, v, p = x.shape
        x = x.astype(np.float32, copy=False)
        out = np.zeros((n, v))
        for j in range(v):
            xv = x[:, j]
            if xv.strides[-1] != 4:
                xv = np.ascontiguousarray(xv)
            # numpy's own SIMD loops (einsum), not BLAS: multithreaded BLAS on a busy 2-core machine was 3-5x
            # slower for these matrix-vector products.
            num = np.einsum("np,p->n", xv, self._that32[j]).astype(np.float64)
            mx = np.einsum("np,p->n", xv, self._wn32[j]).astype(np.float64)
            if self.w32 is None:
                msq = np.einsum("np,np->n", xv, xv).astype(np.float64) / p
            else:
                msq = np.einsum("np,np,p->n", xv, xv, self._wn32[j]).astype(np.float64)
            var = msq - mx * mx
            bad = ~(var > 1e-3 * msq)
            for i in np.nonzero(bad)[0]:
                xi = xv[i].astype(np.float64)
                wi = np.ones(p) if self.w is None else self.w[j]
                d = xi - (wi * xi).sum() / self.sw[j]
                var[i] = (wi * d * d).sum() / self.sw[j]
                num[i] = xi @ self.that[j]
            ok = var > _CONST_REL * np.maximum(msq, 1e-300)
            out[:, j] = np.where(ok, num / np.sqrt(np.where(ok, var, 1.0) * self.sw[j]), 0.0)
        return np.clip(out, -1.0, 1.0)


class SSD(Metric):
    name = "SSD"

    def _prepare(self):
        self._t = self.target.reshape(self.n_views, -1).astype(np.float32)
        w = self.weights
        self._w = None if w is None else w.reshape(self.n_views, -1).astype(np.float32)
        self._sw = (self._t.shape[1] * np.ones(self.n_views) if w is None
                    else np.maximum(w.reshape(self.n_views, -1).sum(1), 1e-300))

    def _score(self, b):
        x = b.reshape(b.shape[0], self.n_views, -1).astype(np.float32, copy=False)
        d = x - self._t[None]
        if self._w is None:
            s = np.einsum("nvp,nvp->nv", d, d, dtype=np.float64)
        else:
            s = np.einsum("nvp,nvp,vp->nv", d, d, self._w, dtype=np.float64)
        return -s / self._sw[None]


class NCC(Metric):
    name = "NCC"

    def _prepare(self):
        self._core = _NCCCore(self.target.reshape(self.n_views, -1), self.weights)

    def _score(self, b):
        return self._core(b.reshape(b.shape[0], self.n_views, -1))


class NCC_GRAD(Metric):  # noqa: N801 - the metric's name
    name = "NCC_GRAD"

    def _prepare(self):
        gx, gy = _gradients(self.target)
        w = None if self.weights is None else self.weights[:, 1:-1, 1:-1]
        v = self.n_views
        self._cx = _NCCCore(gx.reshape(v, -1), w)
        self._cy = _NCCCore(gy.reshape(v, -1), w)

    def _score(self, b):
        gx, gy = _gradients(b.astype(np.float32, copy=False))
        n, v = b.shape[:2]
        return 0.5 * (self._cx(gx.reshape(n, v, -1)) + self._cy(gy.reshape(n, v, -1)))


class NGI(Metric):
    name = "NGI"

    def _prepare(self):
        gx, gy = _gradients(self.target)
        v = self.n_views
        self._gx, self._gy = gx.reshape(v, -1), gy.reshape(v, -1)
        self._mag = np.hypot(self._gx, self._gy)
        self._w = (np.ones_like(self._mag) if self.weights is None
                   else self.weights[:, 1:-1, 1:-1].reshape(v, -1))
        self._norm = (self._w * self._mag).sum(1)

    def _score(self, b):
        n, v = b.shape[:2]
        gx, gy = _gradients(b.astype(np.float64))
        gx, gy = gx.reshape(n, v, -1), gy.reshape(n, v, -1)
        dot = gx * self._gx[None] + gy * self._gy[None]
        m2 = gx * gx + gy * gy
        mag = np.sqrt(m2)
        den = m2 * (self._mag[None] ** 2)
        cos2 = np.divide(dot * dot, den, out=np.zeros_like(dot), where=den > 0)
        gi = (self._w[None] * cos2 * np.minimum(mag, self._mag[None])).sum(-1)
        return np.divide(gi, self._norm[None], out=np.zeros_like(gi), where=self._norm[None] > 0)


def _bin(x, mask, bins):
    """Per image (..., P) bin indices over its own [min, max] of the masked pixels."""
    big = np.finfo(np.float64).max
    lo = np.where(mask, x, big).min(-1, keepdims=True)
    hi = np.where(mask, x, -big).max(-1, keepdims=True)
    lo = np.where(lo > hi, 0.0, lo)
    span = hi - lo
    scale = np.where(span > 0, bins / np.where(span > 0, span, 1.0), 0.0)
    return np.clip(((x - lo) * scale).astype(np.int64), 0, bins - 1)


def _entropy(p, axis):
    with np.errstate(divide="ignore", invalid="ignore"):
        return -np.where(p > 0, p * np.log(p), 0.0).sum(axis=axis)


class NMI(Metric):
    name = "NMI"

    def __init__(self, target, weights=None, bins=32):
        self.bins = int(bins)
        if self.bins < 2:
            raise ValueError("bins must be >= 2")
        super().__init__(target, weights)

    def _prepare(self):
        v = self.n_views
        self._w = (np.ones((v, self.height * self.width)) if self.weights is None
                   else self.weights.reshape(v, -1))
        self._tbin = _bin(self.target.reshape(v, -1), self._w > 0, self.bins)

    def _score(self, b):
        n, v = b.shape[:2]
        bins = self.bins
        x = b.reshape(n, v, -1).astype(np.float64)
        xb = _bin(x, (self._w > 0)[None], bins)
        idx = (np.arange(n * v).reshape(n, v, 1) * bins + self._tbin[None]) * bins + xb
        hist = np.bincount(idx.ravel(), weights=np.broadcast_to(self._w[None], idx.shape).ravel(),
                           minlength=n * v * bins * bins).reshape(n, v, bins, bins)
        tot = hist.sum((-1, -2), keepdims=True)
        p = hist / np.where(tot > 0, tot, 1.0)
        h_ab = _entropy(p, (-1, -2))
        h_a = _entropy(p.sum(-1), -1)
        h_b = _entropy(p.sum(-2), -1)
        return np.where(h_ab > 1e-12, (h_a + h_b) / np.where(h_ab > 1e-12, h_ab, 1.0), 1.0)


_CLASSES = {c.name: c for c in (SSD, NCC, NGI, NCC_GRAD, NMI)}


def make_metric(name, target, weights=None, **options):
    """A metric object (see the module doc) by name: one of ``SSD, NCC, NGI, NCC_GRAD, NMI``
    (case-insensitive). ``options``: ``bins`` for NMI."""
    key = str(name).upper()
    if key not in _CLASSES:
        raise ValueError(f"unknown metric {name!r}; choose one of {', '.join(METRICS)}")
    return _CLASSES[key](target, weights, **options)
