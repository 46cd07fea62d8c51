# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""CMA-ES fine registration of one vertebra on biplanar DRR(-like) patches (paper Sec. III.D, Fig. 9).

Loop (pycma ask/tell): each iteration asks a population (10 by default, as the paper), renders ALL its
candidates in both views in one batched renderer call, scores them with the per-view metric and tells pycma
the negated Eq. 4 cost. Parameters are in natural units (mm, degrees, scale, SD) with per-parameter initial
standard deviations (``CMA_stds``) and box bounds from the experiment (translations +-(5 + margin) mm,
rotations +-(10 + margin) deg; pycma's BoundTransform). Stop when the parameters have stabilised: every
coordinate's current CMA standard deviation below its tolerance (tolx-like on the scaled parameters), or at
the evaluation cap (then the result is at most LOW_CONFIDENCE).

Coarse-to-fine (``stages``): each stage names the mesh ('coarse': a decimated twin added by
:func:`add_registration_object`, 'full': the object itself) and an image downsampling factor (the target is
block-averaged by it and the views get the matching patch transform, ``view.with_patch_transform``); each
later stage restarts CMA-ES from the previous best with ``refine_sigma`` times the initial step sizes. The
renderer's cost is mostly triangles, so the decimated mesh is what buys speed (measured: 20k -> 2.4k
triangles per DRR is ~10x faster, while 128^2 -> 32^2 pixels is < 2x). ``restarts``: extra CMA-ES runs with new
seeds when the confidence stays below ``low_confidence`` (from the initial pose by default; kept only if
they improve the cost). Restarts run at the last stage only.
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from ..drr.renderer import GeometryBehindSourceError
from ..geometry.pose import apply_transform
from ..similarity import make_metric
from .cost import Parametrisation, RegistrationCost
from .result import RegistrationResult, RegistrationStatus, classify, confidence_from_ncc


@dataclass(frozen=True)
class RegistrationConfig:
    """Knobs of :func:`register`. Units: mm, degrees, scale factor, SD of the shape model."""

    mode: str = "rigid"                 # 'rigid' | 'scale' | 'nonrigid'
    metric: str = "NCC"                 # SSD | NCC | NGI | NCC_GRAD | NMI
    popsize: int = 10
    translation_range_mm: float = 5.0   # experiment range; bounds = range + margin
    rotation_range_deg: float = 10.0
    margin_mm: float = 2.0
    margin_deg: float = 2.0
    scale_bound: float = 0.10           # s in [1 - b, 1 + b]
    shape_bound_sd: float = 3.0
    sigma_translation_mm: float = 2.0   # initial CMA standard deviations (CMA_stds with sigma0 = 1)
    sigma_rotation_deg: float = 4.0
    sigma_scale: float = 0.03
    sigma_shape_sd: float = 1.0
    tol_translation_mm: float = 0.05    # stabilised when every CMA std is below these
    tol_rotation_deg: float = 0.1
    tol_scale: float = 0.001
    tol_shape_sd: float = 0.05
    max_evaluations: int | None = None  # cap over all stages and restarts; None: 250 per parameter
    # stages, coarse -> fine: (mesh, image downsampling factor); mesh 'coarse' = the object name + COARSE
    # suffix when the renderer holds it (see add_registration_object), else the object itself
    stages: tuple = (("coarse", 1),)
    refine_sigma: float = 0.1           # initial step sizes of later stages, relative to the first stage
    coarse_tol_factor: float = 4.0      # tolerances of all stages but the last are this many times looser
    coarse_faces: int = 1500            # faces per layer of the coarse mesh (add_registration_object)
    pose_first: bool = True             # non-rigid: fit (t, r, s) on the mean shape before all parameters
    refine_pose_sigma: float = 0.25     # pose step sizes of the full non-rigid run after pose_first, relative
    restarts: int = 2                   # extra runs only while confidence < low_confidence
    restart_sigma: float = 1.0          # initial step sizes of a restart, relative
    restart_from: str = "initial"       # 'initial' (independent restart, new seed) | 'best'
    seed: int = 0
    low_confidence: float = 0.9
    failed_confidence: float = 0.3
    bound_fraction: float = 0.02        # |dv| within this share of the bound counts as "at the bound"


def _block_average(images, f):
    if f == 1:
        return images
    v, h, w = images.shape
    hh, ww = h // f, w // f
    return images[:, :hh * f, :ww * f].reshape(v, hh, f, ww, f).mean(axis=(2, 4))


