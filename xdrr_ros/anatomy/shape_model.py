# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Statistical shape model of one vertebra level: MLS handles + PCA (paper Sec. III.D, Eq. 5).

Handles (found on the CT-derived template, vertebra local frame: X anterior, Y left, Z cranial, origin at
the body centre), 13 points, in :data:`HANDLE_NAMES` order:

* 8 vertebral-body endplate points: for the superior and the inferior endplate, its anterior, posterior,
  left and right rim points (extreme outer-layer vertices of the body in a slab at the endplate);
* 2 pedicle centres (the landmarks LP, RP);
* the spinous process tip (most posterior vertex near the mid-sagittal plane);
* the left and right transverse process tips (most lateral vertices of the posterior elements).

Variation. No population of segmented vertebrae ships with xdrr_ros, so the handle distribution is
synthetic: published morphometric variation per region, applied to the template. Each sample draws relative
changes of endplate width and depth (superior and inferior), anterior and posterior body height,
inter-pedicular distance, pedicle height position, canal depth (pedicle antero-posterior position), spinous
process length and inclination, and transverse process span, as independent normal variables whose
coefficients of variation (SD / mean) are rounded representative values of the thoracic and lumbar
morphometry of Panjabi et al. (Spine 1991;16:888-901 and 1992;17:299-306) and the cervical data of Panjabi
et al. (Spine 1991;16:861-869): 5-10 % for the body and canal dimensions, ~10 % for the processes (see
:data:`VARIATION`). Global size is left out by default (``size = 0``): it is the pose's uniform scale s
(Eq. 5), and a size mode would duplicate it in the non-rigid fit. The values are not per-level table
copies; replace them by the per-level tables (or by a population of segmented vertebrae) when available.
A seeded population of handle configurations is deformed from the template, PCA runs over the flattened
handle displacements (about the template), and modes are kept up to a cumulative explained variance
(default 95 %). Limitation: one point handle per pedicle cannot express pedicle width / height.

Shape. Affine MLS (``anatomy/mls.py``) is linear in the deformed handles, so with the (N, H) weight matrices
precomputed for both layers, ``outer(u) = mean_outer + sum_k u_k modes[k, 0]`` and
``inner(u) = mean_inner + sum_k u_k modes[k, 1]``: ``modes`` (k, 2, N, 3) is exactly the renderer's
``add_object(..., modes=)`` input. Coefficients ``u`` are in units of standard deviations (mode k moves the
handles by sqrt(lambda_k) times the unit eigenvector). The four landmarks move with the same MLS map.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.vertebra_frame import INFERIOR_ENDPLATE, LEFT_PEDICLE, RIGHT_PEDICLE, SUPERIOR_ENDPLATE
from .labels import level_index
from .mls import mls_weight_matrix
from .vertebra import TwoLayerMesh

HANDLE_NAMES = (
    "sup_anterior", "sup_posterior", "sup_left", "sup_right",
    "inf_anterior", "inf_posterior", "inf_left", "inf_right",
    "left_pedicle", "right_pedicle", "spinous_tip", "left_transverse_tip", "right_transverse_tip",
)

# Coefficients of variation (SD / mean) per region; "pedicle_z" is a fraction of the body height.
VARIATION = {
    "cervical": dict(endplate_width=0.08, endplate_depth=0.08, body_height=0.08, interpedicular=0.07,
                     pedicle_z=0.05, canal_depth=0.09, spinous_length=0.12, spinous_incl=0.06,
                     transverse_span=0.07, size=0.0),
    "thoracic": dict(endplate_width=0.07, endplate_depth=0.07, body_height=0.06, interpedicular=0.07,
                     pedicle_z=0.05, canal_depth=0.08, spinous_length=0.10, spinous_incl=0.06,
                     transverse_span=0.06, size=0.0),
    "lumbar": dict(endplate_width=0.07, endplate_depth=0.07, body_height=0.06, interpedicular=0.08,
                   pedicle_z=0.05, canal_depth=0.08, spinous_length=0.10, spinous_incl=0.06,
                   transverse_span=0.07, size=0.0),
}


