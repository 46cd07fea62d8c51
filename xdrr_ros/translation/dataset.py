# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The paired phantom dataset: X-ray patch (input) -> ground-truth 3-channel DRR patch (target).

Variants (:func:`variant_recipe`): each seed draws a scoliotic posture (Cobb 0-50 deg either side, apex T5-T10,
half span 3-5 levels, axial rotation 0.2-0.6 x Cobb), per-vertebra jitter, C-arm jitter and the anatomical
shape variation of :mod:`xdrr_ros.phantom.shape_variation` (so every variant has its own vertebra shapes).
Splits by seed: :data:`TRAIN_SEEDS` (``--train-variants N``: the first N of :data:`TRAIN_SEED_POOL`),
:data:`VALIDATION_SEEDS` (model selection); evaluations and the demo
use other seeds. Splits by level: :data:`HELD_OUT_LEVELS` are never the middle vertebra of a training pair
(they do appear, partly, as the superior / inferior neighbour of the adjacent levels' patches, unless they are
the sampler's ``unsupervised_levels``: the strict hold-out, where their pixels carry no target at all).

Per variant and view the cache holds two line-integral images of the full detector (the ``soft`` and
``bone`` parts of :mod:`xdrr_ros.translation.appearance`, float16) and the ground-truth models (their varied
meshes, landmarks, poses): ``cache_dir()/translator_data/<ct stamp>/<seed>-<size>.npz``, built once.

Pairs (:class:`PairSampler`): crop geometry from :func:`xdrr_ros.geometry.patch.vertebra_patch_transform`,
turned upright along the vertebra's projected axis (``align``, the default; ``align=False``: image axes, the
crops of the weights before 2026-12-14 23:00), with the paper's augmentation (crop centre +-5 mm, scale
0.9-1.1, in-plane rotation +-20 deg), the target rendered with the same patch view (Eq. 2 mesh DRR of the
superior / middle / inferior ground-truth meshes), then one endplate homography (+-5 deg per endplate)
applied to input and target alike: paired by construction. Input appearance randomised
(:func:`randomised_xray`) or the phantom's standard radiograph (:func:`standard_display`, what ``xdrr
simulate`` and the demo produce). With ``prior_templates`` (a prior-guided translator, :mod:`.prior`) the
input also carries the mesh DRRs of the displaced mean shapes, the crop is about the displaced middle one,
and the elastic and endplate warps change the X-ray and target only (the prior is what the pipeline
believed, not the anatomy).
"""
from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field, replace

import numpy as np

from .. import cache_dir
from ..anatomy.vertebra import TwoLayerMesh, VertebraModel
from ..geometry.patch import vertebra_patch_field_mm, vertebra_patch_transform
from ..geometry.projection import VIEW_NAMES, ProjectionModel
from .appearance import AppearanceRanges, normalise_patch, randomised_xray
from .patches import crop_patch, elastic_field, endplate_homography, warp_elastic, warp_patch
from .prior import displaced_prior, level_drrs, prior_patch, trio, trio_channels
from .training import to_network

TRAIN_SEED_POOL = range(100, 200)          # seeds reserved for training variants (never evaluated on)
TRAIN_SEEDS = tuple(TRAIN_SEED_POOL[:16])  # the default training set

VALIDATION_SEEDS = (200, 201)
HELD_OUT_LEVELS = ("T4", "T8", "L1")
DETECTOR_SIZE = 1024
DATA_VERSION = "translator-data-2"
ELASTIC_CORRELATION_PX = 12.0   # of the elastic augmentation's field: about 8 mm at the patch scale
CONTEXT_FILL_HU = 40.0   # soft tissue in place of the vertebrae in the context line integrals


def training_seeds(n=len(TRAIN_SEEDS)):
    """The first ``n`` training seeds of :data:`TRAIN_SEED_POOL` (default: :data:`TRAIN_SEEDS`)."""
    if not 1 <= n <= len(TRAIN_SEED_POOL):
        raise ValueError(f"between 1 and {len(TRAIN_SEED_POOL)} training variants, got {n}")
    return tuple(TRAIN_SEED_POOL[:n])


@dataclass(frozen=True)
class Augmentation:
    """The paper's augmentation ranges (Sec. III.C); ``mirror``: probability of mirroring a pair left-right
    in the patch; ``elastic_px``: RMS displacement (patch px) of a smooth random warp of each pair
    (:func:`~.patches.elastic_field`, correlation :data:`ELASTIC_CORRELATION_PX`) that gives every pair
    vertebra shapes of its own (neither is the paper's; both off by default)."""

    shift_mm: float = 5.0
    scale: tuple = (0.9, 1.1)
    rotation_deg: float = 20.0
    endplate_deg: float = 5.0
    mirror: float = 0.0
    elastic_px: float = 0.0


NO_AUGMENTATION = Augmentation(0.0, (1.0, 1.0), 0.0, 0.0)


def evaluation_seeds(seed, n):
    """Seeds of ``n`` evaluation variants for an evaluation seed: 1000 + 100 seed + k, disjoint from the
    training and validation seeds."""
    if seed < 0:
        raise ValueError("evaluation seeds are >= 0")
    return tuple(1000 + 100 * int(seed) + k for k in range(int(n)))


def case_seeds(seed, n, validation=False):
    """Seeds of ``n`` cases of an experiment: :func:`evaluation_seeds`, or with ``validation`` the first ``n``
    :data:`VALIDATION_SEEDS` (model selection: never evaluated on, never trained on)."""
    if not validation:
        return evaluation_seeds(seed, n)
    if not 1 <= n <= len(VALIDATION_SEEDS):
        raise ValueError(f"between 1 and {len(VALIDATION_SEEDS)} validation variants, got {n}")
    return VALIDATION_SEEDS[:n]


def variant_recipe(seed):
    """Keyword arguments of :func:`xdrr_ros.phantom.variants.make_variant` for a dataset seed."""
    rng = np.random.default_rng([seed, 31])
    cobb = float(rng.uniform(0.0, 50.0) * rng.choice([-1.0, 1.0]))
    return dict(seed=seed, cobb_deg=cobb, apex=str(rng.choice(["T5", "T6", "T7", "T8", "T9", "T10"])),
                half_span=int(rng.integers(3, 6)), apex_rotation_deg=float(rng.uniform(0.2, 0.6) * cobb),
                jitter_deg=1.5, jitter_mm=0.7, shape_variation=1.0)


@dataclass
class VariantData:
    """One variant's detector line integrals per view and its ground-truth models."""

    seed: int
    views: dict          # {view name: ProjectionModel}
    soft: dict           # {view name: (H, W) float16}
    bone: dict
    models: dict         # {level: VertebraModel (world pose)}
    context: dict = field(default_factory=dict)  # {view name: (soft, bone)} without the vertebrae (context_data)

    def line_integral(self, view):
        """The physical line integral (H, W) float32 of ``view``: soft + :data:`~xdrr_ros.phantom.xray.BONE_SLOPE`
        x bone (the same attenuation as :func:`~xdrr_ros.phantom.xray.hu_to_mu`)."""
        from ..phantom.xray import BONE_SLOPE

        return self.soft[view].astype(np.float32) + np.float32(BONE_SLOPE) * self.bone[view].astype(np.float32)


def _ct_stamp():
    from ..phantom.ct import data_dir

    st = [os.stat(data_dir() / n) for n in ("cxr.nii.gz", "mask.nii.gz")]
    return hashlib.sha1(json.dumps([[s.st_size, int(s.st_mtime)] for s in st]).encode()).hexdigest()[:10]


def _cache_path(seed, size):
    return cache_dir() / "translator_data" / f"{DATA_VERSION}-{_ct_stamp()}" / f"{seed}-{size}.npz"


def build_variant_data(seed, size=DETECTOR_SIZE):
    """Simulate one variant (no cache): line integrals of both views, ground-truth models."""
    from ..phantom.geometry import CArmGeometry
    from ..phantom.variants import make_variant

    variant = make_variant(geometry=CArmGeometry().scaled(size), **variant_recipe(seed))
    soft, bone = soft_bone_integrals(variant.hu, variant.affine, variant.views)
    return VariantData(seed, {n: variant.views[n] for n in VIEW_NAMES}, soft, bone, variant.models)


def soft_bone_integrals(hu, affine, views):
    """({view: soft}, {view: bone}) float16 line integrals of a HU volume (module doc of :mod:`.appearance`)."""
    from ..phantom.xray import line_integrals, soft_bone_mu

    soft_mu, bone_mu = soft_bone_mu(hu)
    soft = {n: line_integrals(soft_mu, affine, views[n]).astype(np.float16) for n in VIEW_NAMES}
    bone = {n: line_integrals(bone_mu, affine, views[n]).astype(np.float16) for n in VIEW_NAMES}
    return soft, bone


def build_context_data(seed, size=DETECTOR_SIZE):
    """{view: (soft, bone)} of variant ``seed`` with every labelled vertebra (:func:`spine_mask`; its voxels
    above :data:`CONTEXT_FILL_HU`) replaced by soft tissue of that HU: the context (ribs, organs, soft tissue)
    that :class:`PairSampler` can shift against the spine (no cache)."""
    from ..phantom.ct import read_structures
    from ..phantom.geometry import CArmGeometry
    from ..phantom.variants import make_variant

    variant = make_variant(geometry=CArmGeometry().scaled(size), **variant_recipe(seed))
    spine = spine_mask(variant.labels, list(read_structures().values()))
    filled = np.where(spine & (variant.hu > CONTEXT_FILL_HU), np.float32(CONTEXT_FILL_HU), variant.hu)
    soft, bone = soft_bone_integrals(filled, variant.affine, variant.views)
    return {n: (soft[n], bone[n]) for n in VIEW_NAMES}


def spine_mask(labels, vertebra_ids):
    """Voxels of the labelled vertebrae dilated by 2 voxels across the slices (axes 0, 1) and 1 along them:
    TotalSegmentator's masks leave the cortical rim outside (about a fifth of a vertebra's bone voxels)."""
    from scipy import ndimage

    mask = ndimage.binary_dilation(np.isin(labels, vertebra_ids))
    in_plane = np.zeros((3, 3, 3), bool)
    in_plane[:, 1, 1] = in_plane[1, :, 1] = True
    return ndimage.binary_dilation(mask, structure=in_plane)


def _save(path, data):
    arrays = {}
    for n in VIEW_NAMES:
        v = data.views[n]
        arrays.update({f"{n}_p": v.p, f"{n}_wh": np.array([v.width, v.height]), f"{n}_soft": data.soft[n],
                       f"{n}_bone": data.bone[n]})
    for lv, m in data.models.items():
        arrays.update({f"m_{lv}_outer": m.mesh.outer, f"m_{lv}_inner": m.mesh.inner, f"m_{lv}_faces": m.mesh.faces,
                       f"m_{lv}_landmarks": m.landmarks_local, f"m_{lv}_pose": m.pose})
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.npz")
    np.savez(tmp, levels=np.array(list(data.models)), **arrays)
    os.replace(tmp, path)


def _load(path, seed):
    with np.load(path) as z:
        views = {n: ProjectionModel(z[f"{n}_p"], *map(int, z[f"{n}_wh"])) for n in VIEW_NAMES}
        models = {}
        for lv in z["levels"].tolist():
            mesh = TwoLayerMesh(z[f"m_{lv}_outer"], z[f"m_{lv}_inner"], z[f"m_{lv}_faces"].astype(np.int32))
            models[lv] = VertebraModel(lv, mesh, z[f"m_{lv}_landmarks"], z[f"m_{lv}_pose"])
        return VariantData(seed, views, {n: z[f"{n}_soft"] for n in VIEW_NAMES},
                           {n: z[f"{n}_bone"] for n in VIEW_NAMES}, models)


def variant_data(seed, size=DETECTOR_SIZE):
    """:class:`VariantData` of a seed, from the cache or built (and cached) now."""
    path = _cache_path(seed, size)
    if path.exists():
        try:
            return _load(path, seed)
        except (OSError, ValueError, KeyError):
            pass
    data = build_variant_data(seed, size)
    _save(path, data)
    return data


def context_data(seed, size=DETECTOR_SIZE):
    """:func:`build_context_data` of a seed, from the cache (``<seed>-<size>-context.npz`` beside the
    variant's) or built (and cached) now."""
    path = _cache_path(seed, size).with_name(f"{seed}-{size}-context.npz")
    if path.exists():
        try:
            with np.load(path) as z:
                return {n: (z[f"{n}_soft"], z[f"{n}_bone"]) for n in VIEW_NAMES}
        except (OSError, ValueError, KeyError):
            pass
    context = build_context_data(seed, size)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.npz")
    np.savez(tmp, **{f"{n}_{part}": context[n][i] for n in VIEW_NAMES for i, part in enumerate(("soft", "bone"))})
    os.replace(tmp, path)
    return context


def load_variants(seeds, size=DETECTOR_SIZE, progress=True, context=False):
    """[VariantData] for ``seeds`` (built where missing, with a progress bar); ``context``: with their
    :func:`context_data` too."""
    from tqdm import tqdm

    out = []
    for s in tqdm(list(seeds), desc="phantom variants", disable=not progress):
        data = variant_data(s, size)
        out.append(replace(data, context=context_data(s, size)) if context else data)
    return out


def standard_display(data, view, seed=0):
    """The phantom's standard radiograph of ``view`` (the ``xdrr simulate`` / demo defaults: 1e5 photons,
    5 % scatter, unsharp mask, percentile window), float32 [0, 1], bone bright."""
    from ..phantom.xray import detector_response, display_image

    log_img = detector_response(data.line_integral(view), photons=1e5, scatter_fraction=0.05,
                                rng=np.random.default_rng([data.seed, seed]))
    return display_image(log_img)[0]


UNSUPERVISED_DILATION_PX = 2


def mask_unsupervised(target, silhouettes):
    """``target`` (C, S, S) with NaN (no supervision) where ``silhouettes`` (S, S, the DRR of the levels
    that must not be learnt) is > 0, dilated by :data:`UNSUPERVISED_DILATION_PX`."""
    import cv2

    k = 2 * UNSUPERVISED_DILATION_PX + 1
    hidden = cv2.dilate((silhouettes > 0).astype(np.uint8), np.ones((k, k), np.uint8)) > 0
    return np.where(hidden[None], np.float32(np.nan), target)


class PairSampler:
    """Paired (input, target) patches of one view from variants (see module doc). Targets are DRR values
    in mm, channels (superior, middle, inferior), zeros where a neighbour is absent. ``unsupervised_levels``:
    NaN (no supervision, :func:`mask_unsupervised`) wherever one of them shows in the patch (each is
    rendered into every patch, whatever the crop's size), in every channel: they are never learnt, not even
    as a neighbour or as the background of a patch two levels away (the strict hold-out)."""

    def __init__(self, variants, view, levels, size=128, augmentation=Augmentation(),
                 appearance=AppearanceRanges(), seed=0, render_threads=None, align=True, context_shift_mm=0.0,
                 highpass_px=0.0, unsupervised_levels=(), prior_templates=None):
        from ..drr.renderer import MeshDRRRenderer

        self.variants, self.view, self.size = list(variants), view, int(size)
        self.augmentation, self.appearance, self.align = augmentation, appearance, bool(align)
        self.unsupervised = frozenset(unsupervised_levels)
        self.context_shift_mm, self.highpass_px = float(context_shift_mm), float(highpass_px)
        if self.context_shift_mm > 0 and not all(d.context for d in self.variants):
            raise ValueError("context_shift_mm needs variants loaded with their context (load_variants(context=True))")
        self.rng = np.random.default_rng(seed)
        self.items = [(k, lv) for k, d in enumerate(self.variants) for lv in levels if lv in d.models]
        if not self.items:
            raise ValueError(f"no variant holds any of the levels {levels}")
        first = self.variants[0].views[view]
        self.renderer = MeshDRRRenderer([first.with_patch_transform(np.eye(3), self.size, self.size)],
                                        backend="cpu", threads=render_threads)
        for k, d in enumerate(self.variants):
            for lv, m in d.models.items():
                self.renderer.add_object(f"{k}/{lv}", m.mesh)
        self.prior_templates = dict(prior_templates or {})
        for lv, m in self.prior_templates.items():
            self.renderer.add_object(f"prior/{lv}", m.mesh)

    def _geometry(self, view, model, rng):
        """(crop transform, patch pixels per mm at the VBC) of one augmented crop about ``model`` in ``view``."""
        aug = self.augmentation
        shift = rng.uniform(-aug.shift_mm, aug.shift_mm, 3)
        scale = rng.uniform(*aug.scale)
        a, _ = vertebra_patch_transform(view, model, self.size, shift_mm=shift, scale=scale,
                                        rotation_deg=rng.uniform(-aug.rotation_deg, aug.rotation_deg),
                                        align=self.align)
        return a, self.size / (vertebra_patch_field_mm(model) * scale)

    def _shifted_context(self, data, a, soft, bone, px_per_mm, rng):
        """(soft, bone) patches whose context (everything but the vertebrae, :func:`context_data`) moved by a
        random in-plane offset of up to ``context_shift_mm`` per patch axis against the spine."""
        moved = np.eye(3)
        moved[:2, 2] = rng.uniform(-1.0, 1.0, 2) * self.context_shift_mm * px_per_mm
        moved = moved @ a
        return [patch - crop_patch(ctx, a, self.size) + crop_patch(ctx, moved, self.size)
                for patch, ctx in zip((soft, bone), data.context[self.view])]

    def target(self, k, level, a):
        """(4, size, size) ground-truth DRR patch of variant k's ``level`` in the patch of ``a``: the
        superior, middle and inferior channels, then the DRR of the unsupervised levels in the patch (for
        :func:`mask_unsupervised` once the pair is warped)."""
        data = self.variants[k]
        labels = trio(level, data.models)
        hidden = [x for x in sorted(self.unsupervised) if x in data.models and x not in labels]
        pview = data.views[self.view].with_patch_transform(a, self.size, self.size)
        imgs = level_drrs(self.renderer, pview, labels + hidden, data.models, key=lambda x: f"{k}/{x}")
        shape = (self.size, self.size)
        silhouettes = sum((imgs[x] for x in imgs if x in self.unsupervised), np.zeros(shape, np.float32))
        return np.concatenate([trio_channels(imgs, labels, shape), silhouettes[None]])

    def _priors(self, data, level, rng):
        """{label: displaced mean shape} of ``level`` and its neighbours (:mod:`.prior`), or None without
        prior templates."""
        if not self.prior_templates:
            return None
        return {x: displaced_prior(self.prior_templates[x], data.models[x].pose, rng)
                for x in trio(level, data.models) if x is not None and x in self.prior_templates}

    def pair(self, k, level, rng, display=None):
        """One (input (C, S, S), target (3, S, S) mm) pair of variant k's ``level``: the normalised X-ray,
        then with prior templates the :mod:`.prior` channels (the crop is then about the displaced middle
        prior, as at run time); ``display`` (the full standard radiograph) is cropped instead of a randomised
        formation when given."""
        data = self.variants[k]
        priors = self._priors(data, level, rng)
        a, px_per_mm = self._geometry(data.views[self.view], priors[level] if priors else data.models[level], rng)
        field = (elastic_field(self.size, self.augmentation.elastic_px, ELASTIC_CORRELATION_PX, rng)
                 if self.augmentation.elastic_px > 0 else None)
        if display is not None:
            xray = warp_elastic(crop_patch(display, a, self.size), field)
        else:
            soft = crop_patch(data.soft[self.view], a, self.size)
            bone = crop_patch(data.bone[self.view], a, self.size)
            if self.context_shift_mm > 0:
                soft, bone = self._shifted_context(data, a, soft, bone, px_per_mm, rng)
            # warped before the radiograph is formed, so that its noise is not resampled
            xray = randomised_xray(warp_elastic(soft, field), warp_elastic(bone, field), rng, self.appearance)
        target = warp_elastic(self.target(k, level, a), field)
        if self.augmentation.endplate_deg > 0:
            e = self.augmentation.endplate_deg
            h = endplate_homography(self.size, rng.uniform(-e, e), rng.uniform(-e, e))
            xray, target = warp_patch(xray, h), warp_patch(target, h)
        x = normalise_patch(xray, highpass_sigma_px=self.highpass_px)[None]
        if priors:
            pview = data.views[self.view].with_patch_transform(a, self.size, self.size)
            prior = prior_patch(self.renderer, pview, level, priors, key=lambda x: f"prior/{x}")
            x = np.concatenate([x, to_network(prior)])
        if self.augmentation.mirror > 0 and rng.uniform() < self.augmentation.mirror:
            x, target = np.ascontiguousarray(x[..., ::-1]), np.ascontiguousarray(target[..., ::-1])
        target = mask_unsupervised(target[:3], target[3]) if self.unsupervised else target[:3]
        return x, target

    def batch(self, n):
        """(inputs (n, C, S, S), targets (n, 3, S, S)) drawn with the sampler's generator."""
        picks = self.rng.integers(0, len(self.items), n)
        pairs = [self.pair(*self.items[i], self.rng) for i in picks]
        return np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs])


