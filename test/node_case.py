# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""A small case for the node tests: three real-CT vertebrae (T8-T10), the phantom's views reduced to 256 px,
initial models displaced from the truth by known offsets, and helpers to spin executors."""
from __future__ import annotations

import time

import numpy as np

LEVELS = ("T8", "T9", "T10")
IMAGE_SIZE = 256
# known initial displacement per level: [tx, ty, tz mm, rx, ry, rz deg] about the vertebra's own frame
OFFSETS = {"T8": [2.0, -2.0, 1.5, 3.0, -2.0, 2.0], "T9": [-2.5, 1.5, 2.0, -3.0, 2.0, 3.0],
           "T10": [1.5, 2.5, -2.0, 2.0, 3.0, -2.0]}


def small_case(image_size=IMAGE_SIZE):
    """(truth {label: VertebraModel}, initial {label: VertebraModel}, views {name: ProjectionModel, the
    phantom's views reduced to ``image_size`` px})."""
    from xdrr_ros.anatomy.vertebra import VertebraModel
    from xdrr_ros.evaluation.cases import phantom_case
    from xdrr_ros.geometry.pose import pose_vector_to_matrix
    from xdrr_ros.geometry.projection import VIEW_NAMES

    case = phantom_case(list(LEVELS))
    f = image_size / case.views[0].width
    a = np.array([[f, 0.0, 0.5 * (f - 1.0)], [0.0, f, 0.5 * (f - 1.0)], [0.0, 0.0, 1.0]])
    views = {n: v.with_patch_transform(a, image_size, image_size) for n, v in zip(VIEW_NAMES, case.views)}
    truth = case.vertebrae
    initial = {k: VertebraModel(k, m.mesh, m.landmarks_local, m.pose @ pose_vector_to_matrix(OFFSETS[k]))
               for k, m in truth.items()}
    return truth, initial, views


def spin_until(executor, predicate, timeout=20.0):
    """Spin ``executor`` until ``predicate()`` or the timeout; returns whether it held."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        if predicate():
            return True
    return False


def diagnostics_with(listener, level, text=""):
    """Statuses received by ``listener.diagnostics`` at ``level`` whose message holds ``text``."""
    return [s for a in listener.diagnostics for s in a.status if s.level == level and text in s.message]
