# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""What the xdrr_ros nodes share: parameter declaration with descriptions and ranges, the ``autostart`` of a
managed node, and a ``main`` that spins until SIGINT / SIGTERM and shuts down cleanly."""
from __future__ import annotations

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from . import discovery
from . import diagnostics as diag


class ManagedNode(LifecycleNode):
    """The managed nodes' shared behaviour: ``self.diagnostics`` (stages ``lifecycle``, ``input`` and, for a
    node with a :meth:`load_counts`, ``load``), the count of rejected inputs, and the lifecycle transitions
    around the subclass's ``on_configure`` and :meth:`close` (which releases what configure made)."""

    choices: dict = {}  # string parameter -> allowed values (checked on every set)

    def __init__(self, node_name: str, **kwargs):
        super().__init__(node_name, **kwargs)
        self.diagnostics = diag.DiagnosticsPublisher(self)
        self.rejected = 0  # inputs rejected so far (each with an ERROR diagnostic)
        self._worker = None  # a NewestOnlyWorker when the node works in a background thread
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.diagnostics.add_refresh(self.report_load)

    def idle(self) -> bool:
        """True when nothing is in work or waiting in the node's background thread."""
        return self._worker is None or self._worker.idle()

    def load_counts(self) -> dict | None:
        """Hook: the ``load`` stage's values (None: no such stage, or not configured). Must hold
        ``pairs_seen``, ``pairs_done``, ``dropped_pairs`` and ``in_flight`` (seen = done + dropped + in flight)."""
        return None

    def _pair_counts(self, seen, dropped, unit, history_depth, queued=0):
        """The pair accounting of :meth:`load_counts` with the worker's counts: ``dropped_<stage>`` for each of
        ``dropped`` ({stage: count}) and the worker's ``superseded`` and ``failed``, ``pairs_seen`` (``seen``),
        ``pairs_done``, ``dropped_pairs``, ``in_flight`` (``queued`` ahead of the worker, waiting, running),
        the worker's ``<unit>_waiting``, ``<unit>_max_waiting``, ``<unit>_waiting_bound`` and
        ``dds_history_depth``."""
        work = self._worker.counts()
        dropped = {**dropped, "superseded": work["superseded"], "failed": work["failed"]}
        values = {f"dropped_{k}": v for k, v in dropped.items()}
        values.update({"pairs_seen": seen, "pairs_done": work["processed"], "dropped_pairs": sum(dropped.values()),
                       "in_flight": queued + work["waiting"] + work["running"], f"{unit}_waiting": work["waiting"],
                       f"{unit}_max_waiting": work["max_waiting"], f"{unit}_waiting_bound": work["waiting_bound"],
                       "dds_history_depth": history_depth})
        return values

    def report_load(self):
        """Bring the ``load`` stage up to date (published with the next period): OK while no pair was dropped,
        WARN once one was (load shedding; the counters are cumulative since configure)."""
        values = self.load_counts()
        if values is None:
            return
        dropped = values["dropped_pairs"]
        self.diagnostics.set(diag.WARN if dropped else diag.OK,
                             f"{values['pairs_seen']} pairs seen: {values['pairs_done']} done, {dropped} dropped "
                             f"(load shedding), {values['in_flight']} in flight", values, stage="load", publish=False)

    def _validate_parameters(self, params):
        """Refuse (with the reason) a string outside its ``choices`` or values :meth:`check_parameters`
        refuses; rclpy itself refuses numbers outside their declared range and wrong types."""
        from rcl_interfaces.msg import SetParametersResult

        reason = check_choices(params, self.choices) or self.check_parameters({p.name: p.value for p in params})
        return SetParametersResult(successful=reason is None, reason=reason or "")

    def check_parameters(self, new: dict):
        """Hook: the reason why the values ``new`` ({name: value}, being set together) are inconsistent with
        each other or with the current ones (:meth:`value_after`), or None."""
        return None

    def value_after(self, new: dict, name: str):
        """The value ``name`` will have: ``new[name]`` when being set, else the current one (None while it is
        not declared yet)."""
        if name in new:
            return new[name]
        return self._p(name) if self.has_parameter(name) else None

    def _p(self, name):
        return self.get_parameter(name).value

    def _reject(self, reason: str, topic: str):
        """Log a rejected input and report it as ERROR (stage ``input``) naming the topic."""
        self.rejected += 1
        self.get_logger().error(reason)
        self.diagnostics.set(diag.ERROR, reason, {"input": topic}, stage="input")

    def _on_models(self, msg, topic="xdrr/initial_models"):
        """Take a VertebraModelArray (meshes from ``self._library``): the valid vertebrae become
        ``self.models``; a rejected array keeps the previous models; each reject is an ERROR. Models at other
        poses than the current ones are a new initialisation (the same ones re-sent are not)."""
        from .inputs import InputError, model_array

        try:
            models, rejected = model_array(msg, topic, self._library, self._p("frame_id"),
                                           int(self._p("max_mesh_faces")))
        except InputError as e:
            return self._reject(f"{e}; keeping the previous models", e.topic)
        new = not _same_poses(self.models, models)
        self.models = models
        self._models_changed(models, new)
        for reason in rejected:
            self._reject(reason, topic)
        if not rejected:
            self.diagnostics.set(diag.OK, f"{len(models)} initial models", {"input": topic}, stage="input")
        return None

    def _models_changed(self, models, new_initialisation):
        """Hook: models were taken; ``new_initialisation``: at other poses than before (start over)."""

    def on_activate(self, state) -> TransitionCallbackReturn:
        """Start publishing."""
        self.diagnostics.set(diag.OK, "active", stage="lifecycle")
        return super().on_activate(state)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        """Stop publishing (inputs are still validated, not processed)."""
        self.diagnostics.set(diag.OK, "inactive", stage="lifecycle")
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        """Release what configure made."""
        self.close()
        self.diagnostics.set(diag.OK, "unconfigured", stage="lifecycle")
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        """Release everything."""
        self.close()
        return TransitionCallbackReturn.SUCCESS

    def close(self):
        """Release publishers, subscriptions and workers (subclasses; idempotent)."""


