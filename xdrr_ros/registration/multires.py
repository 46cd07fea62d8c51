# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Coarse versions of a two-layer mesh (and its shape modes) for the coarse stage of a registration.

The renderer's cost is mostly geometry (triangles), not pixels, so a coarse stage pays off by drawing fewer
triangles. :func:`decimate_two_layer` runs quadric decimation on the outer layer and rebuilds the inner layer
and the shape modes from each new vertex's nearest original outer vertex (its outer -> inner offset and its
mode vectors), so both layers keep the same faces.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..anatomy.vertebra import TwoLayerMesh


def decimate_two_layer(mesh, target_faces, modes=None):
    """(TwoLayerMesh, modes (k, 2, N', 3) or None) with about ``target_faces`` faces per layer."""
    import trimesh

    if len(mesh.faces) <= target_faces:
        return mesh, modes
    tm = trimesh.Trimesh(np.asarray(mesh.outer, float), np.asarray(mesh.faces), process=False)
    small = tm.simplify_quadric_decimation(face_count=int(target_faces))
    small.merge_vertices()
    small.update_faces(small.nondegenerate_faces())
    small.remove_unreferenced_vertices()
    trimesh.repair.fix_normals(small)
    idx = cKDTree(np.asarray(mesh.outer)).query(small.vertices)[1]
    outer = np.asarray(small.vertices, float)
    inner = outer + (np.asarray(mesh.inner)[idx] - np.asarray(mesh.outer)[idx])
    thickness = None if mesh.thickness is None else np.asarray(mesh.thickness)[idx]
    out = TwoLayerMesh(outer, inner, np.asarray(small.faces, dtype=np.int32), thickness)
    return out, (None if modes is None else np.asarray(modes)[:, :, idx])
