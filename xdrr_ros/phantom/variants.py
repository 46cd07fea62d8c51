# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Patient variants of the real CT: a parametric scoliotic deformity applied piecewise-rigidly to the
vertebrae (each with its voxels), the surrounding tissue blended smoothly, seeded jitter of the vertebrae and
of the view geometry. Each variant carries its ground truth.

Deformity (:func:`deformity_transforms`), levels indexed s (cranial -> caudal), apex s_a, half span L levels:

* coronal tilt of vertebra k: phi_k = (cobb / 2) sin(pi (s_a - s_k) / (2 L)) for |s_k - s_a| <= 2 L, else 0:
  the end vertebrae (s_a -+ L) tilt by +-cobb/2, so the Cobb angle between them is ``cobb_deg``; beyond them
  the tilt returns to 0 (compensatory curves). Positive Cobb = convex to the patient's RIGHT (-x, LPS).
* the body centres follow by chaining the inter-centre vectors rotated by the mean tilt, the most caudal
  level fixed;
* axial rotation alpha_k = -apex_rotation * cos(pi (s_k - s_a) / (2 L)) for |s_k - s_a| <= L (bodies turn
  towards the convexity), about the vertebra's own Z;
* seeded jitter: small rotation (uniform +-``jitter_deg`` per axis) about the VBC, translation +-``jitter_mm``.

Vertebra k moves by T_k (4x4 world -> world): x -> R_k (x - c_k) + c'_k. Ground truth: pose'_k = T_k @ pose_k
(mesh and landmarks unchanged in the local frame).

Volume (:func:`warp_volume`): backward map. On a coarse grid (~4 mm) the source of output point x is
y(x) = (sum_k w_k T_k^-1 x + w_0 x) / (sum_k w_k + w_0), w_k = exp(-d_k^2 / (2 sigma^2)) with d_k the distance
of x to moved vertebra k's surface, w_0 = exp(-D0^2 / (2 sigma^2)) (tissue farther than ~D0 stays put); the
displacement is upsampled trilinearly and HU resampled (torch grid_sample, trilinear). Then each moved
vertebra's own voxels are overwritten exactly rigidly: where label_k(T_k^-1 x) (nearest) holds, HU(x) =
HU(T_k^-1 x). Labels are warped the same way (nearest).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..anatomy.labels import level_index
from ..anatomy.vertebra import VertebraModel
from ..geometry.pose import apply_transform, euler_to_matrix, invert_rigid
from .ct import load_ct
from .geometry import CArmGeometry, biplanar_views, default_isocentre
from .models import ct_vertebra_models
from .shape_variation import deform_model, random_shape_variation


def _axis_angle(axis, deg):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    a = np.deg2rad(deg)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * k @ k


def deformity_angles(levels, cobb_deg, apex, half_span, apex_rotation_deg):
    """(tilt phi_k, axial alpha_k) in degrees per level (see module doc)."""
    s_a = level_index(apex)
    phi, alpha = {}, {}
    for lv in levels:
        ds = level_index(lv) - s_a
        phi[lv] = (0.5 * cobb_deg * np.sin(np.pi * (-ds) / (2 * half_span))) if abs(ds) <= 2 * half_span else 0.0
        alpha[lv] = (-apex_rotation_deg * np.cos(np.pi * ds / (2 * half_span))) if abs(ds) <= half_span else 0.0
    return phi, alpha


def deformity_transforms(models, cobb_deg=0.0, apex="T8", half_span=4, apex_rotation_deg=None,
                         jitter_deg=0.0, jitter_mm=0.0, rng=None):
    """{level: T (4x4 world -> world)} moving each vertebra of ``models`` (undeformed) into the deformity."""
    levels = sorted(models, key=level_index)
    rot_apex = 0.4 * cobb_deg if apex_rotation_deg is None else apex_rotation_deg
    phi, alpha = deformity_angles(levels, cobb_deg, apex, half_span, rot_apex)
    centres = {lv: models[lv].pose[:3, 3].copy() for lv in levels}
    new_c = {levels[-1]: centres[levels[-1]]}
    for up, down in zip(levels[-2::-1], levels[:0:-1]):
        mean_tilt = 0.5 * (phi[up] + phi[down])
        new_c[up] = new_c[down] + _axis_angle([0, 1, 0], mean_tilt) @ (centres[up] - centres[down])
    rng = np.random.default_rng(0) if rng is None else rng
    out = {}
    for lv in levels:
        z_axis = models[lv].pose[:3, 2] / np.linalg.norm(models[lv].pose[:3, 2])
        rot = _axis_angle([0, 1, 0], phi[lv]) @ _axis_angle(z_axis, alpha[lv])
        jr = euler_to_matrix(rng.uniform(-jitter_deg, jitter_deg, 3)) if jitter_deg else np.eye(3)
        jt = rng.uniform(-jitter_mm, jitter_mm, 3) if jitter_mm else np.zeros(3)
        t = np.eye(4)
        t[:3, :3] = jr @ rot
        t[:3, 3] = new_c[lv] + jt - t[:3, :3] @ centres[lv]
        out[lv] = t
    return out


