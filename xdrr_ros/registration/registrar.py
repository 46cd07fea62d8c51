# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""A long-lived helper for the registration node: one renderer, the vertebra models added once, then one
:func:`~xdrr_ros.registration.optimiser.register` call per vertebra and frame.

    reg = VertebraRegistrar(RegistrationConfig())
    reg.add_model("L1", mesh, landmarks_local, shape_model=None)       # once per level
    result = reg.register("L1", patch_views, targets, initial_pose)    # per frame (patch views + DRR patches)
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from .optimiser import COARSE_SUFFIX, RegistrationConfig, add_registration_object, register
from .result import RegistrationResult


class VertebraRegistrar:
    """Holds a :class:`~xdrr_ros.drr.renderer.MeshDRRRenderer` and the models; not thread-safe (one GL
    context per process: call from one thread)."""

    def __init__(self, config=None, renderer=None):
        import cma  # noqa: F401 - now, not in the first fit: pycma loads matplotlib and scipy.stats (about 1 s)

        self.config = config or RegistrationConfig()
        self._renderer = renderer
        self._models = {}

    @property
    def renderer(self):
        """The renderer holding the models (None before the first :meth:`add_model`); after a
        :meth:`register` call its views are that call's patch views."""
        return self._renderer

    @property
    def levels(self):
        """Labels of the models added."""
        return tuple(self._models)

    def add_model(self, label, mesh, landmarks_local, shape_model=None):
        """Add (or replace) the model of ``label``: its :class:`TwoLayerMesh` in the local frame, its
        landmarks (4, 3) and optionally its :class:`ShapeModel` (needed for non-rigid)."""
        if self._renderer is None:
            from ..drr.renderer import MeshDRRRenderer

            self._renderer = MeshDRRRenderer()
        modes = None if shape_model is None else shape_model.modes
        add_registration_object(self._renderer, label, mesh, modes=modes, coarse_faces=self.config.coarse_faces)
        self._models[label] = (np.asarray(landmarks_local, dtype=float), shape_model)

    def remove_model(self, label):
        """Drop the model of ``label`` and its renderer objects (the mesh and its coarse twin)."""
        del self._models[label]
        self._renderer.remove_object(label)
        if label + COARSE_SUFFIX in self._renderer.object_names:
            self._renderer.remove_object(label + COARSE_SUFFIX)

    def register(self, label, views, targets, initial_pose, weights=None, auxiliary_targets=None, **overrides):
        """Register ``label`` onto ``targets`` (V, H, W) seen through the patch ``views``; ``overrides`` replace
        :class:`RegistrationConfig` fields for this call (e.g. ``mode='nonrigid'``, ``metric='NGI'``, or a
        rigid fit at a ``fixed_shape`` of the level's shape model).
        ``auxiliary_targets``: the second target per view (see :func:`register`).
        A level without a model is SKIPPED; otherwise :func:`register` decides (FAILED on unusable input,
        e.g. non-rigid without a shape model)."""
        if label not in self._models:
            return RegistrationResult.skipped(initial_pose, f"no model for {label}")
        landmarks, shape_model = self._models[label]
        cfg = replace(self.config, **overrides)
        return register(self._renderer, label, views, targets, initial_pose, cfg, weights=weights,
                        shape_model=shape_model if cfg.mode == "nonrigid" or cfg.fixed_shape else None,
                        landmarks_local=landmarks, auxiliary_targets=auxiliary_targets)
