# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""JSON form of a set of vertebra poses and landmarks (ground truth, initial models, results).

Both unit systems are written so the file is unambiguous to readers on either side of the ROS boundary:
``pose_mm`` (4x4, local -> world, mm, may carry the scale) and ``landmarks_mm`` are authoritative;
``position_m``, ``orientation_xyzw`` and ``landmarks_m`` repeat them in REP-103 units. Meshes are not stored
here (they come from the mesh cache / shape model); ``shape_coefficients`` say how to rebuild them.
"""
from __future__ import annotations

import json

import numpy as np

from ..geometry.pose import apply_transform, matrix_to_ros_pose, split_scale
from ..geometry.units import mm_to_m
from ..geometry.vertebra_frame import LANDMARK_NAMES
from .labels import sort_cranial_to_caudal

SCHEMA = "xdrr_ros/vertebrae/v1"


def vertebra_record(label, pose_mm, landmarks_local_mm, shape_coefficients=()):
    """One vertebra as a JSON-ready dict."""
    pose_mm = np.asarray(pose_mm, dtype=float)
    rigid, scale = split_scale(pose_mm)
    position_m, quat = matrix_to_ros_pose(rigid)
    landmarks_mm = apply_transform(pose_mm, landmarks_local_mm)
    return {
        "label": label,
        "pose_mm": pose_mm.tolist(),
        "scale": scale,
        "position_m": position_m.tolist(),
        "orientation_xyzw": quat.tolist(),
        "landmarks_local_mm": np.asarray(landmarks_local_mm, dtype=float).tolist(),
        "landmarks_mm": landmarks_mm.tolist(),
        "landmarks_m": mm_to_m(landmarks_mm).tolist(),
        "shape_coefficients": [float(c) for c in shape_coefficients],
    }


def dump_vertebrae(records, path, frame_id="xray_world", **extra):
    """Write vertebra records (from :func:`vertebra_record`) to a JSON file, cranial -> caudal."""
    by_label = {r["label"]: r for r in records}
    doc = {
        "schema": SCHEMA,
        "frame_id": frame_id,
        "landmark_order": list(LANDMARK_NAMES),
        "units": {"pose_mm": "mm", "landmarks_mm": "mm", "position_m": "m", "landmarks_m": "m",
                  "orientation_xyzw": "unit quaternion"},
        "vertebrae": [by_label[k] for k in sort_cranial_to_caudal(by_label)],
        **extra,
    }
    with open(path, "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=1)


def load_vertebrae(path):
    """Read a vertebra JSON file -> (frame_id, {label: record with numpy arrays}, whole document)."""
    with open(path, encoding="utf-8") as f:
        doc = json.load(f)
    if doc.get("schema") != SCHEMA:
        raise ValueError(f"{path}: not an xdrr_ros vertebra file (schema {doc.get('schema')!r})")
    out = {}
    for r in doc["vertebrae"]:
        out[r["label"]] = {k: (np.asarray(v, dtype=float) if isinstance(v, list) else v) for k, v in r.items()}
    return doc["frame_id"], out, doc
