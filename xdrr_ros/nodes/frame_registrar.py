# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Registration of all vertebrae of one X-ray pair, for the registration node (no ROS here).

One :class:`~xdrr_ros.registration.VertebraRegistrar` per worker thread (a renderer is not thread-safe);
with ``workers > 1`` the vertebrae of a frame are spread over a thread pool: the C rasteriser runs through
ctypes, which releases the GIL, so threads render in parallel on the CPU backend. The GL backend (one
context per process) always uses one worker. Models are added to each thread's registrar lazily. With
several workers the results are as accurate but not bit-reproducible run to run: pycma draws its samples
from numpy's global random state, which concurrent registrations share (one worker is reproducible).
"""
from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np


class FrameRegistrar:
    """{label: (patch views, targets (V, H, W), initial pose)} -> {label: RegistrationResult}."""

    def __init__(self, config, workers: int = 1):
        from ..drr.renderer import choose_backend

        self.config = config
        self.workers = 1 if choose_backend() == "gl" else max(1, int(workers))
        self._pool = ThreadPoolExecutor(self.workers, thread_name_prefix="xdrr_reg") if self.workers > 1 else None
        self._local = threading.local()
        self._models = {}     # label -> (mesh, landmarks_local, version)
        self._version = 0
        self._lock = threading.Lock()

    def set_models(self, models):
        """Use these {label: VertebraModel (mesh + landmarks)}; a label whose mesh changed is re-added."""
        with self._lock:
            for label, m in models.items():
                old = self._models.get(label)
                if old is None or old[0] is not m.mesh or not np.array_equal(old[1], m.landmarks_local):
                    self._version += 1
                    self._models[label] = (m.mesh, np.asarray(m.landmarks_local, float), self._version)

    def landmarks(self, label):
        """The local landmarks (4, 3) mm of a model."""
        return self._models[label][1]

    def mesh(self, label):
        """The TwoLayerMesh of a model."""
        return self._models[label][0]

    def _registrar(self, label):
        from ..registration import VertebraRegistrar

        local = self._local
        if not hasattr(local, "registrar"):
            local.registrar, local.versions = VertebraRegistrar(self.config), {}
        with self._lock:
            mesh, landmarks, version = self._models[label]
        if local.versions.get(label) != version:
            local.registrar.add_model(label, mesh, landmarks)
            local.versions[label] = version
        return local.registrar

    def prepare(self):
        """Add every model to this thread's registrar now (renderer objects, coarse meshes), so the first
        frame does not pay for it (call from the thread that will register)."""
        for label in list(self._models):
            self._registrar(label)

    def register_one(self, label, views, targets, initial_pose, **overrides):
        """One vertebra (SKIPPED result when ``label`` has no model)."""
        from ..registration import RegistrationResult

        if label not in self._models:
            return RegistrationResult.skipped(initial_pose, f"no model for {label}")
        return self._registrar(label).register(label, views, targets, initial_pose, **overrides)

    def register_frame(self, jobs, job_overrides=None, **overrides):
        """Every job, in parallel when there are workers; results in the jobs' order. ``job_overrides``
        {label: {field: value}} replace ``overrides`` fields for that job (a warm start's smaller search)."""
        per_job = {k: {**overrides, **(job_overrides or {}).get(k, {})} for k in jobs}
        if self._pool is None:
            return {k: self.register_one(k, *job, **per_job[k]) for k, job in jobs.items()}
        futures = {k: self._pool.submit(self.register_one, k, *job, **per_job[k]) for k, job in jobs.items()}
        return {k: f.result() for k, f in futures.items()}

    def close(self):
        """Stop the worker threads."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
