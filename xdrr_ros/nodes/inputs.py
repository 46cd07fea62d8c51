# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Validation of the nodes' inputs: every check raises :class:`InputError` naming the input (topic) and
the reason, so a node can log it, publish an ERROR diagnostic and go on with the next message.

- :func:`xray_image` (``sensor_msgs/Image`` -> float (H, W)), :func:`xray_view` (``CameraInfo`` -> view),
  :func:`check_image_matches_view`;
- :func:`model_array` (``VertebraModelArray`` -> {label: VertebraModel}, the per-vertebra rejects apart),
  :func:`patch_array` (``DrrPatchArray`` -> {label: [DrrPatchData per view]}).

Sizes are checked before anything proportional to them is allocated or decoded: an image's claimed
width x height against ``max_pixels`` (and its data length against step x height), a mesh's triangle and
vertex counts against ``max_faces``, an array's length against the number of vertebra levels (the
middleware has already allocated the message itself; nothing here copies or reshapes an oversized one).
Untrusted strings (labels, encodings, frames) are shown cut to a few characters (:func:`xdrr_ros.text.shown`).
"""
from __future__ import annotations

from collections import Counter

import numpy as np

from ..anatomy.labels import LEVELS
from ..text import shown
from .conversions import (ImageConversionError, MessageConversionError, camera_info_to_projection,
                          image_msg_to_array, msg_to_mesh, msg_to_vertebra)
from .model_library import MeshUnavailableError

#: Accepted X-ray encodings -> the value that maps to 1.0 (floats are used as they are).
XRAY_ENCODINGS = {"32FC1": None, "64FC1": None, "mono8": 255.0, "8UC1": 255.0, "mono16": 65535.0,
                  "16UC1": 65535.0}
#: Plausible calibrations (P scaled so that its third row's rotation part has unit norm): focal lengths in
#: pixels and the source's distance from the world origin in mm.
FOCAL_PX = (1.0, 1e7)
MAX_SOURCE_DISTANCE_MM = 1e5
#: The scale of P itself (the norm of P[2, :3]) must lie here, so that projecting never overflows.
P_SCALE = (1e-12, 1e12)


class InputError(ValueError):
    """A rejected input; ``topic`` names it."""

    def __init__(self, topic: str, reason: str):
        super().__init__(f"{topic}: {reason}")
        self.topic = topic
        self.reason = reason


def check_pixels(width: int, height: int, max_pixels: int | None, topic: str, what: str, parameter: str):
    """Raise InputError for a negative size or when ``width`` x ``height`` exceeds ``max_pixels`` (None: no
    limit), naming the ``parameter`` that sets the limit."""
    if int(width) < 0 or int(height) < 0:  # uint32 fields, but rclpy does not check them by default
        raise InputError(topic, f"{what} has a negative size {width}x{height}")
    if max_pixels is not None and int(width) * int(height) > max_pixels:
        raise InputError(topic, f"{what} is {width}x{height} = {int(width) * int(height)} pixels, more than "
                                f"{parameter} = {max_pixels}")


def xray_image(msg, topic: str, max_pixels: int | None = None) -> np.ndarray:
    """An X-ray ``Image`` (32FC1, 64FC1, mono8/16, 8UC1/16UC1) -> float32 (H, W); integer images scaled to
    [0, 1]. Raises InputError for another encoding, more than ``max_pixels`` pixels (checked first), an
    inconsistent size, or NaN/Inf pixels."""
    check_pixels(msg.width, msg.height, max_pixels, topic, "image", "max_image_pixels")
    try:
        a = image_msg_to_array(msg, tuple(XRAY_ENCODINGS), dtype=np.float32)
    except ImageConversionError as e:
        raise InputError(topic, str(e)) from None
    full = XRAY_ENCODINGS[msg.encoding]
    return a / np.float32(full) if full else a


def xray_view(msg, topic: str, max_pixels: int | None = None):
    """``CameraInfo`` -> ProjectionModel; raises InputError for a missing (zero), non-finite, degenerate or
    implausible P (:func:`check_plausible_view`) or a detector of more than ``max_pixels`` pixels."""
    p = np.asarray(msg.p, dtype=float)
    if p.size != 12 or not np.all(np.isfinite(p)):
        raise InputError(topic, "CameraInfo.p has non-finite entries")
    check_pixels(msg.width, msg.height, max_pixels, topic, "CameraInfo's detector", "max_image_pixels")
    try:
        with np.errstate(over="ignore", invalid="ignore"):  # a P near 1e308 overflows det(); refused below
            view = camera_info_to_projection(msg)
    except MessageConversionError as e:
        raise InputError(topic, str(e)) from None
    except ValueError as e:  # degenerate P
        raise InputError(topic, f"CameraInfo.p is degenerate: {e}") from None
    check_plausible_view(view, topic)
    return view


def check_plausible_view(view, topic: str):
    """Raise InputError unless the scale of P (the norm of P[2, :3], mm) lies in P_SCALE, the focal lengths
    in FOCAL_PX pixels and the source within MAX_SOURCE_DISTANCE_MM of the world origin."""
    big = float(np.abs(view.p).max())
    scale = big * float(np.linalg.norm(view.p[2, :3] / big))  # no overflow for entries near 1e308
    if not P_SCALE[0] <= scale <= P_SCALE[1]:
        raise InputError(topic, f"CameraInfo.p's scale |P[2, :3]| = {scale:.3g} is outside [{P_SCALE[0]:g}, "
                                f"{P_SCALE[1]:g}]: rescale P (it is defined up to scale)")
    k, _, _ = view.krt()
    focal = (float(k[0, 0]), float(k[1, 1]))
    if not all(FOCAL_PX[0] <= f <= FOCAL_PX[1] for f in focal):
        raise InputError(topic, f"CameraInfo.p has focal lengths {focal[0]:.3g}, {focal[1]:.3g} px, outside "
                                f"[{FOCAL_PX[0]:g}, {FOCAL_PX[1]:g}]")
    distance = float(np.linalg.norm(view.source_position))
    if not distance <= MAX_SOURCE_DISTANCE_MM:
        raise InputError(topic, f"CameraInfo.p puts the X-ray source {distance / 1000.0:.3g} m from the world "
                                f"origin (at most {MAX_SOURCE_DISTANCE_MM / 1000.0:g} m)")


def check_image_matches_view(image: np.ndarray, view, topic: str):
    """Raise InputError when the image size differs from its CameraInfo's width x height."""
    h, w = image.shape
    if (w, h) != (view.width, view.height):
        raise InputError(topic, f"image is {w}x{h} but its CameraInfo says {view.width}x{view.height}")