def _same_poses(old, new):
    """True when the model arrays ``old`` and ``new`` ({label: VertebraModel}, ``old`` may be None) hold the
    same labels at the same poses."""
    import numpy as np

    return (old is not None and set(old) == set(new)
            and all(np.allclose(old[k].pose, new[k].pose, rtol=0.0, atol=1e-9) for k in new))


def declare(node, name, default, description, lo=None, hi=None, choices=None, read_only=False):
    """Declare a parameter with its description, an inclusive numeric range ``[lo, hi]`` (ints / floats) and,
    for strings, the allowed ``choices`` (listed in the description and checked by :func:`check_choices`)."""
    text = description + (f" (one of: {', '.join(choices)})" if choices else "")
    d = ParameterDescriptor(description=text, read_only=read_only)
    if lo is not None and isinstance(default, bool):
        raise TypeError("booleans have no range")
    if lo is not None and isinstance(default, int):
        d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
    elif lo is not None and isinstance(default, float):
        d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    node.declare_parameter(name, default, d)
    return default


def declare_mesh_limit(node):
    """Declare ``max_mesh_faces``: the limit on the meshes of model messages (:meth:`ManagedNode._on_models`)."""
    declare(node, "max_mesh_faces", 1_000_000, "most triangles (and vertices) of a model message's mesh; a "
            "larger mesh is rejected before it is decoded", 1, 100_000_000)


def check_choices(params, choices: dict):
    """None when every string parameter in ``params`` takes an allowed value, else the reason."""
    for p in params:
        if p.name in choices and p.value not in choices[p.name]:
            return f"{p.name} must be one of {', '.join(choices[p.name])}, got {p.value!r}"
    return None


def autostart(node):
    """Configure and activate a managed node when its ``autostart`` parameter is true (a plain run works)."""
    if bool(node.get_parameter("autostart").value):
        node.trigger_configure()
        if lifecycle_state(node) == "inactive":
            node.trigger_activate()


def lifecycle_state(node) -> str:
    """The managed node's current primary state label: unconfigured, inactive, active or finalized."""
    return node._state_machine.current_state[1]


def run_node(factory, args=None, threads=2):
    """Console-script body: init, build the node, spin a multi-threaded executor until SIGINT / SIGTERM
    (rclpy's signal handlers raise ExternalShutdownException), destroy, shut down. Returns 0."""
    discovery.init(args=args)
    node = None
    executor = MultiThreadedExecutor(num_threads=threads)
    try:
        node = factory()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            if hasattr(node, "close"):
                node.close()
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
    return 0