_TENSORS = {}


def _as_tensor(volume):
    """(1, 1, I, J, K) float32 torch view of a read-only CT array (converted once per array)."""
    import torch

    key = id(volume)
    if key not in _TENSORS or _TENSORS[key][0] is not volume:
        if len(_TENSORS) >= 4:
            _TENSORS.clear()
        _TENSORS[key] = (volume, torch.from_numpy(np.ascontiguousarray(volume, np.float32))[None, None])
    return _TENSORS[key][1]


def _grid_sample(vol, idx, mode):
    """Sample a (1, 1, I, J, K) tensor at continuous voxel indices idx (..., 3) -> (...) float32 (edge
    values outside)."""
    import torch

    shape = np.array(vol.shape[2:], np.float32)
    g = 2.0 * np.asarray(idx, np.float32) / (shape - 1) - 1.0
    g = torch.from_numpy(np.ascontiguousarray(g[..., ::-1])).reshape(1, 1, 1, -1, 3)
    out = torch.nn.functional.grid_sample(vol, g, mode=mode, padding_mode="border", align_corners=True)
    return out.reshape(np.shape(idx)[:-1]).numpy()


class VertebraMotion:
    """How one vertebra moves from the CT into a variant: shape variation D in its local frame (undeformed
    pose P), then the rigid deformity T. World forward map x -> T P D(P^-1 x); backward y -> P D^-1(P^-1 T^-1 y)."""

    def __init__(self, transform, pose, variation=None):
        self.transform = np.asarray(transform, float)
        self.pose = np.asarray(pose, float)
        self.variation = variation

    def forward(self, x):
        """Original world points (n, 3) -> variant world points."""
        if self.variation is not None:
            x = apply_transform(self.pose, self.variation(apply_transform(invert_rigid(self.pose), x)))
        return apply_transform(self.transform, x)

    def backward(self, y):
        """Variant world points (n, 3) -> original world points (where to sample the CT)."""
        x = apply_transform(invert_rigid(self.transform), y)
        if self.variation is not None:
            x = apply_transform(self.pose, self.variation.inverse(apply_transform(invert_rigid(self.pose), x)))
        return x


def _blended_displacement(ct, models, motions, sigma_mm, background_mm, step):
    """Coarse backward displacement (voxels) of the tissue: the motions blended by surface distance."""
    from scipy.spatial import cKDTree

    shape = np.array(ct.shape)
    n_c = np.ceil((shape - 1) / step).astype(int) + 1
    ci = [np.arange(n) * s for n, s in zip(n_c, step)]
    cidx = np.stack(np.meshgrid(*ci, indexing="ij"), axis=-1).reshape(-1, 3).astype(float)
    x = ct.voxel_to_world(cidx)
    w0 = np.exp(-0.5 * (background_mm / sigma_mm) ** 2)
    num = w0 * x
    den = np.full(len(x), w0)
    for lv, motion in motions.items():
        verts = motion.forward(apply_transform(models[lv].pose, models[lv].mesh.outer))
        d, _ = cKDTree(verts).query(x, distance_upper_bound=4 * sigma_mm)
        w = np.exp(-0.5 * (np.minimum(d, 4 * sigma_mm) / sigma_mm) ** 2)
        w[~np.isfinite(d)] = 0.0
        near = w > 0
        num[near] += w[near, None] * motion.backward(x[near])
        den += w
    src = ct.world_to_voxel(num / den[:, None])
    return (src - cidx).reshape(*n_c, 3), n_c


