# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Registration results (core) -> result messages: ``VertebraRegistration(Array)``, ``geometry_msgs/PoseArray``,
``visualization_msgs/MarkerArray`` and ``tf2_msgs/TFMessage``. The result-side half of
:mod:`xdrr_ros.nodes.conversions` (which holds the input conversions and the primitives used here).

Frames and units: every pose is local vertebra frame -> ``frame_id`` (the world frame ``xray_world``), metres
and unit quaternions (REP-103). The scale of a scaled fit is carried by ``VertebraModel.scale`` and the marker
scale; PoseArray and TF carry the rigid part only. TF child frames are ``<prefix><label>`` (``vertebra_L1``),
each vertebra's local frame (origin at the body centre, X anterior, Y left, Z cranial).
"""
from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point, PoseArray, TransformStamped
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray
from xdrr_msgs.msg import VertebraRegistration, VertebraRegistrationArray

from ..anatomy.labels import sort_cranial_to_caudal
from ..anatomy.vertebra import TwoLayerMesh
from ..geometry.pose import apply_transform, split_scale
from ..geometry.units import mm_to_m
from .conversions import _copy_header, _vertebra_msg, make_header, pose_to_msg

try:  # tf2_msgs is not among the ROS wheels: tools/setup_env.sh builds it when missing (a ROS install has it)
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - depends on the environment
    TFMessage = None

#: RGBA per status code (OK green, LOW_CONFIDENCE amber, FAILED red, SKIPPED grey).
STATUS_COLOURS = {0: (0.1, 0.8, 0.2, 0.8), 1: (1.0, 0.7, 0.0, 0.8), 2: (0.9, 0.1, 0.1, 0.8),
                  3: (0.6, 0.6, 0.6, 0.5)}


def registration_to_msg(label, result, landmarks_local, header, view_names) -> VertebraRegistration:
    """One core ``RegistrationResult`` -> ``xdrr_msgs/VertebraRegistration`` (fitted and initial models with
    world landmarks in metres: the fitted ones the result's own when it has them, those of its fitted shape;
    ``header`` copied into both models)."""
    msg = VertebraRegistration()
    msg.header = _copy_header(header)
    msg.label = label
    msg.status = int(result.status)
    msg.message = str(result.message)
    coeffs = np.asarray(result.shape_coefficients, float).reshape(-1)
    fitted_local = (landmarks_local if result.landmarks_world is None
                    else apply_transform(np.linalg.inv(result.pose), result.landmarks_world))
    msg.fitted = _vertebra_msg(label, result.pose, fitted_local, coeffs, _copy_header(header))
    msg.initial = _vertebra_msg(label, result.initial_pose, landmarks_local, None, _copy_header(header))
    sims = np.asarray(result.similarity_per_view, float).reshape(-1)
    msg.view_names = list(view_names) if len(sims) == len(view_names) else []
    msg.similarity_per_view = [float(s) if np.isfinite(s) else 0.0 for s in sims] if msg.view_names else []
    msg.metric = str(result.metric)
    conf = float(result.confidence)
    msg.confidence = conf if np.isfinite(conf) else 0.0
    msg.evaluations = int(result.evaluations)
    msg.duration = float(result.wall_time_s)
    return msg


def registrations_to_array_msg(items, header) -> VertebraRegistrationArray:
    """{label: VertebraRegistration msg} -> ``VertebraRegistrationArray`` sorted cranial -> caudal."""
    msg = VertebraRegistrationArray(header=_copy_header(header))
    msg.registrations = [items[k] for k in sort_cranial_to_caudal(items)]
    return msg


def poses_to_pose_array(poses_mm, header) -> PoseArray:
    """{label: 4x4 mm} -> ``geometry_msgs/PoseArray`` (metres, quaternions; cranial -> caudal; scale dropped)."""
    msg = PoseArray(header=_copy_header(header))
    msg.poses = [pose_to_msg(split_scale(np.asarray(poses_mm[k], float))[0])[0]
                 for k in sort_cranial_to_caudal(poses_mm)]
    return msg


def poses_to_tf_message(poses_mm, header, child_prefix="vertebra_"):
    """{label: 4x4 mm} -> ``tf2_msgs/TFMessage`` (one transform ``header.frame_id`` -> ``<prefix><label>`` per
    vertebra); None when tf2_msgs is not installed."""
    if TFMessage is None:
        return None
    out = TFMessage()
    for k in sort_cranial_to_caudal(poses_mm):
        pose, _ = pose_to_msg(split_scale(np.asarray(poses_mm[k], float))[0])
        t = TransformStamped(header=_copy_header(header), child_frame_id=f"{child_prefix}{k}")
        t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = (
            pose.position.x, pose.position.y, pose.position.z)
        t.transform.rotation = pose.orientation
        out.transforms.append(t)
    return out


def mesh_marker(label, index, pose_mm, vertices_mm, faces, status, header, namespace="vertebrae") -> Marker:
    """A TRIANGLE_LIST marker of one vertebra's mesh (local frame, metres) at its pose, coloured by status."""
    rigid, scale = split_scale(np.asarray(pose_mm, float))
    m = Marker(header=_copy_header(header), ns=namespace, id=int(index), type=Marker.TRIANGLE_LIST,
               action=Marker.ADD)
    m.pose = pose_to_msg(rigid)[0]
    m.scale.x = m.scale.y = m.scale.z = float(scale)
    r, g, b, a = STATUS_COLOURS.get(int(status), STATUS_COLOURS[3])
    m.color = ColorRGBA(r=r, g=g, b=b, a=a)
    tri = mm_to_m(np.asarray(vertices_mm, float))[np.asarray(faces).reshape(-1)]
    # Python floats from tolist(): the per-field type checks can be skipped (1.6 x faster for 63 000 points)
    m.points = [Point(x=x, y=y, z=z, check_fields=False) for x, y, z in tri.tolist()]
    m.text = label
    return m


