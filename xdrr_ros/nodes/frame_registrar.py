# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Registration of all vertebrae of one X-ray pair, for the registration node (no ROS here).

The core's :class:`~xdrr_ros.registration.spine_registrar.SpineRegistrar` over the node's current models:
with ``workers`` > 1 the vertebrae of a frame are spread over that many worker processes (each holds its own
registrar and one-thread renderer; the CMA-ES loop, serial Python, runs side by side too), with 1 they run
in this process, the renderer sharing each batch over the CPUs. Every registration seeds its own optimiser,
so the results are the same whatever the number of workers. For non-rigid registration each level gets a
shape model of ``shape_modes`` modes (:func:`~xdrr_ros.anatomy.shape_model.level_shape_model` of its mesh, as
``xdrr evaluate pipeline`` builds them). The registrar (and its workers) is made anew when a model's mesh or
landmarks, or the number of shape modes, change (a new initial-models message with other meshes), not per
frame.
"""
from __future__ import annotations

import threading

import numpy as np


class FrameRegistrar:
    """{label: (patch views, targets (V, H, W), initial pose)} -> {label: RegistrationResult}."""

    def __init__(self, config, workers: int = 1):
        self.config, self.workers = config, max(1, int(workers))
        self._models = {}       # label -> (mesh, landmarks_local)
        self._registrar, self._stale, self._shape_modes, self._shape_models = None, True, 0, {}
        self._lock = threading.Lock()

    def set_shape_modes(self, n):
        """Give every model a shape model of ``n`` modes (0: none, rigid and scale fits only)."""
        with self._lock:
            if int(n) != self._shape_modes:
                self._shape_modes, self._stale = int(n), True

    def set_models(self, models):
        """Use these {label: VertebraModel (mesh + landmarks)}; the registrar is remade if any changed."""
        with self._lock:
            for label, m in models.items():
                old = self._models.get(label)
                # landmarks through a message (world metres and back) differ from the model's by ~1e-13 mm
                if old is None or old[0] is not m.mesh or not np.allclose(old[1], m.landmarks_local, rtol=0.0,
                                                                          atol=1e-6):
                    self._models[label] = (m.mesh, np.asarray(m.landmarks_local, float))
                    self._stale = True

    def landmarks(self, label):
        """The local landmarks (4, 3) mm of a model."""
        return self._models[label][1]

    def mesh(self, label):
        """The TwoLayerMesh of a model."""
        return self._models[label][0]

    def shape_model(self, label):
        """The ShapeModel the registrar holds for a level (None: none, or not prepared)."""
        return self._shape_models.get(label)

    def prepare(self):
        """Make the registrar over the current models now (renderer objects, coarse meshes, worker processes),
        so the first frame does not pay for it (call from the thread that will register)."""
        from ..anatomy.shape_model import level_shape_model
        from ..registration.spine_registrar import SpineRegistrar

        with self._lock:
            if not self._stale:
                return
            n = self._shape_modes
            models = {k: (mesh, landmarks, level_shape_model(k, mesh, landmarks, n) if n else None)
                      for k, (mesh, landmarks) in self._models.items()}
            self._shape_models = {k: m[2] for k, m in models.items() if m[2] is not None}
            self._stale = False
        if self._registrar is not None:
            self._registrar.close()
        self._registrar = SpineRegistrar(self.config, models, self.workers) if models else None

    def register_frame(self, jobs, job_overrides=None, auxiliary_targets=None, **overrides):
        """Every job, results in the jobs' order (SKIPPED for a label without a model). ``job_overrides``
        {label: {field: value}} replace ``overrides`` fields for that job (a warm start's smaller search);
        ``auxiliary_targets`` {label: (V, H, W)}: the X-ray patches (``SpineRegistrar.register_all``)."""
        from ..registration import RegistrationResult

        self.prepare()
        known = [(k, *job) for k, job in jobs.items() if k in self._models]
        results = self._registrar.register_all(known, job_overrides, auxiliary_targets, **overrides) if known else {}
        return {k: results[k] if k in results else RegistrationResult.skipped(job[2], f"no model for {k}")
                for k, job in jobs.items()}

    def close(self):
        """Stop the worker processes."""
        if self._registrar is not None:
            self._registrar.close()
            self._registrar = None
        self._stale = True