def _resample_tissue(ct, hu, labels, disp, n_c, step):
    """Resample HU (trilinear) and labels (nearest) in place where the coarse displacement moves."""
    import torch

    shape = np.array(ct.shape)
    moving = np.linalg.norm(disp, axis=-1) > 0.02
    if not moving.any():
        return
    cm = np.argwhere(moving)
    lo = np.maximum((cm.min(axis=0) - 1) * step, 0)
    hi = np.minimum((cm.max(axis=0) + 1) * step + 1, shape)
    # full-res displacement inside [lo, hi) by trilinear upsampling of the coarse field (torch, float32)
    f32 = torch.float32
    axes = [torch.arange(a, b, dtype=f32) for a, b in zip(lo, hi)]
    gi, gj, gk = torch.meshgrid(*axes, indexing="ij")
    norm_c = [2.0 / (float(st) * (n - 1)) for st, n in zip(step, n_c)]
    grid = torch.stack([gk * norm_c[2] - 1, gj * norm_c[1] - 1, gi * norm_c[0] - 1], dim=-1)[None]
    dt = torch.from_numpy(np.ascontiguousarray(np.moveaxis(disp, -1, 0), np.float32))[None]
    dfull = torch.nn.functional.grid_sample(dt, grid, mode="bilinear", align_corners=True)[0]  # (3, ...)
    norm_v = [2.0 / float(n - 1) for n in shape]
    grid = torch.stack([(gk + dfull[2]) * norm_v[2] - 1, (gj + dfull[1]) * norm_v[1] - 1,
                        (gi + dfull[0]) * norm_v[0] - 1], dim=-1)[None]
    del gi, gj, gk, dfull
    sl = tuple(slice(a, b) for a, b in zip(lo, hi))
    sample = torch.nn.functional.grid_sample
    hu[sl] = sample(_as_tensor(ct.hu), grid, mode="bilinear", padding_mode="border",
                    align_corners=True)[0, 0].numpy()
    labels[sl] = sample(_as_tensor(ct.labels), grid, mode="nearest", padding_mode="border",
                        align_corners=True)[0, 0].numpy().astype(np.uint8)


def _move_vertebra_voxels(ct, hu, labels, level, motion, margin_mm=6.0):
    """Overwrite the moved vertebra's own voxels exactly: where label_k(backward(y)) holds,
    HU(y) = HU(backward(y)) (the rigid part is exact; the shape variation through its inverse)."""
    from scipy import ndimage

    shape = np.array(ct.shape)
    lid = ct.level_ids[level]
    bb = ndimage.find_objects((ct.labels == lid).astype(np.uint8))[0]
    corners = ct.voxel_to_world(np.array([[b.start - 2 for b in bb], [b.stop + 1 for b in bb]]))
    box = np.stack(np.meshgrid(*corners.T, indexing="ij"), axis=-1).reshape(-1, 3)
    moved = motion.forward(box)
    margin = margin_mm / ct.spacing
    bidx = ct.world_to_voxel(moved)
    blo = np.clip(np.floor(bidx.min(axis=0) - margin).astype(int), 0, shape)
    bhi = np.clip(np.ceil(bidx.max(axis=0) + margin).astype(int) + 1, 0, shape)
    grid = np.stack(np.meshgrid(*[np.arange(a, b, dtype=float) for a, b in zip(blo, bhi)], indexing="ij"),
                    axis=-1)
    srcv = ct.world_to_voxel(motion.backward(ct.voxel_to_world(grid.reshape(-1, 3)))).reshape(grid.shape)
    srcv = srcv.astype(np.float32)
    lab = _grid_sample(_as_tensor(ct.labels), srcv, "nearest").astype(np.uint8)
    own = lab == lid
    bsl = tuple(slice(a, b) for a, b in zip(blo, bhi))
    sub_hu, sub_lab = hu[bsl], labels[bsl]
    sub_lab[sub_lab == lid] = 0
    sub_hu[own] = _grid_sample(_as_tensor(ct.hu), srcv[own], "bilinear")
    sub_lab[own] = lid


def warp_volume(ct, models, motions, sigma_mm=12.0, background_mm=50.0, coarse_step=(6, 6, 2)):
    """Deformed (hu, labels) arrays (see module doc). ``models``: undeformed VertebraModels (for their
    surfaces), ``motions``: {level: :class:`VertebraMotion`} (or 4x4 world -> world rigid transforms)."""
    motions = {lv: m if isinstance(m, VertebraMotion) else VertebraMotion(m, models[lv].pose)
               for lv, m in motions.items()}
    step = np.array(coarse_step)
    hu = np.array(ct.hu, np.float32)
    labels = np.array(ct.labels)
    disp, n_c = _blended_displacement(ct, models, motions, sigma_mm, background_mm, step)
    _resample_tissue(ct, hu, labels, disp, n_c, step)
    for lv, motion in motions.items():
        _move_vertebra_voxels(ct, hu, labels, lv, motion)
    return hu, labels


@dataclass
class PhantomVariant:
    """A deformed patient: ``hu`` / ``labels`` arrays on the CT grid ``affine``, ground-truth ``models``
    {level: VertebraModel with pose'_k = T_k @ pose_k}, the applied ``transforms`` {level: 4x4 world},
    ``views`` {"pa", "lat": ProjectionModel} and the parameters."""

    hu: np.ndarray
    labels: np.ndarray
    affine: np.ndarray
    models: dict
    transforms: dict
    views: dict
    params: dict = field(default_factory=dict)