def region_of(label):
    """'cervical' | 'thoracic' | 'lumbar' (S1 counts as lumbar)."""
    i = level_index(label)
    return "cervical" if i < 7 else "thoracic" if i < 19 else "lumbar"


def find_handles(outer, landmarks_local):
    """Template handles (13, 3) in :data:`HANDLE_NAMES` order from the outer layer (N, 3) and the landmarks
    (4, 3), both in the vertebra local frame."""
    v = np.asarray(outer, dtype=float)
    lm = np.asarray(landmarks_local, dtype=float)
    sep, iep = lm[SUPERIOR_ENDPLATE], lm[INFERIOR_ENDPLATE]
    lp, rp = lm[LEFT_PEDICLE], lm[RIGHT_PEDICLE]
    x_pc = 0.5 * (lp[0] + rp[0])
    x_ant = v[:, 0].max()
    height = max(sep[2] - iep[2], 1e-3)
    body = v[v[:, 0] > x_pc + 0.1 * (x_ant - x_pc)]
    if len(body) < 8:
        raise ValueError("template has too few vertebral-body vertices anterior of the pedicles")
    half_width = 0.5 * np.ptp(body[:, 1])

    def rim(slab, centre):
        mid = slab[np.abs(slab[:, 1] - centre[1]) < 0.3 * half_width]
        if len(mid) == 0:
            mid = slab
        return [mid[np.argmax(mid[:, 0])], mid[np.argmin(mid[:, 0])], slab[np.argmax(slab[:, 1])],
                slab[np.argmin(slab[:, 1])]]

    sup = body[body[:, 2] > sep[2] - 0.25 * height]
    inf = body[body[:, 2] < iep[2] + 0.25 * height]
    if len(sup) == 0 or len(inf) == 0:
        raise ValueError("no vertebral-body vertices near the endplates")
    posterior = v[v[:, 0] < x_pc]
    near_mid = posterior[np.abs(posterior[:, 1]) < 0.5 * abs(lp[1] - rp[1])]
    if len(near_mid) == 0:
        raise ValueError("no posterior-arch vertices near the mid-sagittal plane")
    spinous = near_mid[np.argmin(near_mid[:, 0])]
    arch = v[v[:, 0] < x_pc + 0.3 * (x_ant - x_pc)]
    handles = np.array(rim(sup, sep) + rim(inf, iep)
                       + [lp, rp, spinous, arch[np.argmax(arch[:, 1])], arch[np.argmin(arch[:, 1])]])
    return handles


def _sample_handles(rest, landmarks_local, cv, n, rng):
    """A seeded population (n, 13, 3) of handle configurations around the rest handles."""
    lm = np.asarray(landmarks_local, dtype=float)
    sep, iep = lm[SUPERIOR_ENDPLATE], lm[INFERIOR_ENDPLATE]
    height = sep[2] - iep[2]
    x_pc = 0.5 * (lm[LEFT_PEDICLE, 0] + lm[RIGHT_PEDICLE, 0])
    out = np.repeat(rest[None], n, axis=0)
    g = lambda key: rng.normal(0.0, cv[key], n)  # noqa: E731
    for base, centre in ((0, sep), (4, iep)):
        dw, dd = g("endplate_width"), g("endplate_depth")
        for i in (base + 2, base + 3):  # left / right: width about the endplate centre
            out[:, i, 1] = centre[1] + (rest[i, 1] - centre[1]) * (1 + dw)
        for i in (base, base + 1):  # anterior / posterior: depth
            out[:, i, 0] = centre[0] + (rest[i, 0] - centre[0]) * (1 + dd)
    dha, dhp = g("body_height"), g("body_height")
    for i, dh in ((0, dha), (4, dha), (1, dhp), (5, dhp), (2, 0.5 * (dha + dhp)), (3, 0.5 * (dha + dhp)),
                  (6, 0.5 * (dha + dhp)), (7, 0.5 * (dha + dhp))):
        out[:, i, 2] = rest[i, 2] * (1 + dh)
    dip, dcd, dpz = g("interpedicular"), g("canal_depth"), g("pedicle_z") * height
    for i in (8, 9):
        out[:, i, 1] = rest[i, 1] * (1 + dip)
        out[:, i, 0] = rest[i, 0] * (1 + dcd)
        out[:, i, 2] = rest[i, 2] + dpz
    dsl, dsi = g("spinous_length"), g("spinous_incl")
    arm = rest[10, 0] - x_pc
    out[:, 10, 0] = x_pc + arm * (1 + dsl)
    out[:, 10, 2] = rest[10, 2] + dsi * abs(arm)
    dts = g("transverse_span")
    for i in (11, 12):
        out[:, i, 1] = rest[i, 1] * (1 + dts)
        out[:, i, 0] = rest[i, 0] + (out[:, 8, 0] - rest[8, 0])  # follow the pedicles antero-posteriorly
    size = 1.0 + g("size")
    return out * size[:, None, None]


