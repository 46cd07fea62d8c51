# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The ONE place where ROS messages and core objects are converted into each other.

The core works in millimetres, degrees and 4x4 pose matrices (``docs/design.md``); messages carry metres and
unit quaternions (REP-103). Every function here validates its input and raises
:class:`MessageConversionError` (a ``ValueError``; :class:`ImageConversionError` for images) with a message
that names the offending field, so a node can log it and publish an ERROR diagnostic instead of crashing.

- Headers: :func:`make_header`, :func:`stamp_to_seconds`.
- Poses: :func:`pose_to_msg` (4x4 mm similarity -> ``Pose`` m + scale), :func:`msg_to_pose`.
- Calibration: :func:`projection_to_camera_info`, :func:`camera_info_to_projection` (``CameraInfo.p`` is the
  full world (m) -> pixel projection of the view; ``k``/``r`` its K and R from ``ProjectionModel.krt()``).
- Meshes: :func:`mesh_to_msg`, :func:`msg_to_mesh`.
- Vertebrae: :func:`vertebra_to_msg`, :func:`msg_to_vertebra`, :func:`vertebrae_to_array_msg`,
  :func:`array_msg_to_vertebrae`, :func:`vertebra_records_to_msg`, :func:`vertebra_file_to_msg`,
  :func:`array_msg_to_vertebra_records`.
- Images: :func:`array_to_image_msg`, :func:`image_msg_to_array`, :func:`is_empty_image`.
- DRR patches: :func:`drr_patch_to_msg`, :func:`msg_to_drr_patch` -> :class:`DrrPatchData`.
"""
from __future__ import annotations

import array
import math
from typing import Iterable, NamedTuple

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose
from sensor_msgs.msg import CameraInfo, Image
from shape_msgs.msg import Mesh, MeshTriangle
from std_msgs.msg import Header
from xdrr_msgs.msg import DrrPatch
from xdrr_msgs.msg import VertebraModel as VertebraModelMsg
from xdrr_msgs.msg import VertebraModelArray

from ..anatomy.labels import UnknownVertebraError, level_index, sort_cranial_to_caudal
from ..anatomy.vertebra import TwoLayerMesh, VertebraModel
from ..anatomy.vertebra_io import load_vertebrae, vertebra_record
from ..geometry.pose import apply_transform, matrix_to_ros_pose, ros_pose_to_matrix, split_scale
from ..geometry.projection import VIEW_NAMES, ProjectionModel  # noqa: F401 - re-exported
from ..geometry.units import m_to_mm, mm_to_m
from ..text import shown

DEFAULT_FRAME_ID = "xray_world"


class MessageConversionError(ValueError):
    """A message or core object that cannot be converted (wrong shape, non-finite, inconsistent fields)."""


class ImageConversionError(MessageConversionError):
    """A ``sensor_msgs/Image`` with an unexpected encoding, inconsistent size or non-finite pixels."""


# --- headers ------------------------------------------------------------------------------------------------
def make_header(frame_id: str = DEFAULT_FRAME_ID, stamp=None) -> Header:
    """A ``std_msgs/Header``. ``stamp``: None (zero time), a ``builtin_interfaces/Time``, an ``rclpy.time.Time``
    or float seconds."""
    return Header(frame_id=str(frame_id), stamp=_to_time_msg(stamp))


def stamp_to_seconds(stamp: Time) -> float:
    """A ``builtin_interfaces/Time`` as float seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def _to_time_msg(stamp) -> Time:
    if stamp is None:
        return Time()
    if isinstance(stamp, Time):
        return Time(sec=stamp.sec, nanosec=stamp.nanosec)
    if hasattr(stamp, "to_msg"):  # rclpy.time.Time
        return stamp.to_msg()
    seconds = float(stamp)
    if not math.isfinite(seconds) or seconds < 0:
        raise MessageConversionError(f"stamp must be finite and >= 0 s, got {stamp!r}")
    ns = int(round(seconds * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _header_or_default(header) -> Header:
    return Header() if header is None else header


# --- poses --------------------------------------------------------------------------------------------------
def pose_to_msg(pose_mm) -> tuple[Pose, float]:
    """4x4 local -> world similarity transform (mm, may carry a uniform scale) -> (``geometry_msgs/Pose`` in
    metres with a unit quaternion, scale). Raises for non-finite, reflected, sheared or non-uniformly scaled
    transforms."""
    t = np.asarray(pose_mm, dtype=float)
    if t.shape != (4, 4) or not np.all(np.isfinite(t)):
        raise MessageConversionError(f"pose must be a finite 4x4 matrix, got shape {t.shape}")
    if not np.allclose(t[3], [0.0, 0.0, 0.0, 1.0]):
        raise MessageConversionError(f"pose's last row must be [0, 0, 0, 1], got {t[3].tolist()}")
    if np.linalg.det(t[:3, :3]) <= 0:
        raise MessageConversionError("pose has a non-positive determinant (reflection or degenerate)")
    rigid, scale = split_scale(t)
    try:
        position_m, q = matrix_to_ros_pose(rigid)
    except ValueError as e:
        raise MessageConversionError(f"pose is not a rotation with uniform scale: {e}") from None
    msg = Pose()
    msg.position.x, msg.position.y, msg.position.z = (float(c) for c in position_m)
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = (float(c) for c in q)
    return msg, float(scale)


def msg_to_pose(pose: Pose, scale: float = 1.0) -> np.ndarray:
    """(``geometry_msgs/Pose`` in metres, uniform scale) -> 4x4 local -> world transform in mm with the scale
    in its linear part (``X = s R x + t``). The quaternion is normalised; a zero or non-finite one raises."""
    q = np.array([pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w])
    p = np.array([pose.position.x, pose.position.y, pose.position.z])
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(p))):
        raise MessageConversionError("pose has non-finite position or orientation")
    if np.linalg.norm(q) < 1e-9:
        raise MessageConversionError("pose orientation is a zero quaternion")
    scale = float(scale)
    if not math.isfinite(scale) or scale <= 0:
        raise MessageConversionError(f"scale must be finite and > 0, got {scale}")
    out = ros_pose_to_matrix(p, q)
    out[:3, :3] *= scale
    return out