def vertebra_motions(base, transforms, shape_variation=0.0, seed=0):
    """{level: VertebraMotion} and the moved ground-truth models {level: VertebraModel}. With
    ``shape_variation`` > 0 each vertebra's shape is varied (:mod:`.shape_variation`, amplitudes scaled by
    it; seeded per level) and the ground truth carries the varied mesh, landmarks and re-derived frame."""
    motions, moved = {}, {}
    for lv, m in base.items():
        variation = None
        if shape_variation > 0:
            rng = np.random.default_rng([seed, 2, level_index(lv)])
            variation = random_shape_variation(m.mesh.outer, rng, amplitude=shape_variation)
            m, _ = deform_model(m, variation)
        motions[lv] = VertebraMotion(transforms[lv], base[lv].pose, variation)
        moved[lv] = VertebraModel(lv, m.mesh, m.landmarks_local, transforms[lv] @ m.pose, m.shape_coefficients)
    return motions, moved


def _rigid_motion(rng, mm, deg, centre):
    """4x4 world: a rotation of U(+-``deg``) per axis about ``centre``, then a shift of U(+-``mm``) per axis."""
    t = np.eye(4)
    t[:3, :3] = euler_to_matrix(rng.uniform(-deg, deg, 3))
    t[:3, 3] = centre + rng.uniform(-mm, mm, 3) - t[:3, :3] @ centre
    return t


def patient_motion(models, transforms, variant_seed, motion_seed, global_mm=2.0, global_deg=1.5, relative_mm=1.0,
                   relative_deg=1.0):
    """The deformity ``transforms`` {level: 4x4} of ``models`` after the patient moved a little between two
    exposures: a global rigid motion about the spine's centre (U(+-``global_mm``), U(+-``global_deg``) per
    axis), then each vertebra relative to the others about its body centre (U(+-``relative_mm``),
    U(+-``relative_deg``)); seeded by (``variant_seed``, ``motion_seed``)."""
    rng = np.random.default_rng([variant_seed, int(motion_seed), 5])
    centre = np.mean([(transforms[lv] @ models[lv].pose)[:3, 3] for lv in models], axis=0)
    glob = _rigid_motion(rng, global_mm, global_deg, centre)
    moved = {}
    for lv in sorted(models):
        c = (transforms[lv] @ models[lv].pose)[:3, 3]
        moved[lv] = glob @ _rigid_motion(rng, relative_mm, relative_deg, c) @ transforms[lv]
    return moved


def make_variant(seed=0, cobb_deg=0.0, apex="T8", half_span=4, apex_rotation_deg=None, jitter_deg=1.0,
                 jitter_mm=0.5, view_jitter=True, geometry=CArmGeometry(), levels=None, warp=True,
                 shape_variation=0.0, motion_seed=None):
    """One seeded variant of the real CT (cobb 0 with zero jitters, ``view_jitter=False`` and
    ``shape_variation=0`` = the undeformed CT). ``shape_variation`` scales the per-vertebra anatomical
    variation (1.0: published inter-subject amplitudes; 0: the CT's own shapes). ``motion_seed``: the same
    patient (anatomy, deformity, C-arm) after it moved (:func:`patient_motion` with its default amplitudes).
    ``warp=False`` skips resampling the volume (ground truth only)."""
    ct = load_ct()
    base = ct_vertebra_models(levels)
    rng = np.random.default_rng(seed)
    transforms = deformity_transforms(base, cobb_deg, apex, half_span, apex_rotation_deg, jitter_deg,
                                      jitter_mm, rng)
    if motion_seed is not None:
        transforms = patient_motion(base, transforms, seed, motion_seed)
    motions, moved = vertebra_motions(base, transforms, shape_variation, seed)
    identity = shape_variation <= 0 and all(np.allclose(t, np.eye(4)) for t in transforms.values())
    if identity or not warp:
        hu, labels = ct.hu, ct.labels
    else:
        hu, labels = warp_volume(ct, base, motions)
    views = biplanar_views(default_isocentre(base), geometry, rng=np.random.default_rng([seed, 1])
                           if view_jitter else None)
    params = {"seed": seed, "cobb_deg": cobb_deg, "apex": apex, "half_span": half_span,
              "apex_rotation_deg": 0.4 * cobb_deg if apex_rotation_deg is None else apex_rotation_deg,
              "jitter_deg": jitter_deg, "jitter_mm": jitter_mm, "view_jitter": view_jitter,
              "shape_variation": shape_variation, "motion_seed": motion_seed}
    return PhantomVariant(hu, labels, ct.affine, moved, transforms, views, params)