@dataclass
class ShapeModel:
    """Linear shape model of one level (see module docstring). Arrays in mm, vertebra local frame."""

    label: str
    rest_handles: np.ndarray        # (H, 3)
    mean_outer: np.ndarray          # (N, 3) = template outer layer
    mean_inner: np.ndarray          # (N, 3)
    faces: np.ndarray               # (M, 3)
    modes: np.ndarray               # (k, 2, N, 3), per unit (SD) coefficient
    handle_modes: np.ndarray        # (k, H, 3), per unit (SD) coefficient
    components: np.ndarray          # (k, 3H) orthonormal eigenvectors of the handle covariance
    eigenvalues: np.ndarray         # (k,) mm^2, descending
    explained_variance_ratio: np.ndarray  # (k,) share of the total handle variance per kept mode
    landmarks_mean: np.ndarray      # (4, 3)
    landmark_modes: np.ndarray      # (k, 4, 3)
    thickness: np.ndarray | None = None
    handle_names: tuple = HANDLE_NAMES

    @property
    def n_modes(self):
        """Number of kept modes k."""
        return int(self.modes.shape[0])

    def _coeffs(self, u):
        u = np.zeros(self.n_modes) if u is None else np.asarray(u, dtype=float).reshape(-1)
        if u.shape[0] > self.n_modes:
            raise ValueError(f"{u.shape[0]} coefficients for a model with {self.n_modes} modes")
        return np.pad(u, (0, self.n_modes - u.shape[0]))

    def outer(self, u=None):
        """Outer layer (N, 3) for coefficients u (k,) in SD units (missing trailing ones = 0)."""
        return self.mean_outer + np.tensordot(self._coeffs(u), self.modes[:, 0], 1)

    def inner(self, u=None):
        """Inner layer (N, 3)."""
        return self.mean_inner + np.tensordot(self._coeffs(u), self.modes[:, 1], 1)

    def mesh(self, u=None):
        """The two-layer mesh for coefficients u."""
        return TwoLayerMesh(self.outer(u), self.inner(u), self.faces, self.thickness)

    def handles(self, u=None):
        """Deformed handles (H, 3)."""
        return self.rest_handles + np.tensordot(self._coeffs(u), self.handle_modes, 1)

    def landmarks(self, u=None):
        """The four landmarks (4, 3) moved by the same MLS map as the mesh."""
        return self.landmarks_mean + np.tensordot(self._coeffs(u), self.landmark_modes, 1)

    def truncated(self, k):
        """The same model with its first k modes only."""
        k = int(min(k, self.n_modes))
        return ShapeModel(self.label, self.rest_handles, self.mean_outer, self.mean_inner, self.faces,
                          self.modes[:k], self.handle_modes[:k], self.components[:k], self.eigenvalues[:k],
                          self.explained_variance_ratio[:k], self.landmarks_mean, self.landmark_modes[:k],
                          self.thickness, self.handle_names)

    def save(self, path):
        """Write to an .npz file."""
        np.savez_compressed(path, label=self.label, rest_handles=self.rest_handles, mean_outer=self.mean_outer,
                            mean_inner=self.mean_inner, faces=self.faces, modes=self.modes,
                            handle_modes=self.handle_modes, components=self.components,
                            eigenvalues=self.eigenvalues, explained_variance_ratio=self.explained_variance_ratio,
                            landmarks_mean=self.landmarks_mean, landmark_modes=self.landmark_modes,
                            thickness=np.zeros(0) if self.thickness is None else self.thickness)

    @classmethod
    def load(cls, path):
        """Read a model written by :meth:`save`."""
        d = np.load(path)
        thickness = d["thickness"] if d["thickness"].size else None
        return cls(str(d["label"]), d["rest_handles"], d["mean_outer"], d["mean_inner"], d["faces"], d["modes"],
                   d["handle_modes"], d["components"], d["eigenvalues"], d["explained_variance_ratio"],
                   d["landmarks_mean"], d["landmark_modes"], thickness)


