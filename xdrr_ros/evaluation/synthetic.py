# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""A synthetic vertebra-like two-layer mesh and its world pose, for tests and for development before (or
without) the real-CT phantom (views: :func:`xdrr_ros.drr.synthetic.ap_lat_views`). The experiments of record
use the phantom's meshes.

The mesh is a union of overlapping closed primitives (elliptic body cylinder, two pedicle cylinders, a
lamina box, spinous and transverse process boxes) in the vertebra local frame (X anterior, Y left,
Z cranial, origin at the body centre). Overlaps are counted twice by the DRR sum; that is harmless for a
synthetic target rendered by the same renderer.
"""
from __future__ import annotations

import numpy as np

from ..anatomy.vertebra import TwoLayerMesh, VertebraModel


def _two_layer(parts, thickness):
    import trimesh

    verts, faces, off = [], [], 0
    inner = []
    for m in parts:
        m.fix_normals()
        verts.append(m.vertices)
        inner.append(m.vertices - thickness * m.vertex_normals)
        faces.append(m.faces + off)
        off += len(m.vertices)
    outer = np.concatenate(verts)
    return TwoLayerMesh(outer, np.concatenate(inner), np.concatenate(faces).astype(np.int32),
                        np.full(len(outer), float(thickness))), trimesh


def synthetic_vertebra(label="L1", size=1.0, thickness=1.0, sections=24):
    """A vertebra-like :class:`VertebraModel` (pose = identity) about ``size`` times lumbar dimensions."""
    import trimesh

    s = float(size)
    body = trimesh.creation.cylinder(radius=1.0, height=24 * s, sections=sections)
    body.apply_scale([16 * s, 21 * s, 1.0])
    parts = [body]
    for y in (10 * s, -10 * s):
        ped = trimesh.creation.cylinder(radius=4 * s, height=14 * s, sections=12)
        ped.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
        ped.apply_translation([-20 * s, y, 2 * s])
        parts.append(ped)
        tp = trimesh.creation.box([6 * s, 18 * s, 6 * s])
        tp.apply_translation([-27 * s, np.sign(y) * 27 * s, 2 * s])
        parts.append(tp)
    lamina = trimesh.creation.box([6 * s, 26 * s, 10 * s])
    lamina.apply_translation([-30 * s, 0, 0])
    spinous = trimesh.creation.box([26 * s, 6 * s, 8 * s])
    spinous.apply_translation([-44 * s, 0, -4 * s])
    parts += [lamina, spinous]
    # subdivide so that MLS deformation bends the boxes smoothly
    parts = [trimesh.Trimesh(*trimesh.remesh.subdivide_to_size(p.vertices, p.faces, max_edge=6 * s))
             for p in parts]
    mesh, _ = _two_layer(parts, thickness)
    landmarks = np.array([[-20 * s, 10 * s, 2 * s], [-20 * s, -10 * s, 2 * s], [0, 0, 12 * s], [0, 0, -12 * s]])
    return VertebraModel(label, mesh, landmarks)


def world_pose(rotation_deg=(0.0, 0.0, 0.0), translation=(0.0, 0.0, 0.0)):
    """A vertebra pose in LPS: local X (anterior) -> world -y, local Y (left) -> world +x, Z -> +z,
    then the given extra rotation (deg, R = Rz Ry Rx, about the local frame) and translation (mm)."""
    from ..geometry.pose import pose_vector_to_matrix

    base = np.eye(4)
    base[:3, :3] = np.array([[0.0, 1, 0], [-1, 0, 0], [0, 0, 1]])
    base[:3, 3] = translation
    return base @ pose_vector_to_matrix(np.r_[0.0, 0.0, 0.0, rotation_deg])