class MarkerMeshes:
    """Each level's mesh decimated to a marker's face count, made once and kept while the level's mesh, its
    shape model and the face count stay the same (decimating 14 vertebrae took 0.16 s per frame, ``xdrr bench
    markers``); with the shape model's modes carried onto it, a fitted shape costs one sum per frame."""

    def __init__(self):
        # label -> (mesh, shape model, faces, decimated mesh, its modes); holding them keeps their identity unique
        self._latest = {}

    def get(self, label, mesh, faces, shape_model=None, coefficients=()):
        """The TwoLayerMesh of ``mesh`` decimated to about ``faces`` faces, at ``coefficients`` of
        ``shape_model`` (a model of ``mesh``; empty coefficients: as decimated; those beyond its modes are
        dropped: the PCA's modes come in order)."""
        from ..registration.multires import decimate_two_layer

        held = self._latest.get(label)
        if held is None or held[0] is not mesh or held[1] is not shape_model or held[2] != int(faces):
            modes = None if shape_model is None else shape_model.modes
            held = (mesh, shape_model, int(faces), *decimate_two_layer(mesh, int(faces), modes))
            self._latest[label] = held
        small, modes = held[3], held[4]
        u = np.asarray(coefficients, float).reshape(-1)
        if modes is None or not len(u) or not np.any(u):
            return small
        u = u[:len(modes)]
        d = np.tensordot(u, modes[:len(u)], axes=1)                     # (2, N', 3)
        return TwoLayerMesh(small.outer + d[0], small.inner + d[1], small.faces, small.thickness)


def markers_to_array(markers, header=None, namespace="vertebrae") -> MarkerArray:
    """MarkerArray that first deletes the namespace's previous markers, then adds ``markers``."""
    clear = Marker(header=_copy_header(header or make_header()), ns=namespace, action=Marker.DELETEALL)
    return MarkerArray(markers=[clear, *markers])