def _message_mesh(v, max_faces, decode):
    """The message's mesh as a TwoLayerMesh (None without one, or unless ``decode``); raises
    MessageConversionError for more than ``max_faces`` triangles or vertices, before decoding."""
    if not v.has_mesh:
        return None
    n_faces, n_vertices = len(v.mesh.triangles), len(v.mesh.vertices)
    if max_faces is not None and max(n_faces, n_vertices) > max_faces:
        raise MessageConversionError(f"{shown(v.label, quoted=False)}: the mesh has {n_faces} triangles and "
                                     f"{n_vertices} vertices, more than max_mesh_faces = {max_faces}")
    if not decode:
        return None
    from ..anatomy.vertebra import TwoLayerMesh

    verts, faces = msg_to_mesh(v.mesh)
    return TwoLayerMesh(outer=verts, inner=verts.copy(), faces=faces, thickness=np.zeros(len(verts)))


def check_count(n: int, most: int, topic: str, what: str):
    """Raise InputError for an empty array or one of more than ``most`` ``what``."""
    if n == 0:
        raise InputError(topic, f"the {what} array is empty")
    if n > most:
        raise InputError(topic, f"the {what} array has {n} entries, more than the {most} possible")


def model_array(msg, topic: str, library, frame_id: str | None = None, max_faces: int | None = None):
    """``VertebraModelArray`` -> ({label: VertebraModel with its mesh}, [rejected vertebra reasons]).

    Raises InputError for an empty array, one longer than the number of levels, duplicated labels or a frame
    other than ``frame_id``; a single bad vertebra (unknown label, non-finite pose, no mesh, a mesh of more
    than ``max_faces`` triangles or vertices) is left out and its reason returned."""
    check_count(len(msg.vertebrae), len(LEVELS), topic, "model")
    dup = sorted(shown(lb, quoted=False) for lb, n in Counter(v.label for v in msg.vertebrae).items() if n > 1)
    if dup:
        raise InputError(topic, f"duplicated vertebra label(s) {', '.join(dup)}")
    if frame_id and msg.header.frame_id and msg.header.frame_id != frame_id:
        raise InputError(topic, f"models are in frame {shown(msg.header.frame_id)}, expected {frame_id!r}")
    models, rejected = {}, []
    for v in msg.vertebrae:
        try:
            mesh = None
            if _known(v.label):  # an unknown label is rejected by msg_to_vertebra before any decoding
                mesh = library.mesh(v.label, _message_mesh(v, max_faces, library.source != "phantom_ct"))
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


def patch_array(msg, topic: str, view_names=("pa", "lat"), max_pixels: int | None = None):
    """``DrrPatchArray`` -> ({label: [DrrPatchData per view, in ``view_names`` order]}, [rejected reasons]).

    Raises InputError for an empty array or one longer than levels x views; a vertebra with a bad patch
    (encoding, NaN, sizes, more than ``max_pixels`` pixels, unknown label or view, degenerate camera info), a
    duplicated or missing view, or views stamped differently is left out and its reason returned."""
    from .conversions import msg_to_drr_patch, stamp_to_seconds

    check_count(len(msg.patches), len(LEVELS) * len(view_names), topic, "patch")
    by_label, bad = {}, {}
    for i, p in enumerate(msg.patches):
        name = f"{shown(p.label or '?', quoted=False)}/{shown(p.view_name or '?', quoted=False)}"
        if p.view_name not in view_names:
            bad.setdefault(p.label, f"{topic}: patch {i} ({name}): unknown view")
            continue
        try:
            check_pixels(p.image.width, p.image.height, max_pixels, topic, f"patch {i} ({name})",
                         "max_patch_pixels")
            check_pixels(p.uncertainty.width, p.uncertainty.height, max_pixels, topic,
                         f"patch {i} ({name}) uncertainty", "max_patch_pixels")
            data = msg_to_drr_patch(p)
        except InputError as e:
            bad.setdefault(p.label, str(e))
            continue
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