# --- calibration --------------------------------------------------------------------------------------------
def projection_to_camera_info(view: ProjectionModel, header=None) -> CameraInfo:
    """A view -> ``sensor_msgs/CameraInfo``: ``p`` = the 3x4 world (metres) -> pixel projection, row-major;
    ``k``, ``r`` = K and R of ``view.krt()`` (R: world -> source rotation); no distortion (plumb_bob, zeros);
    width/height = the detector size; ``header.frame_id`` should be the world frame of P."""
    k, r, _ = view.krt()
    msg = CameraInfo()
    msg.header = _header_or_default(header)
    msg.width, msg.height = int(view.width), int(view.height)
    msg.distortion_model = "plumb_bob"
    msg.d = [0.0] * 5
    msg.k = np.asarray(k, dtype=float).reshape(9)
    msg.r = np.asarray(r, dtype=float).reshape(9)
    msg.p = np.asarray(view.camera_info_p(), dtype=float).reshape(12)
    return msg


def camera_info_to_projection(msg: CameraInfo) -> ProjectionModel:
    """``sensor_msgs/CameraInfo`` -> view (P acting on mm). Raises for a missing calibration (P all zeros),
    non-finite P or a zero detector size."""
    p = np.asarray(msg.p, dtype=float)
    if not np.any(p):
        raise MessageConversionError("CameraInfo.p is all zeros: the view is not calibrated")
    if msg.width <= 0 or msg.height <= 0:
        raise MessageConversionError(f"CameraInfo size must be positive, got {msg.width}x{msg.height}")
    try:
        return ProjectionModel.from_camera_info(p, msg.width, msg.height)
    except ValueError as e:
        raise MessageConversionError(f"CameraInfo.p: {e}") from None


