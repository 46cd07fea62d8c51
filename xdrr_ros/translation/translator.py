# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Inference with the shipped translator weights (paper Eq. 3): X-ray + view + vertebra models -> per
vertebra a 3-channel DRR-like patch (superior / middle / inferior, mm) with its patch transform.

Weights live in the package (``xdrr_ros/translation/weights/translator_<view>.pt``: the generator's
float16 state, its architecture and metadata: split, patch size, training command, date), or in the folder
``$XDRR_TRANSLATOR_WEIGHTS`` names (weights trained on another CT); nothing is fetched at run time.
:class:`TranslatorWeightsError` says clearly when a file is missing or does not match the requested view or
patch size.

Weights whose metadata says ``prior_input`` (``xdrr train translator --prior-input``, :mod:`.prior`) also see
the DRRs of the models passed to :meth:`Translator.translate` (at run time the initial models: mean shapes at
their initial poses) and of their neighbours among them; ``labels`` then picks which to translate.

Deterministic by default (eval mode: no dropout; instance normalisation has no running statistics), so the
same input gives bit-identical output. ``uncertainty_passes = K > 0`` adds K stochastic passes with only the
dropout layers active (seeded) and returns their per-pixel standard deviation (mm) next to the
deterministic prediction (the paper's future work; ``DrrPatch.uncertainty``).
"""
from __future__ import annotations

import datetime
import os
import pathlib
from dataclasses import dataclass

import numpy as np

from ..geometry.patch import DEFAULT_DILATION, vertebra_patch_transform
from .appearance import normalise_patch
from .patches import crop_patch
from .training import from_network

WEIGHTS_DIR = pathlib.Path(__file__).resolve().parent / "weights"


class TranslatorWeightsError(RuntimeError):
    """Missing, unreadable or mismatched translator weights."""


@dataclass
class TranslatedPatch:
    """One vertebra's translated patch: ``image`` (3, S, S) float32 mm, ``a`` (3x3 full px -> patch px),
    ``uncertainty`` (3, S, S) SD in mm or None, ``xray`` (S, S) the X-ray patch of the same crop
    (:meth:`Translator.xray_patch`: the registration's second target)."""

    image: np.ndarray
    a: np.ndarray
    uncertainty: np.ndarray | None = None
    xray: np.ndarray | None = None


def weights_path(view, weights_dir=None):
    """Path of one view's weights file in ``weights_dir``, else ``$XDRR_TRANSLATOR_WEIGHTS`` (a folder of
    weights trained on another CT), else the shipped ones."""
    folder = weights_dir or os.environ.get("XDRR_TRANSLATOR_WEIGHTS") or WEIGHTS_DIR
    return pathlib.Path(folder) / f"translator_{view}.pt"


def export_weights(generator, view, path, metadata):
    """Write a generator as shipped weights (float16 state + architecture + metadata)."""
    import torch

    state = {k: v.detach().to(torch.float16) for k, v in generator.state_dict().items()}
    meta = {"view": view, "exported": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            **metadata}
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"state_dict": state, "architecture": generator.config, "metadata": meta}, path)
    return path


def load_generator(view, size=None, weights_dir=None):
    """(UNetGenerator in eval mode, float32, metadata) of ``view``; raises TranslatorWeightsError."""
    import torch

    from .networks import UNetGenerator

    path = weights_path(view, weights_dir)
    if not path.exists():
        raise TranslatorWeightsError(f"no translator weights for view '{view}' at {path}; train them with "
                                     f"`xdrr train translator --view {view} --export {path}`")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
        meta, arch = blob["metadata"], blob["architecture"]
    except Exception as exc:  # noqa: BLE001 - any unreadable file is the same error for the user
        raise TranslatorWeightsError(f"cannot read translator weights {path}: {exc}") from exc
    if meta.get("view") != view:
        raise TranslatorWeightsError(f"{path} holds weights for view '{meta.get('view')}', not '{view}'")
    if size is not None and int(meta.get("patch_size", -1)) != int(size):
        raise TranslatorWeightsError(f"{path} was trained for {meta.get('patch_size')} px patches, "
                                     f"not {size} px")
    g = UNetGenerator(**arch)
    g.load_state_dict({k: v.float() for k, v in blob["state_dict"].items()})
    return g.eval(), meta


