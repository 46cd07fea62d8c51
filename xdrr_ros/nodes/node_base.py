# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""What the xdrr_ros nodes share: parameter declaration with descriptions and ranges, the ``autostart`` of a
managed node, and a ``main`` that spins until SIGINT / SIGTERM and shuts down cleanly."""
from __future__ import annotations

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor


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
    rclpy.init(args=args)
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
