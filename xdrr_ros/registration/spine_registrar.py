# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Registration of every vertebra of a spine, in this process or spread over worker processes.

    reg = SpineRegistrar(RegistrationConfig(mode="nonrigid"), models, workers=2)   # models added once
    results = reg.register_all([(label, patch_views, targets, initial_pose), ...])   # {label: result}
    reg.close()

``models`` = {label: (TwoLayerMesh, landmarks_local (4, 3), ShapeModel or None)}. With ``workers`` = 1 one
:class:`~xdrr_ros.registration.registrar.VertebraRegistrar` runs here (its renderer shares each batch over
the CPUs with threads). With ``workers`` > 1 each worker process (spawned, so no GL context or torch thread
pool is inherited) holds its own registrar with a one-thread renderer and takes whole vertebrae: the CMA-ES
loop and the metric, serial Python in one process, then run side by side too. The models are sent to each
worker once, at start, and the constructor returns when every worker holds them (a worker still adding its
models would take a core from whatever runs next), or raises at once when a worker cannot start; workers run
one BLAS / OpenMP thread each. A program that makes one must guard its entry point
(``if __name__ == "__main__":``): spawned workers import the main module.
"""
from __future__ import annotations

import multiprocessing
import os
import threading
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from .registrar import VertebraRegistrar

_WORKER = {}
WORKER_START_TIMEOUT_S = 300.0
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _make_registrar(config, models, threads=None):
    from ..drr.renderer import MeshDRRRenderer

    reg = VertebraRegistrar(config, renderer=MeshDRRRenderer(threads=threads))
    for label, (mesh, landmarks, shape_model) in models.items():
        reg.add_model(label, mesh, landmarks, shape_model)
    return reg


def _exit_with_parent():
    """End this worker when the process that started it ends, even by SIGKILL (the pool's queues do not tell
    a worker: it holds both ends of their pipes)."""
    parent = multiprocessing.parent_process()
    if parent is not None:
        threading.Thread(target=lambda: (parent.join(), os._exit(1)), daemon=True, name="xdrr_parent").start()


def _init_worker(config, models, started):
    _exit_with_parent()
    try:
        _WORKER["registrar"] = _make_registrar(config, models, threads=1)
    except BaseException:
        started.abort()     # the constructor fails now instead of waiting out the timeout
        raise
    started.wait(WORKER_START_TIMEOUT_S)


def _register_with(registrar, task):
    label, views, targets, initial_pose, overrides = task
    return label, registrar.register(label, views, targets, initial_pose, **overrides)


def _register_task(task):
    return _register_with(_WORKER["registrar"], task)


class SpineRegistrar:
    """Registers many vertebrae per call (see module doc)."""

    def __init__(self, config, models, workers=1):
        self.config, self.workers = config, max(1, int(workers))
        self.levels = tuple(models)
        if self.workers == 1:
            self._local, self._pool = _make_registrar(config, models), None
        else:
            self._local = None
            saved = {k: os.environ.get(k) for k in _THREAD_VARS}
            os.environ.update({k: "1" for k in _THREAD_VARS})  # one BLAS / OpenMP thread per worker
            try:
                self._pool = self._start_workers(config, models)
            finally:
                for k, v in saved.items():
                    if v is None:
                        os.environ.pop(k, None)
                    else:
                        os.environ[k] = v

    def _start_workers(self, config, models):
        """The pool, once every worker holds the models; RuntimeError at once when a worker cannot start."""
        import cv2  # noqa: F401 - its loader edits sys.path while it imports (opencv#18502): a worker spawned
        # meanwhile (another thread importing cv2) would inherit that path and fail to import numpy

        context = multiprocessing.get_context("spawn")
        started = context.Barrier(self.workers)   # every worker has its models before any takes a task
        pool = ProcessPoolExecutor(self.workers, mp_context=context, initializer=_init_worker,
                                   initargs=(config, models, started))
        pending = [pool.submit(_noop, k) for k in range(self.workers)]  # start them all now
        try:
            for f in pending:     # a worker that dies or fails its start breaks the pool: this raises at once
                f.result(timeout=WORKER_START_TIMEOUT_S)
        except (BrokenProcessPool, TimeoutError) as exc:
            pool.shutdown(cancel_futures=True)
            raise RuntimeError("registration workers did not start (a worker could not add its models, or "
                               f"took over {WORKER_START_TIMEOUT_S:.0f} s)") from exc
        return pool

    def register_all(self, tasks, task_overrides=None, auxiliary_targets=None, **overrides):
        """{label: RegistrationResult} for tasks ``(label, patch views, targets (V, H, W), initial pose)``;
        ``overrides`` replace RegistrationConfig fields for every task, ``task_overrides`` {label: {field:
        value}} for that task's (a warm start's smaller search); ``auxiliary_targets`` {label: (V, H, W)}: the
        second targets of the config's ``auxiliary_weight`` (the X-ray patches; a task without one registers
        on its targets alone)."""
        aux = auxiliary_targets or {}
        jobs = [(lv, views, targets, pose, {**overrides, **(task_overrides or {}).get(lv, {}),
                                            **({"auxiliary_targets": aux[lv]} if lv in aux else {})})
                for lv, views, targets, pose in tasks]
        if self._pool is None:
            return dict(_register_with(self._local, job) for job in jobs)
        return dict(self._pool.map(_register_task, jobs))

    def close(self):
        """Stop the workers (if any)."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _noop(_):
    return None