def fixed_pairs(variants, view, levels, size=128, shift_mm=3.0, seed=0, align=True, highpass_px=0.0,
                unsupervised_levels=(), prior_templates=None):
    """A deterministic evaluation set: every (variant, level) once, the standard radiograph cropped about
    the body centre moved by a seeded shift of up to ``shift_mm`` (as an initial model would be), no other
    augmentation; ``align`` / ``highpass_px``: the weights' ``crop_alignment`` / ``input_highpass_px``;
    ``unsupervised_levels``, ``prior_templates`` as :class:`PairSampler` (the crop shift then adds to the
    prior's displacement). Returns (inputs (n, C, S, S), targets (n, 3, S, S), [(seed, level)])."""
    sampler = PairSampler(variants, view, levels, size, replace(NO_AUGMENTATION, shift_mm=shift_mm), seed=seed,
                          align=align, highpass_px=highpass_px, unsupervised_levels=unsupervised_levels,
                          prior_templates=prior_templates)
    rng = np.random.default_rng([seed, 17])
    displays = {k: standard_display(d, view, seed) for k, d in enumerate(sampler.variants)}
    pairs = [sampler.pair(k, lv, rng, display=displays[k]) for k, lv in sampler.items]
    keys = [(sampler.variants[k].seed, lv) for k, lv in sampler.items]
    sampler.renderer.release()
    return np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs]), keys