def downsampled_views(views, f):
    """Views seen at 1/f resolution: patch pixel u' = (u + 0.5) / f - 0.5 (block centres of the full patch)."""
    if f == 1:
        return list(views)
    a = np.array([[1.0 / f, 0, (1.0 - f) / (2 * f)], [0, 1.0 / f, (1.0 - f) / (2 * f)], [0, 0, 1]])
    return [v.with_patch_transform(a, v.width // f, v.height // f) for v in views]


COARSE_SUFFIX = "@coarse"


def add_registration_object(renderer, name, mesh, modes=None, coarse_faces=1500):
    """Add ``name`` (the mesh as given) and its decimated twin ``name + COARSE_SUFFIX`` (about
    ``coarse_faces`` faces per layer, modes carried along) for the coarse stage of :func:`register`."""
    from .multires import decimate_two_layer

    renderer.add_object(name, mesh, modes=modes)
    if coarse_faces and len(mesh.faces) > coarse_faces:
        small, small_modes = decimate_two_layer(mesh, coarse_faces, modes)
        renderer.add_object(name + COARSE_SUFFIX, small, modes=small_modes)
    elif name + COARSE_SUFFIX in renderer.object_names:
        renderer.remove_object(name + COARSE_SUFFIX)


@dataclass
class _Run:
    best_x: np.ndarray
    best_f: float
    evaluations: int = 0
    iterations: int = 0
    converged: bool = False
    stop_reason: str = ""
    history: list = field(default_factory=list)
    history_best: list = field(default_factory=list)


def _cma_run(cost, param, x0, stds, lower, upper, tol, popsize, max_evals, seed, free=None):
    """One CMA-ES run over the coordinates ``free`` (bool mask; others fixed at x0) -> _Run (full vectors)."""
    x_full = np.asarray(x0, dtype=float).copy()
    if free is not None and not np.all(free):
        free = np.asarray(free, dtype=bool)

        def sub_cost(xs):
            full = np.repeat(x_full[None], len(xs), axis=0)
            full[:, free] = xs
            return cost(full)

        run = _cma_run(sub_cost, param, x_full[free], stds[free], lower[free], upper[free], tol[free], popsize,
                       max_evals, seed)
        best = x_full.copy()
        best[free] = run.best_x
        run.best_x = best
        return run
    import cma

    opts = {
        "popsize": int(popsize), "CMA_stds": list(stds), "bounds": [list(lower), list(upper)],
        "seed": int(seed) % (2 ** 31 - 2) + 1, "verbose": -9, "verb_log": 0, "verb_disp": 0,
        "tolx": 1e-12, "tolfun": 1e-12, "tolfunhist": 1e-12, "tolstagnation": 10 ** 6,
        "maxfevals": int(max_evals), "CMA_elitist": False,
    }
    x0 = np.clip(np.asarray(x0, dtype=float), lower + 1e-9 * (upper - lower), upper - 1e-9 * (upper - lower))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        es = cma.CMAEvolutionStrategy(list(x0), 1.0, opts)
        run = _Run(x0.copy(), np.inf)
        while True:
            xs = np.asarray(es.ask())
            f = -cost(xs)
            f = np.where(np.isfinite(f), f, np.inf)
            es.tell(list(xs), list(f))
            run.evaluations += len(xs)
            run.iterations += 1
            i = int(np.argmin(f))
            if f[i] < run.best_f:
                run.best_f, run.best_x = float(f[i]), xs[i].copy()
            run.history.append(float(f[i]))
            run.history_best.append(run.best_f)
            if np.all(np.asarray(es.stds) < tol):
                run.converged, run.stop_reason = True, "parameters stabilised"
                break
            if run.evaluations + popsize > max_evals:
                run.stop_reason = "evaluation cap"
                break
            stop = es.stop()
            if stop:
                run.stop_reason = ", ".join(stop)
                run.converged = "maxfevals" not in stop
                break
    return run


def register(renderer, name, views, targets, initial_pose, config=None, *, weights=None, shape_model=None,
             landmarks_local=None):
    """Register object ``name`` (already added to ``renderer``; with its shape modes for non-rigid) onto
    ``targets`` (V, H, W) seen through ``views`` (V ProjectionModels of the patches, matching the targets).

    ``initial_pose`` (4, 4) local -> world mm; the fit is ``initial_pose @ pose_vector_to_matrix(dv)``.
    ``config``: :class:`RegistrationConfig`. ``weights`` (V, H, W): optional weight map for the metric.
    ``shape_model``: the :class:`~xdrr_ros.anatomy.shape_model.ShapeModel` whose modes the renderer object
    carries (needed for 'nonrigid'; its first ``n_modes`` are optimised, fitted landmarks follow the shape).
    ``landmarks_local`` (4, 3): landmarks of a rigid model (ignored when ``shape_model`` is given).
    The renderer's views are restored to ``views`` on return. Returns a :class:`RegistrationResult`.
    """
    cfg = config or RegistrationConfig()
    t_start = time.perf_counter()
    initial_pose = np.asarray(initial_pose, dtype=float)
    targets = np.asarray(targets, dtype=np.float32)
    views = list(views)
    if targets.ndim == 2:
        targets = targets[None]
    if targets.ndim != 3 or targets.shape[0] != len(views):
        return RegistrationResult.failed(initial_pose, f"targets {targets.shape} do not match {len(views)} views")
    if any((v.height, v.width) != targets.shape[1:] for v in views):
        return RegistrationResult.failed(initial_pose, "target size differs from the view size")
    for i, t in enumerate(targets):
        if not np.all(np.isfinite(t)):
            return RegistrationResult.failed(initial_pose, f"target of view {i} has non-finite pixels")
        if float(t.std()) <= 1e-6 * (1.0 + float(np.abs(t).max())):
            return RegistrationResult.failed(initial_pose, f"target of view {i} is blank (constant image)")
    n_modes = 0
    if cfg.mode == "nonrigid":
        if shape_model is None:
            raise ValueError("non-rigid registration needs shape_model")
        n_modes = shape_model.n_modes
    param = Parametrisation(cfg.mode, n_modes)
    if cfg.max_evaluations is None:
        cfg = replace(cfg, max_evaluations=250 * param.size)
    x_id = param.identity()
    bound = param.per_kind(cfg.translation_range_mm + cfg.margin_mm, cfg.rotation_range_deg + cfg.margin_deg,
                           cfg.scale_bound, cfg.shape_bound_sd)
    lower, upper = x_id - bound, x_id + bound
    stds = param.per_kind(cfg.sigma_translation_mm, cfg.sigma_rotation_deg, cfg.sigma_scale, cfg.sigma_shape_sd)
    tol = param.per_kind(cfg.tol_translation_mm, cfg.tol_rotation_deg, cfg.tol_scale, cfg.tol_shape_sd)

    try:
        # the model must project into every view at the initial pose
        renderer.set_views(views)
        init_img = (renderer.render(name, initial_pose[None], np.zeros((1, n_modes))) if n_modes
                    else renderer.render(name, initial_pose[None]))[0]
        for i, img in enumerate(init_img):
            if not np.any(np.abs(img) > 1e-6):
                return RegistrationResult.failed(initial_pose, f"the model does not project into view {i}")

        x, best_f = x_id.copy(), np.inf
        evals = iters = 0
        history, history_best, converged, stop_reason = [], [], False, ""
        cost_fine = None
        stage_log = []
        n_levels = len(cfg.stages)
        have = set(renderer.object_names)
        for li, (mesh_kind, f) in enumerate(cfg.stages):
            obj = name + COARSE_SUFFIX if mesh_kind == "coarse" and name + COARSE_SUFFIX in have else name
            level_views = downsampled_views(views, int(f))
            renderer.set_views(level_views)
            cost = RegistrationCost(renderer, obj, _block_average(targets, int(f)), initial_pose, param,
                                    cfg.metric, None if weights is None else
                                    _block_average(np.asarray(weights, np.float32), int(f)))
            sig = stds * (1.0 if li == 0 else cfg.refine_sigma)
            level_tol = tol * (cfg.coarse_tol_factor if li < n_levels - 1 else 1.0)
            if li == 0 and param.k and cfg.pose_first:
                # non-rigid: the pose (t, r, s) on the mean shape first, then everything with the pose's step
                # sizes reduced to refine_pose_sigma
                t_stage = time.perf_counter()
                free = np.arange(param.size) < 7
                run = _cma_run(cost, param, x, sig, lower, upper, tol * cfg.coarse_tol_factor, cfg.popsize,
                               max(cfg.popsize, (cfg.max_evaluations - evals) // 3), cfg.seed + 31, free)
                evals += run.evaluations
                iters += run.iterations
                history += run.history
                history_best += list(np.minimum.accumulate(run.history))
                x, best_f = run.best_x, run.best_f
                stage_log.append({"object": obj, "downsample": int(f), "parameters": "pose",
                                  "evaluations": run.evaluations, "iterations": run.iterations,
                                  "stop_reason": run.stop_reason, "seconds": time.perf_counter() - t_stage})
                sig = np.where(free, sig * cfg.refine_pose_sigma, sig)
            budget = cfg.max_evaluations - evals
            t_stage = time.perf_counter()
            if li < n_levels - 1:  # keep at least half of what is left for the finer levels
                budget = max(cfg.popsize, budget // 2)
            run = _cma_run(cost, param, x, sig, lower, upper, level_tol, cfg.popsize, budget, cfg.seed + 7919 * li)
            evals += run.evaluations
            iters += run.iterations
            history += run.history
            x, best_f = run.best_x, run.best_f
            stage_log.append({"object": obj, "downsample": int(f), "parameters": "all",
                              "evaluations": run.evaluations, "iterations": run.iterations,
                              "stop_reason": run.stop_reason, "seconds": time.perf_counter() - t_stage})
            history_best += list(np.minimum.accumulate(run.history))
            converged, stop_reason = run.converged, run.stop_reason
            cost_fine = cost
        # confidence = NCC of the fit against the last stage's targets (at that stage's resolution)
        confidence_metric = make_metric("NCC", cost_fine.targets)
        # restarts at the finest level while the fit looks doubtful
        for ri in range(cfg.restarts):
            conf = confidence_from_ncc(confidence_metric.score_views(cost_fine.render(x[None]))[0])
            if conf >= cfg.low_confidence or evals + cfg.popsize > cfg.max_evaluations:
                break
            x_start = x_id if cfg.restart_from == "initial" else x
            run = _cma_run(cost_fine, param, x_start, stds * cfg.restart_sigma, lower, upper, tol, cfg.popsize,
                           cfg.max_evaluations - evals, cfg.seed + 104729 * (ri + 1))
            evals += run.evaluations
            iters += run.iterations
            history += run.history
            history_best += list(np.minimum(np.minimum.accumulate(run.history), best_f))
            if run.best_f < best_f:
                x, best_f = run.best_x, run.best_f
                converged, stop_reason = run.converged, run.stop_reason + " (restart)"

        images = cost_fine.render(x[None])
        sim = cost_fine.scores_of_images(images)[0]
        ncc_v = confidence_metric.score_views(images)[0]
    except GeometryBehindSourceError as exc:  # a failed fit, not a crash of the caller
        return RegistrationResult.failed(initial_pose, f"renderer refused a candidate: {exc}",
                                         wall_time_s=time.perf_counter() - t_start)
    finally:
        renderer.set_views(views)
    conf = confidence_from_ncc(ncc_v)
    near = np.abs(x - x_id) >= (1.0 - cfg.bound_fraction) * bound
    at_bound = [n for n, b in zip(param.names, near) if b]
    status, message = classify(conf, converged, at_bound, cfg.low_confidence, cfg.failed_confidence)
    pose = param.poses(initial_pose, x[None])[0]
    u = param.shape_coefficients(x[None])
    u = np.zeros(0) if u is None else u[0]
    if shape_model is not None:
        lm_local = shape_model.landmarks(u if len(u) else None)
    else:
        lm_local = None if landmarks_local is None else np.asarray(landmarks_local, dtype=float)
    return RegistrationResult(
        status=status, message=message, pose=pose, initial_pose=initial_pose.copy(), parameters=x,
        parameter_names=param.names, shape_coefficients=u, scale=float(x[6]) if param.has_scale else 1.0,
        metric=cfg.metric, similarity_per_view=sim, cost=float(sim.sum()), confidence=conf, ncc_per_view=ncc_v,
        converged=converged, stop_reason=stop_reason, evaluations=evals, iterations=iters,
        wall_time_s=time.perf_counter() - t_start, history=history, history_best=history_best,
        landmarks_world=None if lm_local is None else apply_transform(pose, lm_local), stages=stage_log)


def with_overrides(config, **kw):
    """A copy of ``config`` with some fields replaced (None values ignored)."""
    return replace(config, **{k: v for k, v in kw.items() if v is not None})


__all__ = ["RegistrationConfig", "RegistrationStatus", "register", "add_registration_object", "downsampled_views",
           "with_overrides", "COARSE_SUFFIX"]
