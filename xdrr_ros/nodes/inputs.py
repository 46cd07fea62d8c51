# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Validation of the nodes' inputs: every check raises :class:`InputError` naming the input (topic) and
the reason, so a node can log it, publish an ERROR diagnostic and go on with the next message.

- :func:`xray_image` (``sensor_msgs/Image`` -> float (H, W)), :func:`xray_view` (``CameraInfo`` -> view),
  :func:`check_image_matches_view`;
- :func:`model_array` (``VertebraModelArray`` -> {label: VertebraModel}, the per-vertebra rejects apart).
"""
from __future__ import annotations

import numpy as np

from .conversions import (ImageConversionError, MessageConversionError, camera_info_to_projection,
                          image_msg_to_array, msg_to_mesh, msg_to_vertebra)
from .model_library import MeshUnavailableError

#: Accepted X-ray encodings -> the value that maps to 1.0 (floats are used as they are).
XRAY_ENCODINGS = {"32FC1": None, "64FC1": None, "mono8": 255.0, "8UC1": 255.0, "mono16": 65535.0,
                  "16UC1": 65535.0}


class InputError(ValueError):
    """A rejected input; ``topic`` names it."""

    def __init__(self, topic: str, reason: str):
        super().__init__(f"{topic}: {reason}")
        self.topic = topic
        self.reason = reason


def xray_image(msg, topic: str) -> np.ndarray:
    """An X-ray ``Image`` (32FC1, 64FC1, mono8/16, 8UC1/16UC1) -> float32 (H, W); integer images scaled to
    [0, 1]. Raises InputError for another encoding, an inconsistent size, or NaN/Inf pixels."""
    try:
        a = image_msg_to_array(msg, tuple(XRAY_ENCODINGS), dtype=np.float32)
    except ImageConversionError as e:
        raise InputError(topic, str(e)) from None
    full = XRAY_ENCODINGS[msg.encoding]
    return a / np.float32(full) if full else a


def xray_view(msg, topic: str):
    """``CameraInfo`` -> ProjectionModel; raises InputError for a missing (zero), non-finite or degenerate P."""
    p = np.asarray(msg.p, dtype=float)
    if p.size != 12 or not np.all(np.isfinite(p)):
        raise InputError(topic, "CameraInfo.p has non-finite entries")
    try:
        return camera_info_to_projection(msg)
    except MessageConversionError as e:
        raise InputError(topic, str(e)) from None
    except ValueError as e:  # degenerate P
        raise InputError(topic, f"CameraInfo.p is degenerate: {e}") from None


def check_image_matches_view(image: np.ndarray, view, topic: str):
    """Raise InputError when the image size differs from its CameraInfo's width x height."""
    h, w = image.shape
    if (w, h) != (view.width, view.height):
        raise InputError(topic, f"image is {w}x{h} but its CameraInfo says {view.width}x{view.height}")


def _message_mesh(v):
    if not v.has_mesh:
        return None
    from ..anatomy.vertebra import TwoLayerMesh

    verts, faces = msg_to_mesh(v.mesh)
    return TwoLayerMesh(outer=verts, inner=verts.copy(), faces=faces, thickness=np.zeros(len(verts)))


def model_array(msg, topic: str, library, frame_id: str | None = None):
    """``VertebraModelArray`` -> ({label: VertebraModel with its mesh}, [rejected vertebra reasons]).

    Raises InputError for an empty array, duplicated labels or a frame other than ``frame_id``; a single bad
    vertebra (unknown label, non-finite pose, no mesh) is left out and its reason returned."""
    labels = [v.label for v in msg.vertebrae]
    if not labels:
        raise InputError(topic, "the model array is empty")
    dup = sorted({lb for lb in labels if labels.count(lb) > 1})
    if dup:
        raise InputError(topic, f"duplicated vertebra label(s) {', '.join(dup)}")
    if frame_id and msg.header.frame_id and msg.header.frame_id != frame_id:
        raise InputError(topic, f"models are in frame {msg.header.frame_id!r}, expected {frame_id!r}")
    models, rejected = {}, []
    for v in msg.vertebrae:
        try:
            mesh = library.mesh(v.label, _message_mesh(v)) if _known(v.label) else None
            models[v.label] = msg_to_vertebra(v, mesh=mesh)
        except (MessageConversionError, MeshUnavailableError) as e:
            rejected.append(f"{topic}: {e}")
    if not models:
        raise InputError(topic, "no usable vertebra: " + "; ".join(rejected))
    return models, rejected


def _known(label):
    from ..anatomy.labels import UnknownVertebraError, level_index

    try:
        level_index(label)
    except UnknownVertebraError:
        return False
    return True


def patch_array(msg, topic: str, view_names=("pa", "lat")):
    """``DrrPatchArray`` -> ({label: [DrrPatchData per view, in ``view_names`` order]}, [rejected reasons]).

    Raises InputError for an empty array; a vertebra with a bad patch (encoding, NaN, sizes, unknown label or
    view, degenerate camera info), a duplicated or missing view, or views stamped differently is left out and
    its reason returned."""
    from .conversions import msg_to_drr_patch, stamp_to_seconds

    if not msg.patches:
        raise InputError(topic, "the patch array is empty")
    by_label, bad = {}, {}
    for i, p in enumerate(msg.patches):
        name = f"{p.label or '?'}/{p.view_name or '?'}"
        if p.view_name not in view_names:
            bad.setdefault(p.label, f"{topic}: patch {i} ({name}): unknown view {p.view_name!r}")
            continue
        try:
            data = msg_to_drr_patch(p)
        except ValueError as e:
            bad.setdefault(p.label, f"{topic}: patch {i} ({name}): {e}")
            continue
        views = by_label.setdefault(p.label, {})
        if p.view_name in views:
            bad.setdefault(p.label, f"{topic}: {p.label}: duplicated view {p.view_name}")
        views[p.view_name] = data
    out = {}
    for label, views in by_label.items():
        if label in bad:
            continue
        missing = [v for v in view_names if v not in views]
        stamps = {round(stamp_to_seconds(views[v].header.stamp), 6) for v in views}
        if missing:
            bad[label] = f"{topic}: {label}: no patch for view(s) {', '.join(missing)}"
        elif len(stamps) > 1:
            bad[label] = f"{topic}: {label}: its views have different stamps {sorted(stamps)}"
        else:
            out[label] = [views[v] for v in view_names]
    return out, list(bad.values())