# --- meshes -------------------------------------------------------------------------------------------------
def mesh_to_msg(vertices_mm, faces) -> Mesh:
    """Vertices (N, 3) mm + triangles (M, 3) -> ``shape_msgs/Mesh`` in metres (same vertex frame)."""
    v = np.asarray(vertices_mm, dtype=float)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or not np.all(np.isfinite(v)):
        raise MessageConversionError(f"mesh vertices must be finite (N, 3), got shape {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or (f.size and (f.min() < 0 or f.max() >= len(v))):
        raise MessageConversionError(f"mesh faces must be (M, 3) indices into {len(v)} vertices")
    msg = Mesh()
    msg.vertices = [Point(x=float(a), y=float(b), z=float(c)) for a, b, c in mm_to_m(v)]
    tri = []
    for row in f.astype(np.uint32):
        t = MeshTriangle()
        t.vertex_indices = row
        tri.append(t)
    msg.triangles = tri
    return msg


def msg_to_mesh(msg: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """``shape_msgs/Mesh`` (metres) -> (vertices (N, 3) mm, faces (M, 3) int32)."""
    v = m_to_mm(np.array([[p.x, p.y, p.z] for p in msg.vertices], dtype=float).reshape(-1, 3))
    f = np.array([t.vertex_indices for t in msg.triangles], dtype=np.int64).reshape(-1, 3)
    if not np.all(np.isfinite(v)):
        raise MessageConversionError("mesh has non-finite vertices")
    if f.size and f.max() >= len(v):
        raise MessageConversionError(f"mesh triangle index {int(f.max())} out of range ({len(v)} vertices)")
    return v, f.astype(np.int32)


# --- vertebrae ----------------------------------------------------------------------------------------------
def _check_label(label) -> str:
    try:
        level_index(label)
    except UnknownVertebraError as e:
        raise MessageConversionError(str(e)) from None
    return label


def _landmark_points(landmarks_world_mm, label):
    lm = np.asarray(landmarks_world_mm, dtype=float)
    if lm.shape != (4, 3) or not np.all(np.isfinite(lm)):
        raise MessageConversionError(f"{label}: landmarks must be finite (4, 3), got shape {lm.shape}")
    return [Point(x=float(a), y=float(b), z=float(c)) for a, b, c in mm_to_m(lm)]


def _vertebra_msg(label, pose_mm, landmarks_local_mm, shape_coefficients, header, mesh_msg=None):
    _check_label(label)
    msg = VertebraModelMsg()
    msg.header = _header_or_default(header)
    msg.label = label
    try:
        msg.pose, msg.scale = pose_to_msg(pose_mm)
    except MessageConversionError as e:
        raise MessageConversionError(f"{label}: {e}") from None
    coeffs = np.asarray(shape_coefficients if shape_coefficients is not None else [], dtype=float).reshape(-1)
    if not np.all(np.isfinite(coeffs)):
        raise MessageConversionError(f"{label}: non-finite shape coefficients")
    msg.shape_coefficients = coeffs.tolist()
    local = np.asarray(landmarks_local_mm, dtype=float)
    if local.shape != (4, 3):
        raise MessageConversionError(f"{label}: landmarks must be (4, 3), got shape {local.shape}")
    msg.landmarks = _landmark_points(apply_transform(np.asarray(pose_mm, dtype=float), local), label)
    if mesh_msg is not None:
        msg.has_mesh = True
        msg.mesh = mesh_msg
    return msg


def vertebra_to_msg(model: VertebraModel, header=None, include_mesh: bool = False) -> VertebraModelMsg:
    """Core vertebra -> ``xdrr_msgs/VertebraModel``: pose (m, quaternion) + scale, shape coefficients,
    landmarks in the world frame (m). With ``include_mesh`` the OUTER layer of ``model.mesh`` is sent in the
    local frame (m, before scale and pose)."""
    mesh_msg = None
    if include_mesh:
        if model.mesh is None:
            raise MessageConversionError(f"{model.label}: include_mesh requested but the model has no mesh")
        mesh_msg = mesh_to_msg(model.mesh.outer, model.mesh.faces)
    return _vertebra_msg(model.label, model.pose, model.landmarks_local, model.shape_coefficients, header,
                         mesh_msg)


def landmarks_mm(msg: VertebraModelMsg) -> np.ndarray:
    """The landmarks of a ``xdrr_msgs/VertebraModel`` in the world frame, (n, 3) mm."""
    return m_to_mm(np.array([[p.x, p.y, p.z] for p in msg.landmarks], dtype=float).reshape(-1, 3))


def msg_to_vertebra(msg: VertebraModelMsg, mesh: TwoLayerMesh | None = None) -> VertebraModel:
    """``xdrr_msgs/VertebraModel`` -> core vertebra (pose 4x4 mm with the scale, local landmarks in mm).

    ``mesh``: the two-layer mesh to attach (from the mesh cache / shape model). Without it, a message mesh
    becomes a TwoLayerMesh whose inner layer equals the outer one (the message carries one surface: zero
    cortical thickness, ``thickness`` zeros); no message mesh gives ``mesh=None``."""
    _check_label(msg.label)
    try:
        pose = msg_to_pose(msg.pose, msg.scale)
    except MessageConversionError as e:
        raise MessageConversionError(f"{msg.label}: {e}") from None
    if len(msg.landmarks) != 4:
        raise MessageConversionError(f"{msg.label}: landmarks must be 4 finite points, got {len(msg.landmarks)}")
    world_mm = landmarks_mm(msg)
    if not np.all(np.isfinite(world_mm)):
        raise MessageConversionError(f"{msg.label}: landmarks must be 4 finite points")
    local = apply_transform(np.linalg.inv(pose), world_mm)
    if mesh is None and msg.has_mesh:
        v, f = msg_to_mesh(msg.mesh)
        mesh = TwoLayerMesh(outer=v, inner=v.copy(), faces=f, thickness=np.zeros(len(v)))
    coeffs = np.asarray(msg.shape_coefficients, dtype=float).reshape(-1)
    return VertebraModel(label=msg.label, mesh=mesh, landmarks_local=local, pose=pose,
                         shape_coefficients=coeffs)


def vertebrae_to_array_msg(models: Iterable[VertebraModel], header=None,
                           include_mesh: bool = False) -> VertebraModelArray:
    """Core vertebrae -> ``xdrr_msgs/VertebraModelArray``, sorted cranial -> caudal; every element gets a copy
    of ``header``."""
    header = _header_or_default(header)
    by_label = {m.label: m for m in models}
    msg = VertebraModelArray(header=header)
    msg.vertebrae = [vertebra_to_msg(by_label[k], _copy_header(header), include_mesh)
                     for k in _sorted_labels(by_label)]
    return msg


def array_msg_to_vertebrae(msg: VertebraModelArray) -> list[VertebraModel]:
    """``xdrr_msgs/VertebraModelArray`` -> core vertebrae, in message order."""
    return [msg_to_vertebra(v) for v in msg.vertebrae]


def vertebra_records_to_msg(records, frame_id: str = DEFAULT_FRAME_ID, stamp=None) -> VertebraModelArray:
    """Vertebra JSON records (``xdrr_ros.anatomy.vertebra_io``: a {label: record} dict as ``load_vertebrae``
    returns, or a list of records) -> ``VertebraModelArray`` sorted cranial -> caudal. ``pose_mm`` and
    ``landmarks_local_mm`` are authoritative."""
    recs = list(records.values()) if isinstance(records, dict) else list(records)
    header = make_header(frame_id, stamp)
    by_label = {}
    for i, r in enumerate(recs):
        label = r.get("label") if isinstance(r, dict) else None
        if not isinstance(label, str):
            raise MessageConversionError(f"vertebra record {i} has no label")
        missing = [k for k in ("pose_mm", "landmarks_local_mm") if k not in r]
        if missing:
            raise MessageConversionError(f"{label}: record lacks {', '.join(missing)}")
        if label in by_label:
            raise MessageConversionError(f"{label}: duplicate vertebra record")
        by_label[label] = r
    msg = VertebraModelArray(header=header)
    msg.vertebrae = [
        _vertebra_msg(k, by_label[k]["pose_mm"], by_label[k]["landmarks_local_mm"],
                      by_label[k].get("shape_coefficients", ()), _copy_header(header))
        for k in _sorted_labels(by_label)
    ]
    return msg


def vertebra_file_to_msg(path, frame_id: str | None = None, stamp=None) -> VertebraModelArray:
    """Read a vertebra JSON file -> ``VertebraModelArray``. ``frame_id``: the frame the caller expects (None =
    the file's); a file in another frame raises (its poses would be published in the wrong frame).
    I/O errors propagate as ``OSError``; malformed content raises ``MessageConversionError``."""
    try:
        file_frame, records, _ = load_vertebrae(path)
    except OSError:
        raise
    except (ValueError, KeyError, TypeError) as e:
        raise MessageConversionError(f"{path}: invalid vertebra file: {e}") from None
    if frame_id and file_frame != frame_id:
        raise MessageConversionError(f"{path}: vertebrae are in frame {file_frame!r}, expected {frame_id!r}")
    if not records:
        raise MessageConversionError(f"{path}: the file holds no vertebrae")
    return vertebra_records_to_msg(records, frame_id or file_frame, stamp)


def array_msg_to_vertebra_records(msg: VertebraModelArray) -> list[dict]:
    """``VertebraModelArray`` -> vertebra JSON records (for ``vertebra_io.dump_vertebrae``)."""
    out = []
    for v in array_msg_to_vertebrae(msg):
        out.append(vertebra_record(v.label, v.pose, v.landmarks_local, v.shape_coefficients))
    return out


def _sorted_labels(by_label):
    for label in by_label:
        _check_label(label)
    return sort_cranial_to_caudal(by_label)


def _copy_header(header: Header) -> Header:
    return Header(frame_id=header.frame_id, stamp=Time(sec=header.stamp.sec, nanosec=header.stamp.nanosec))


# --- images -------------------------------------------------------------------------------------------------
# encoding -> (numpy scalar type, channels)
IMAGE_ENCODINGS = {
    "32FC1": (np.float32, 1), "32FC2": (np.float32, 2), "32FC3": (np.float32, 3), "32FC4": (np.float32, 4),
    "64FC1": (np.float64, 1),
    "mono8": (np.uint8, 1), "8UC1": (np.uint8, 1),
    "mono16": (np.uint16, 1), "16UC1": (np.uint16, 1),
}


def is_empty_image(msg: Image) -> bool:
    """True for an absent optional image (zero width or height and no data)."""
    return (msg.width == 0 or msg.height == 0) and len(msg.data) == 0


def array_to_image_msg(image, header=None, encoding: str | None = None,
                       allow_non_finite: bool = False) -> Image:
    """numpy image (H, W) or (H, W, C), indexed [v, u(, c)] -> ``sensor_msgs/Image`` (little endian, dense
    rows). Default encoding: 32FC1 for (H, W), 32FC<C> for (H, W, C) (values cast to float32). Integer
    encodings (mono8, mono16, ...) need integer data within range. NaN/inf raise unless ``allow_non_finite``."""
    a = np.asarray(image)
    if a.ndim not in (2, 3) or a.shape[0] == 0 or a.shape[1] == 0:
        raise ImageConversionError(f"image must be (H, W) or (H, W, C) with H, W > 0, got shape {a.shape}")
    channels = 1 if a.ndim == 2 else a.shape[2]
    if encoding is None:
        encoding = f"32FC{channels}"
    if encoding not in IMAGE_ENCODINGS:
        raise ImageConversionError(f"unsupported encoding {encoding!r}; supported: {sorted(IMAGE_ENCODINGS)}")
    dtype, want_channels = IMAGE_ENCODINGS[encoding]
    if channels != want_channels:
        raise ImageConversionError(f"encoding {encoding} needs {want_channels} channel(s), image has {channels}")
    if not np.issubdtype(a.dtype, np.number) or np.iscomplexobj(a):
        raise ImageConversionError(f"image must hold real numbers, got dtype {a.dtype}")
    if np.issubdtype(dtype, np.floating):
        if not allow_non_finite and not np.all(np.isfinite(a)):
            raise ImageConversionError(f"image has {int(np.sum(~np.isfinite(a)))} non-finite pixel value(s)")
    else:
        info = np.iinfo(dtype)
        if not np.issubdtype(a.dtype, np.integer) or (a.size and (a.min() < info.min or a.max() > info.max)):
            raise ImageConversionError(f"encoding {encoding} needs integers in [{info.min}, {info.max}]")
    data = np.ascontiguousarray(a, dtype=np.dtype(dtype).newbyteorder("<"))
    msg = Image()
    msg.header = _header_or_default(header)
    msg.height, msg.width = int(a.shape[0]), int(a.shape[1])
    msg.encoding = encoding
    msg.is_bigendian = 0
    msg.step = msg.width * channels * data.itemsize
    msg.data = array.array("B", data.tobytes())
    return msg


def image_msg_to_array(msg: Image, encoding: str | tuple | list | None = None, dtype=np.float32,
                       allow_non_finite: bool = False) -> np.ndarray:
    """``sensor_msgs/Image`` -> numpy (H, W) for one channel, (H, W, C) otherwise (a fresh, writeable array).

    ``encoding``: the accepted encoding(s) (None = any of IMAGE_ENCODINGS); ``dtype``: the output type (None =
    the encoding's own). Raises ImageConversionError for an unexpected encoding, zero size, a step shorter
    than a row, a data length other than step x height, or NaN/inf pixels (unless ``allow_non_finite``)."""
    accepted = (encoding,) if isinstance(encoding, str) else (tuple(encoding) if encoding else None)
    if accepted is not None and msg.encoding not in accepted:
        raise ImageConversionError(f"image encoding {shown(msg.encoding)}, expected {' or '.join(accepted)}")
    if msg.encoding not in IMAGE_ENCODINGS:
        raise ImageConversionError(f"unsupported image encoding {shown(msg.encoding)}; "
                                   f"supported: {sorted(IMAGE_ENCODINGS)}")
    scalar, channels = IMAGE_ENCODINGS[msg.encoding]
    itemsize = np.dtype(scalar).itemsize
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if h == 0 or w == 0:
        raise ImageConversionError(f"image is empty ({w}x{h})")
    row = w * channels * itemsize
    if step < row:
        raise ImageConversionError(f"image step {step} is shorter than a row of {w} x {msg.encoding} ({row} B)")
    if len(msg.data) != step * h:
        raise ImageConversionError(f"image data has {len(msg.data)} bytes, expected step x height = "
                                   f"{step} x {h} = {step * h}")
    raw = np.frombuffer(msg.data, dtype=np.uint8).reshape(h, step)[:, :row]
    order = ">" if msg.is_bigendian else "<"
    pix = np.ascontiguousarray(raw).view(np.dtype(scalar).newbyteorder(order)).reshape(h, w, channels)
    out = pix.astype(np.dtype(scalar) if dtype is None else dtype)  # astype copies and fixes the byte order
    if np.issubdtype(out.dtype, np.floating) and not allow_non_finite and not np.all(np.isfinite(out)):
        raise ImageConversionError(f"image has {int(np.sum(~np.isfinite(out)))} non-finite pixel value(s)")
    return out[:, :, 0] if channels == 1 else out


# --- DRR patches --------------------------------------------------------------------------------------------
class DrrPatchData(NamedTuple):
    """The content of an ``xdrr_msgs/DrrPatch`` in core form."""

    header: Header
    label: str
    view_name: str
    image: np.ndarray             # (3, H, W) float32: superior, middle, inferior vertebra (the core layout)
    patch_transform: np.ndarray   # (3, 3): full-image pixels -> patch pixels
    view: ProjectionModel         # the full source image's projection (world mm -> pixels)
    uncertainty: np.ndarray | None  # (H, W) or (3, H, W) float32, or None
    xray_patch: np.ndarray | None = None  # (H, W) float32: the z-scored X-ray patch in the same crop, or None

    def patch_view(self) -> ProjectionModel:
        """The projection of the patch itself: ``A @ P`` with the patch's width and height."""
        return self.view.with_patch_transform(self.patch_transform, self.image.shape[2], self.image.shape[1])


def _channels_last(a):
    """Core (3, H, W) -> message (H, W, 3); (H, W) unchanged."""
    return np.moveaxis(a, 0, -1) if a.ndim == 3 else a


def _channels_first(a):
    """Message (H, W, 3) -> core (3, H, W); (H, W) unchanged."""
    return np.ascontiguousarray(np.moveaxis(a, -1, 0)) if a.ndim == 3 else a


def _check_patch_transform(a):
    a = np.asarray(a, dtype=float)
    if a.size != 9:
        raise MessageConversionError(f"patch transform must have 9 entries (3x3), got {a.size}")
    a = a.reshape(3, 3)
    if not np.all(np.isfinite(a)) or abs(np.linalg.det(a)) < 1e-12:
        raise MessageConversionError("patch transform must be a finite, invertible 3x3 matrix")
    return a


def drr_patch_to_msg(label: str, view_name: str, image, patch_transform, view: ProjectionModel, header=None,
                     uncertainty=None, xray_patch=None) -> DrrPatch:
    """Build an ``xdrr_msgs/DrrPatch``: image (3, H, W) (the core's channels-first layout) -> 32FC3 (H, W, 3),
    patch_transform (3, 3) row-major, the full view as CameraInfo (``header`` is used for the patch, its image
    and the camera info), optional uncertainty (H, W) -> 32FC1 or (3, H, W) -> 32FC3, optional X-ray patch
    (H, W) -> 32FC1."""
    _check_label(label)
    if not view_name:
        raise MessageConversionError("view_name must not be empty")
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[0] != 3:
        raise MessageConversionError(f"DRR patch image must be (3, H, W), got shape {img.shape}")
    header = _header_or_default(header)
    msg = DrrPatch()
    msg.header = header
    msg.label = label
    msg.view_name = view_name
    msg.image = array_to_image_msg(_channels_last(img), _copy_header(header), "32FC3")
    msg.patch_transform = _check_patch_transform(patch_transform).reshape(9)
    msg.camera_info = projection_to_camera_info(view, _copy_header(header))
    if uncertainty is not None:
        u = np.asarray(uncertainty)
        if u.shape[-2:] != img.shape[1:] or u.ndim not in (2, 3) or (u.ndim == 3 and u.shape[0] != 3):
            raise MessageConversionError(f"uncertainty shape {u.shape} does not match the image {img.shape}")
        msg.uncertainty = array_to_image_msg(_channels_last(u), _copy_header(header))
    if xray_patch is not None:
        x = np.asarray(xray_patch, dtype=np.float32)
        if x.shape != img.shape[1:]:
            raise MessageConversionError(f"X-ray patch shape {x.shape} does not match the image {img.shape}")
        msg.xray_patch = array_to_image_msg(x, _copy_header(header), "32FC1")
    return msg


def msg_to_drr_patch(msg: DrrPatch) -> DrrPatchData:
    """``xdrr_msgs/DrrPatch`` -> :class:`DrrPatchData` (checks encodings and sizes; images channels-first)."""
    _check_label(msg.label)
    image = _channels_first(image_msg_to_array(msg.image, "32FC3"))
    uncertainty = None
    if not is_empty_image(msg.uncertainty):
        uncertainty = _channels_first(image_msg_to_array(msg.uncertainty, ("32FC1", "32FC3")))
        if uncertainty.shape[-2:] != image.shape[1:]:
            raise ImageConversionError(f"uncertainty is {msg.uncertainty.width}x{msg.uncertainty.height}, "
                                       f"the image {msg.image.width}x{msg.image.height}")
    xray = None
    if not is_empty_image(msg.xray_patch):
        xray = image_msg_to_array(msg.xray_patch, "32FC1")
        if xray.shape != image.shape[1:]:
            raise ImageConversionError(f"X-ray patch is {msg.xray_patch.width}x{msg.xray_patch.height}, "
                                       f"the image {msg.image.width}x{msg.image.height}")
    return DrrPatchData(header=msg.header, label=msg.label, view_name=msg.view_name, image=image,
                        patch_transform=_check_patch_transform(msg.patch_transform),
                        view=camera_info_to_projection(msg.camera_info), uncertainty=uncertainty,
                        xray_patch=xray)
