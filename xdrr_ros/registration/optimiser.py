# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""CMA-ES fine registration of one vertebra on biplanar DRR(-like) patches (paper Sec. III.D, Fig. 9).

Loop (pycma ask/tell): each iteration asks a population (10 by default, as the paper), renders ALL its
candidates in both views in one batched renderer call, scores them with the per-view metric and tells pycma
the negated Eq. 4 cost. Parameters are in natural units (mm, degrees, scale, SD) with per-parameter initial
standard deviations (``CMA_stds``) and box bounds from the experiment (translations +-(5 + margin) mm,
rotations +-(10 + margin) deg; pycma's box transformation, applied to each population at once by
:class:`~.box_bounds.BoxBounds`, pycma itself sampling unbounded). Stop when the parameters have stabilised: every
coordinate's current CMA standard deviation below its tolerance (pycma's ``termination_callback``), or at
the evaluation cap (``maxfevals``; then the result is at most LOW_CONFIDENCE); the best point is pycma's
``es.result``. Only pycma's own warnings are silenced.

Coarse-to-fine (``stages``): each stage names the mesh ('coarse': a decimated twin added by
:func:`add_registration_object`, 'full': the object itself) and an image downsampling factor (the target is
block-averaged by it and the views get the matching patch transform, ``view.with_patch_transform``); each
later stage restarts CMA-ES from the previous best with ``refine_sigma`` times the initial step sizes. The
renderer's cost is mostly triangles, so the decimated mesh is what buys speed (measured: 20k -> 2.4k
triangles per DRR is ~10x faster, while 128^2 -> 32^2 pixels is < 2x). ``restarts``: extra CMA-ES runs with new
seeds when the confidence stays below ``low_confidence`` (from the initial pose by default; kept only if
they improve the cost). Restarts run at the last stage only. The fit is judged (similarity, confidence, status)
at the patches' full resolution whatever the last stage's downsampling.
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
from .box_bounds import BoxBounds
from .calibration import applicable, fit_features, smoothed
from .result import RegistrationResult, RegistrationStatus, classify, classify_calibrated, confidence_from_ncc


# The X-ray patch's weight as the second target wherever a translator supplies both (the pipeline, the update,
# the registration node, the failure calibrations): chosen on the validation variants 200-201 with the
# prior-guided translator (docs/translator_experiments.md, "A combined target").
XRAY_WEIGHT = 2.0


@dataclass(frozen=True)
class RegistrationConfig:
    """Knobs of :func:`register`. Units: mm, degrees, scale factor, SD of the shape model."""

    mode: str = "rigid"                 # 'rigid' | 'scale' | 'nonrigid'
    metric: str = "NCC"                 # SSD | NCC | NGI | NCC_GRAD | NMI
    # a second target per view (register's auxiliary_targets: the raw X-ray patch beside the translated one),
    # scored by auxiliary_metric and added to each view's score times auxiliary_weight (0: not used)
    auxiliary_metric: str = "NCC_GRAD"
    auxiliary_weight: float = 0.0       # XRAY_WEIGHT where the pipeline, the update and the nodes register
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
    # rigid / scale with a shape model: the shape held fixed at these coefficients (SD; e.g. a warm start's
    # last fitted shape, spine.update.warm_search); empty: the model's mesh as added
    fixed_shape: tuple = ()
    seed: int = 0
    low_confidence: float = 0.9
    failed_confidence: float = 0.3
    bound_fraction: float = 0.02        # |dv| within this share of the bound counts as "at the bound"
    # calibrated failure detection (calibration.ConfidenceCalibration, or a tuple of them): the one that
    # applies to the fit's metric and mode is used: confidence = P(landmark RMS < 2 mm), OK only if it passes
    calibration: object = None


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
    """One CMA-ES run: best point and value, counts, per-iteration best (minimised -cost), pycma's stop."""

    best_x: np.ndarray
    best_f: float
    evaluations: int = 0
    iterations: int = 0
    converged: bool = False
    stop_reason: str = ""
    history: list = field(default_factory=list)


@dataclass(frozen=True)
class _Stage:
    """One planned CMA-ES run: the renderer object, the image downsampling, step sizes and tolerances, the
    seed, the share of the evaluations left it may use (``left // budget_divisor``, at least one population)
    and the coordinates it optimises (``free``; None: all)."""

    obj: str
    downsample: int
    sigma: np.ndarray
    tol: np.ndarray
    seed: int
    budget_divisor: int = 1
    free: np.ndarray | None = None