class Translator:
    """The per-view generators; :meth:`translate` crops and translates every vertebra of one view."""

    def __init__(self, views=("pa", "lat"), size=None, weights_dir=None, threads=None):
        import torch

        if threads:
            torch.set_num_threads(int(threads))
        self.generators, self.metadata = {}, {}
        for v in views:
            self.generators[v], self.metadata[v] = load_generator(v, size, weights_dir)
        self.size = int(self._shared("patch_size", None))
        self.dilation = float(self._shared("dilation", DEFAULT_DILATION))
        #: crops turned upright along each vertebra's projected axis (weights' ``crop_alignment``)
        self.align = self._shared("crop_alignment", "image") == "vertebra"
        #: per view, the sigma (patch px) of the input high-pass the weights were trained with (0: none)
        self.highpass_px = {v: float(meta.get("input_highpass_px", 0.0)) for v, meta in self.metadata.items()}
        #: prior-guided weights: the network also sees the models' mesh DRRs (:mod:`.prior`)
        self.prior_input = bool(self._shared("prior_input", False))
        self._prior_renderer, self._prior_meshes = None, {}

    def _shared(self, field, default):
        """The value of metadata ``field`` (``default`` where absent) that every view's weights agree on;
        raises TranslatorWeightsError naming the views where they disagree."""
        values = {v: meta.get(field, default) for v, meta in self.metadata.items()}
        if len(set(values.values())) > 1:
            found = ", ".join(f"'{v}' {value!r}" for v, value in values.items())
            raise TranslatorWeightsError(f"the translator weights of views {found} disagree on {field}")
        return next(iter(values.values()))

    def pair_settings(self, view_name):
        """Keyword arguments of :func:`~xdrr_ros.translation.dataset.fixed_pairs` / ``PairSampler`` that give
        the inputs this view's weights expect (crop alignment, input high-pass; for prior-guided weights the
        bundled CT's undeformed models as the levels' mean shapes)."""
        settings = {"align": self.align, "highpass_px": self.highpass_px[view_name]}
        if self.prior_input:
            from ..phantom.models import ct_vertebra_models

            settings["prior_templates"] = ct_vertebra_models()
        return settings

    def crop_transform(self, view, model):
        """3x3 full-image -> patch transform of ``model``'s crop in ``view`` (the weights' size, dilation and
        crop alignment)."""
        return vertebra_patch_transform(view, model, self.size, self.dilation, align=self.align)[0]

    def xray_patch(self, image, a, bone_bright=True):
        """The X-ray patch (S, S) float32 of the crop ``a`` (3x3 full image -> patch) of ``image``: z-scored,
        bone bright, without the network input's high-pass (the registration's second target)."""
        return normalise_patch(crop_patch(image, a, self.size), bone_bright)

    def _prior(self, patch_view, label, models):
        """The :mod:`.prior` channels (3, S, S) mm of ``label``'s patch: the DRRs of ``models`` (the initial
        ones) of it and its neighbours."""
        from ..drr.renderer import MeshDRRRenderer
        from .prior import prior_patch, trio

        if self._prior_renderer is None:
            self._prior_renderer = MeshDRRRenderer()
        for x in trio(label, models):
            if x is not None and self._prior_meshes.get(x) is not models[x].mesh:
                self._prior_renderer.add_object(x, models[x].mesh)
                self._prior_meshes[x] = models[x].mesh
        return prior_patch(self._prior_renderer, patch_view, label, models)

    def crops(self, image, view_name, view, models, bone_bright=True, labels=None):
        """{label: (network input (C, S, S), A, X-ray patch (S, S))} for the models (world poses; ``labels``:
        only these, default all) in view ``view_name``. The input: the normalised, high-passed X-ray patch, then
        for prior-guided weights the models' :mod:`.prior` channels; the X-ray patch: the same crop without the
        high-pass (:meth:`xray_patch`)."""
        from .training import to_network

        out = {}
        for label in models if labels is None else labels:
            a = self.crop_transform(view, models[label])
            crop = crop_patch(image, a, self.size)
            x = normalise_patch(crop, bone_bright, self.highpass_px[view_name])[None]
            if self.prior_input:
                prior = self._prior(view.with_patch_transform(a, self.size, self.size), label, models)
                x = np.concatenate([x, to_network(prior)])
            out[label] = (x, a, normalise_patch(crop, bone_bright))
        return out

    def run_network(self, view_name, inputs, uncertainty_passes=0, seed=0):
        """(prediction (N, 3, S, S) mm, SD (N, 3, S, S) mm or None) for network inputs (N, C, S, S) (or
        X-ray patches (N, S, S) of weights without a prior)."""
        import torch

        from .networks import set_dropout

        g = self.generators[view_name]
        inputs = np.ascontiguousarray(inputs, np.float32)
        x = torch.from_numpy(inputs[:, None] if inputs.ndim == 3 else inputs)
        with torch.no_grad():
            pred = from_network(g(x).numpy())
            if not uncertainty_passes:
                return pred, None
            with torch.random.fork_rng():
                torch.manual_seed(seed)
                set_dropout(g, True)
                try:
                    samples = np.stack([from_network(g(x).numpy()) for _ in range(int(uncertainty_passes))])
                finally:
                    set_dropout(g, False)
        return pred, samples.std(axis=0)

    def translate(self, image, view_name, view, models, bone_bright=True, uncertainty_passes=0, seed=0,
                  labels=None):
        """{label: TranslatedPatch} for every model (VertebraModel, world pose; at run time the initial
        models; ``labels``: only these, the others being a prior-guided translator's neighbours) in ``image``
        (H, W) of view ``view_name`` (its ProjectionModel ``view``), batched."""
        if view_name not in self.generators:
            raise TranslatorWeightsError(f"this translator has no weights for view '{view_name}' "
                                         f"(loaded: {sorted(self.generators)})")
        crops = self.crops(image, view_name, view, models, bone_bright, labels)
        if not crops:
            return {}
        labels = list(crops)
        pred, sd = self.run_network(view_name, np.stack([crops[lb][0] for lb in labels]), uncertainty_passes,
                                    seed)
        return {lb: TranslatedPatch(pred[i], crops[lb][1], None if sd is None else sd[i], crops[lb][2])
                for i, lb in enumerate(labels)}