def build_shape_model(label, mesh, landmarks_local, n_samples=500, seed=0, explained_variance=0.95,
                      max_modes=None, variation=None, alpha=1.0):
    """Shape model of level ``label`` from its CT-derived template.

    ``mesh`` is the template :class:`TwoLayerMesh` and ``landmarks_local`` (4, 3) its landmarks, both in the
    vertebra local frame. ``n_samples`` handle configurations are drawn with ``seed``; modes are kept up to
    ``explained_variance`` (cumulative share), at most ``max_modes``. ``variation`` overrides the
    coefficients of variation of :data:`VARIATION` (a dict with the same keys)."""
    if max_modes is not None and int(max_modes) < 1:
        raise ValueError(f"a shape model keeps at least one mode, not max_modes={max_modes}")
    cv = dict(VARIATION[region_of(label)], **(variation or {}))
    rest = find_handles(mesh.outer, landmarks_local)
    rng = np.random.default_rng(seed)
    population = _sample_handles(rest, landmarks_local, cv, int(n_samples), rng)
    dev = (population - rest[None]).reshape(len(population), -1)
    cov = dev.T @ dev / len(dev)  # about the template: the template is the mean shape by construction
    evals, evecs = np.linalg.eigh(cov)
    order = np.argsort(evals)[::-1]
    evals, evecs = np.clip(evals[order], 0.0, None), evecs[:, order]
    ratio = evals / evals.sum()
    k = int(np.searchsorted(np.cumsum(ratio), explained_variance - 1e-12) + 1)
    k = min(k, len(evals), len(evals) if max_modes is None else int(max_modes))
    components = evecs[:, :k].T                                    # (k, 3H)
    handle_modes = (components * np.sqrt(evals[:k])[:, None]).reshape(k, -1, 3)
    a_outer = mls_weight_matrix(mesh.outer, rest, alpha)
    a_inner = mls_weight_matrix(mesh.inner, rest, alpha)
    a_lm = mls_weight_matrix(landmarks_local, rest, alpha)
    modes = np.stack([np.einsum("nh,khi->kni", a_outer, handle_modes),
                      np.einsum("nh,khi->kni", a_inner, handle_modes)], axis=1)
    return ShapeModel(label, rest, np.asarray(mesh.outer, float), np.asarray(mesh.inner, float),
                      np.asarray(mesh.faces), modes, handle_modes, components, evals[:k], ratio[:k],
                      np.asarray(landmarks_local, float), np.einsum("nh,khi->kni", a_lm, handle_modes),
                      None if mesh.thickness is None else np.asarray(mesh.thickness))


# The seed of the shape model that shape coefficients refer to wherever they cross a boundary (see
# level_shape_model).
SHAPE_MODEL_SEED = 0


def level_shape_model(label, mesh, landmarks_local, n_modes):
    """The shape model of level ``label`` that shape coefficients refer to wherever they are exchanged (the
    pipeline's fits, the registration node's results and the spine node's meshes of them, the messages'
    ``shape_coefficients``): :func:`build_shape_model` of the level's template with :data:`SHAPE_MODEL_SEED`
    and at most ``n_modes`` modes, so every process that builds it gets the same modes."""
    return build_shape_model(label, mesh, landmarks_local, seed=SHAPE_MODEL_SEED, max_modes=n_modes)