@dataclass
class _Accumulator:
    """Bookkeeping over the runs of one registration: current point, totals, history and stage log."""

    x: np.ndarray
    best_f: float = np.inf
    evaluations: int = 0
    iterations: int = 0
    converged: bool = False
    stop_reason: str = ""
    history: list = field(default_factory=list)
    history_best: list = field(default_factory=list)
    stages: list = field(default_factory=list)

    def add(self, run, only_if_better=False, suffix=""):
        """Count ``run``; take its point and stop state (always, or ``only_if_better``)."""
        self.evaluations += run.evaluations
        self.iterations += run.iterations
        self.history += run.history
        best = self.history_best[-1] if self.history_best else np.inf
        self.history_best += list(np.minimum.accumulate([best] + run.history)[1:])
        if not only_if_better or run.best_f < self.best_f:
            self.x, self.best_f = run.best_x, run.best_f
            self.converged, self.stop_reason = run.converged, run.stop_reason + suffix


def _cma_options(popsize, stds, box, tol, max_evals, seed):
    """pycma options: our step sizes, no bounds (``box``, a :class:`BoxBounds`, maps the samples) but the
    largest CMA std pycma would derive from them (:attr:`BoxBounds.max_std`); stop when every CMA std is below
    ``tol`` (termination_callback) or before a population would pass ``max_evals`` (at least one population)."""
    return {
        "popsize": int(popsize), "CMA_stds": list(stds), "maxstd": list(box.max_std),
        "seed": int(seed) % (2 ** 31 - 2) + 1, "verbose": -9, "verb_log": 0, "verb_disp": 0,
        "tolx": 1e-12, "tolfun": 1e-12, "tolfunhist": 1e-12, "tolstagnation": 10 ** 6,
        "maxfevals": max(int(popsize), int(max_evals) // int(popsize) * int(popsize)) - 1,  # pycma: countevals > it
        "CMA_elitist": False,
        "termination_callback": lambda es: bool(np.all(np.asarray(es.stds) < tol)),
    }


def _stop_reason(stop):
    """(converged, reason) from pycma's stop dictionary."""
    if "callback" in stop:
        return True, "parameters stabilised"
    if "maxfevals" in stop:
        return False, "evaluation cap"
    return True, ", ".join(stop)


def _cma_run(cost, x0, stds, lower, upper, tol, popsize, max_evals, seed, free=None):
    """One CMA-ES run over the coordinates ``free`` (bool mask; others fixed at x0) -> _Run (full vectors)."""
    x_full = np.asarray(x0, dtype=float).copy()
    if free is not None and not np.all(free):
        free = np.asarray(free, dtype=bool)

        def sub_cost(xs):
            full = np.repeat(x_full[None], len(xs), axis=0)
            full[:, free] = xs
            return cost(full)

        run = _cma_run(sub_cost, x_full[free], stds[free], lower[free], upper[free], tol[free], popsize,
                       max_evals, seed)
        run.best_x, best = x_full, run.best_x
        run.best_x[free] = best
        return run
    import cma

    x0 = np.clip(x_full, lower + 1e-9 * (upper - lower), upper - 1e-9 * (upper - lower))
    run = _Run(x0.copy(), np.inf)
    box = BoxBounds(lower, upper)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", module=r"cma(\.|$)")
        es = cma.CMAEvolutionStrategy(list(box.inverse(x0)), 1.0, _cma_options(popsize, stds, box, tol,
                                                                               max_evals, seed))
        while True:
            samples = np.asarray(es.ask())
            f = -cost(box(samples))
            f = np.where(np.isfinite(f), f, np.inf)
            es.tell(list(samples), list(f))
            run.history.append(float(f.min()))
            stop = es.stop()
            if stop:
                break
    run.evaluations, run.iterations = int(es.result.evaluations), int(es.result.iterations)
    if np.isfinite(es.result.fbest):
        run.best_x, run.best_f = box(np.asarray(es.result.xbest, dtype=float)[None])[0], float(es.result.fbest)
    run.converged, run.stop_reason = _stop_reason(stop)
    return run


def _check_inputs(views, targets, what="target"):
    """None, or why ``targets`` (V, H, W) cannot be registered through ``views``."""
    if targets.ndim != 3 or targets.shape[0] != len(views):
        return f"{what}s {targets.shape} do not match {len(views)} views"
    if any((v.height, v.width) != targets.shape[1:] for v in views):
        return f"{what} size differs from the view size"
    for i, t in enumerate(targets):
        if not np.all(np.isfinite(t)):
            return f"{what} of view {i} has non-finite pixels"
        if float(t.std()) <= 1e-6 * (1.0 + float(np.abs(t).max())):
            return f"{what} of view {i} is blank (constant image)"
    return None


def _unprojected_view(renderer, name, views, pose, param):
    """Index of a view the model (at the start of ``param``) does not project into at ``pose``, else None."""
    renderer.set_views(views)
    images = renderer.render(name, pose[None], param.shape_coefficients(param.identity()))[0]
    return next((i for i, img in enumerate(images) if not np.any(np.abs(img) > 1e-6)), None)


@dataclass(frozen=True)
class SearchSpace:
    """The search space of one registration: layout, start, bounds, step sizes and tolerances (dv units)."""

    param: Parametrisation
    bound: np.ndarray
    stds: np.ndarray
    tol: np.ndarray

    @classmethod
    def of(cls, cfg, n_modes):
        param = Parametrisation(cfg.mode, n_modes, tuple(float(c) for c in cfg.fixed_shape))
        return cls(param,
                   param.per_kind(cfg.translation_range_mm + cfg.margin_mm, cfg.rotation_range_deg + cfg.margin_deg,
                                  cfg.scale_bound, cfg.shape_bound_sd),
                   param.per_kind(cfg.sigma_translation_mm, cfg.sigma_rotation_deg, cfg.sigma_scale,
                                  cfg.sigma_shape_sd),
                   param.per_kind(cfg.tol_translation_mm, cfg.tol_rotation_deg, cfg.tol_scale, cfg.tol_shape_sd))

    @property
    def x0(self):
        return self.param.identity()

    @property
    def lower(self):
        return self.x0 - self.bound

    @property
    def upper(self):
        return self.x0 + self.bound

    def at_bound(self, x, fraction):
        """Names of the parameters within ``fraction`` of their bound."""
        near = np.abs(x - self.x0) >= (1.0 - fraction) * self.bound
        return [n for n, b in zip(self.param.names, near) if b]


def _stage_plans(cfg, name, object_names, search):
    """The CMA-ES runs of ``cfg.stages`` in order (non-rigid with ``pose_first``: a pose-only run first)."""
    plans, n = [], len(cfg.stages)
    for li, (mesh_kind, f) in enumerate(cfg.stages):
        coarse = name + COARSE_SUFFIX
        obj = coarse if mesh_kind == "coarse" and coarse in object_names else name
        sig = search.stds * (1.0 if li == 0 else cfg.refine_sigma)
        last = li == n - 1
        if li == 0 and search.param.k and cfg.pose_first:
            # non-rigid: the pose (t, r, s) on the mean shape first, then everything with the pose's step
            # sizes reduced to refine_pose_sigma
            free = np.arange(search.param.size) < 7
            plans.append(_Stage(obj, int(f), sig, search.tol * cfg.coarse_tol_factor, cfg.seed + 31, 3, free))
            sig = np.where(free, sig * cfg.refine_pose_sigma, sig)
        # a stage before the last keeps at least half of what is left for the finer ones
        plans.append(_Stage(obj, int(f), sig, search.tol * (1.0 if last else cfg.coarse_tol_factor),
                            cfg.seed + 7919 * li, 1 if last else 2))
    return plans


def _stage_cost(renderer, stage, views, targets, weights, initial_pose, search, cfg, auxiliary_targets):
    """The Eq. 4 cost of ``stage`` (its renders at the stage's resolution)."""
    f = stage.downsample
    w = None if weights is None else _block_average(np.asarray(weights, np.float32), f)
    aux = None
    if auxiliary_targets is not None and cfg.auxiliary_weight > 0:
        aux = (cfg.auxiliary_metric, _block_average(auxiliary_targets, f), cfg.auxiliary_weight)
    return RegistrationCost(renderer, stage.obj, _block_average(targets, f), initial_pose, search.param, cfg.metric,
                            w, aux, views=downsampled_views(views, f))


def _run_stages(renderer, plans, cfg, search, views, targets, weights, initial_pose, auxiliary_targets):
    """Run the plans in order -> (accumulator, the last stage's cost)."""
    acc, costs = _Accumulator(search.x0), {}
    for stage in plans:
        t_stage = time.perf_counter()
        key = (stage.obj, stage.downsample)
        if key not in costs:
            costs[key] = _stage_cost(renderer, stage, views, targets, weights, initial_pose, search, cfg,
                                     auxiliary_targets)
        left = cfg.max_evaluations - acc.evaluations
        budget = left if stage.budget_divisor == 1 else max(cfg.popsize, left // stage.budget_divisor)
        run = _cma_run(costs[key], acc.x, stage.sigma, search.lower, search.upper, stage.tol, cfg.popsize, budget,
                       stage.seed, stage.free)
        acc.add(run)
        acc.stages.append({"object": stage.obj, "downsample": stage.downsample,
                           "parameters": "all" if stage.free is None else "pose",
                           "evaluations": run.evaluations, "iterations": run.iterations,
                           "stop_reason": run.stop_reason, "seconds": time.perf_counter() - t_stage})
    return acc, costs[key]


def _full_resolution_cost(renderer, cost, stage, views, targets, weights, initial_pose, search, cfg,
                          auxiliary_targets):
    """``cost`` when ``stage`` (the last) ran at full resolution, else the same mesh's cost at full resolution."""
    if stage.downsample == 1:
        return cost
    return _stage_cost(renderer, replace(stage, downsample=1), views, targets, weights, initial_pose, search, cfg,
                       auxiliary_targets)


def _restart(acc, cost, judge, confidence_metric, cfg, search):
    """Extra runs on the last stage's ``cost`` while the confidence (``confidence_metric`` of the ``judge``
    cost's render) stays below ``cfg.low_confidence`` (kept if better)."""
    for ri in range(cfg.restarts):
        conf = confidence_from_ncc(confidence_metric.score_views(judge.render(acc.x[None]))[0])
        if conf >= cfg.low_confidence or acc.evaluations + cfg.popsize > cfg.max_evaluations:
            return
        x_start = search.x0 if cfg.restart_from == "initial" else acc.x
        run = _cma_run(cost, x_start, search.stds * cfg.restart_sigma, search.lower, search.upper, search.tol,
                       cfg.popsize, cfg.max_evaluations - acc.evaluations, cfg.seed + 104729 * (ri + 1))
        acc.add(run, only_if_better=True, suffix=" (restart)")


def _fitted_landmarks(pose, u, shape_model, landmarks_local):
    """World landmarks (4, 3) of the fit: the shape model's at ``u``, else the rigid model's, else None."""
    if shape_model is not None:
        return apply_transform(pose, shape_model.landmarks(u if len(u) else None))
    return None if landmarks_local is None else apply_transform(pose, np.asarray(landmarks_local, dtype=float))


def _result(acc, cost, confidence_metric, cfg, search, initial_pose, shape_model, landmarks_local, t_start):
    """The :class:`RegistrationResult` of the accumulated runs (fit scored on the last stage's cost)."""
    x, param = acc.x, search.param
    images = cost.render(x[None])
    sim = cost.scores_of_images(images)[0]
    ncc_v = confidence_metric.score_views(images)[0]
    ncc_s = make_metric("NCC", smoothed(cost.targets)).score_views(smoothed(images))[0]
    conf = confidence_from_ncc(ncc_v)
    at_bound = search.at_bound(x, cfg.bound_fraction)
    cal = applicable(cfg.calibration, cfg.metric, cfg.mode, cost.auxiliary_weight)
    if cal is not None:
        features = fit_features(ncc_v, ncc_s, x, at_bound, acc.converged, cfg.translation_range_mm,
                                cfg.rotation_range_deg)
        status, message, conf = classify_calibrated(cal, features, conf, cfg.failed_confidence)
    else:
        status, message = classify(conf, acc.converged, at_bound, cfg.low_confidence, cfg.failed_confidence)
    pose = param.poses(initial_pose, x[None])[0]
    u = param.shape_coefficients(x[None])
    u = np.zeros(0) if u is None else u[0]
    return RegistrationResult(
        status=status, message=message, pose=pose, initial_pose=initial_pose.copy(), parameters=x,
        parameter_names=param.names, shape_coefficients=u, scale=float(x[6]) if param.has_scale else 1.0,
        metric=cfg.metric, similarity_per_view=sim, cost=float(sim.sum()), confidence=conf, ncc_per_view=ncc_v,
        smoothed_ncc_per_view=ncc_s, at_bound=tuple(at_bound),
        converged=acc.converged, stop_reason=acc.stop_reason, evaluations=acc.evaluations,
        iterations=acc.iterations, wall_time_s=time.perf_counter() - t_start, history=acc.history,
        history_best=acc.history_best, landmarks_world=_fitted_landmarks(pose, u, shape_model, landmarks_local),
        stages=acc.stages)


def _shape_problem(cfg, shape_model):
    """None, or why the fit's shape (non-rigid, or ``cfg.fixed_shape``) cannot be had with ``shape_model``."""
    if cfg.mode == "nonrigid" and shape_model is None:
        return "non-rigid registration needs a shape model"
    u = np.asarray(cfg.fixed_shape, dtype=float).reshape(-1)
    if not len(u) or cfg.mode == "nonrigid":   # nonrigid + fixed_shape: a wrong configuration (raises)
        return None
    if shape_model is None:
        return "a fixed shape needs a shape model"
    if not np.all(np.isfinite(u)):
        return "the fixed shape has non-finite coefficients"
    if len(u) > shape_model.n_modes:
        return f"a fixed shape of {len(u)} coefficients does not fit the shape model ({shape_model.n_modes} modes)"
    return None


def register(renderer, name, views, targets, initial_pose, config=None, *, weights=None, shape_model=None,
             landmarks_local=None, auxiliary_targets=None):
    """Register object ``name`` (already added to ``renderer``; with its shape modes for non-rigid) onto
    ``targets`` (V, H, W) seen through ``views`` (V ProjectionModels of the patches, matching the targets).

    ``initial_pose`` (4, 4) local -> world mm; the fit is ``initial_pose @ pose_vector_to_matrix(dv)``.
    ``config``: :class:`RegistrationConfig`. ``weights`` (V, H, W): optional weight map for the metric.
    ``shape_model``: the :class:`~xdrr_ros.anatomy.shape_model.ShapeModel` whose modes the renderer object
    carries (needed for 'nonrigid', whose ``n_modes`` are all optimised, and for a ``fixed_shape``; fitted
    landmarks follow the shape).
    ``landmarks_local`` (4, 3): landmarks of a rigid model (ignored when ``shape_model`` is given).
    ``auxiliary_targets`` (V, H, W): a second target per view (the X-ray patch), used when
    ``config.auxiliary_weight`` > 0 (the confidence and status stay those of ``targets``).
    The renderer's views are restored to ``views`` on return. Returns a :class:`RegistrationResult`.

    Errors: unusable input (targets, a model outside the views, a non-rigid call or a fixed shape without a
    shape model that takes it, geometry behind the source) gives a FAILED result with the reason; a wrong
    configuration (e.g. a fixed shape in a non-rigid fit) or an unknown object name raises.
    """
    cfg = config or RegistrationConfig()
    t_start = time.perf_counter()
    initial_pose = np.asarray(initial_pose, dtype=float)
    targets = np.asarray(targets, dtype=np.float32)
    views = list(views)
    targets = targets[None] if targets.ndim == 2 else targets
    problem = _check_inputs(views, targets)
    if auxiliary_targets is not None and cfg.auxiliary_weight > 0:
        auxiliary_targets = np.asarray(auxiliary_targets, dtype=np.float32)
        problem = problem or _check_inputs(views, auxiliary_targets, "auxiliary target")
    problem = problem or _shape_problem(cfg, shape_model)
    if problem:
        return RegistrationResult.failed(initial_pose, problem)
    search = SearchSpace.of(cfg, 0 if shape_model is None else shape_model.n_modes)
    if cfg.max_evaluations is None:
        cfg = replace(cfg, max_evaluations=250 * search.param.size)
    try:
        missing = _unprojected_view(renderer, name, views, initial_pose, search.param)
        if missing is not None:
            return RegistrationResult.failed(initial_pose, f"the model does not project into view {missing}")
        plans = _stage_plans(cfg, name, set(renderer.object_names), search)
        acc, cost = _run_stages(renderer, plans, cfg, search, views, targets, weights, initial_pose,
                                auxiliary_targets)
        # the fit is judged at the patches' own resolution whatever its stages' (the calibrations' fits were):
        # confidence = NCC of the last stage's mesh against the full-resolution targets
        judge = _full_resolution_cost(renderer, cost, plans[-1], views, targets, weights, initial_pose, search, cfg,
                                      auxiliary_targets)
        confidence_metric = make_metric("NCC", judge.targets)
        _restart(acc, cost, judge, confidence_metric, cfg, search)
        return _result(acc, judge, confidence_metric, cfg, search, initial_pose, shape_model, landmarks_local,
                       t_start)
    except GeometryBehindSourceError as exc:  # a failed fit, not a crash of the caller
        return RegistrationResult.failed(initial_pose, f"renderer refused a candidate: {exc}",
                                         wall_time_s=time.perf_counter() - t_start)
    finally:
        renderer.set_views(views)


__all__ = ["RegistrationConfig", "RegistrationStatus", "register", "add_registration_object", "downsampled_views",
           "COARSE_SUFFIX"]
