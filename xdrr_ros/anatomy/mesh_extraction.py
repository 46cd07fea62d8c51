# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Surface meshes of labelled structures: marching cubes -> Taubin smoothing -> quadric decimation ->
repair (watertight, outward winding).

Pipeline of :func:`extract_surface` (mask (I, J, K) bool + voxel -> world affine, mm):

1. crop to the label's bounding box padded by ``pad`` voxels (so the surface closes);
2. Gaussian-smooth the binary mask with ``smooth_sigma_mm`` converted to voxels per axis (anisotropic
   spacing respected: 0.6 mm is ~0.85 voxel in-plane and 0.24 voxel along 2.5 mm slices);
3. marching cubes at 0.5 (skimage), vertices mapped through the affine to world mm; only the largest
   connected component is kept (stray label islands);
4. Taubin smoothing (lambda 0.5, mu -0.53, ``taubin_iterations``; volume-preserving, removes the slice
   staircase);
5. quadric decimation to ``target_faces`` (fast-simplification through trimesh);
6. repair: merge duplicate vertices, drop degenerate faces, fix winding and make the normals point outward,
   fill holes; raises :class:`MeshExtractionError` if the result is not watertight with positive volume
   (decimation is retried at slightly different face counts first).
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage


class MeshExtractionError(RuntimeError):
    """The label did not give a watertight, outward-oriented surface."""


def _largest_component(mesh):
    import trimesh

    parts = mesh.split(only_watertight=False)
    if len(parts) <= 1:
        return mesh
    return max(parts, key=lambda m: len(m.faces)) if isinstance(parts[0], trimesh.Trimesh) else mesh


def repair(mesh):
    """Merge vertices, drop degenerate / duplicate faces, fix winding + outward normals, fill holes (in
    place); returns the mesh."""
    import trimesh

    mesh.merge_vertices()
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    trimesh.repair.fix_winding(mesh)
    trimesh.repair.fill_holes(mesh)
    trimesh.repair.fix_normals(mesh)
    if mesh.is_volume and mesh.volume < 0:
        mesh.invert()
    return mesh


def is_valid_surface(mesh):
    """Watertight, consistently wound, positive enclosed volume."""
    return bool(mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0)


def marching_cubes_world(mask, affine, smooth_sigma_mm=0.6, pad=3):
    """Steps 1-3 of the module doc -> trimesh.Trimesh in world mm (not yet smoothed/decimated)."""
    import trimesh
    from skimage.measure import marching_cubes

    mask = np.asarray(mask, bool)
    if not mask.any():
        raise MeshExtractionError("empty mask")
    idx = np.argwhere(mask)
    lo = idx.min(axis=0) - pad  # may reach outside the volume: zero padding there closes the surface
    hi = idx.max(axis=0) + pad + 1
    crop = np.zeros(tuple(hi - lo), np.float32)
    slo = np.maximum(lo, 0)
    shi = np.minimum(hi, mask.shape)
    d = slo - lo
    crop[d[0]:d[0] + shi[0] - slo[0], d[1]:d[1] + shi[1] - slo[1], d[2]:d[2] + shi[2] - slo[2]] = \
        mask[slo[0]:shi[0], slo[1]:shi[1], slo[2]:shi[2]]
    spacing = np.linalg.norm(np.asarray(affine, float)[:3, :3], axis=0)
    if smooth_sigma_mm > 0:
        crop = ndimage.gaussian_filter(crop, sigma=smooth_sigma_mm / spacing, mode="constant")
    verts, faces, _, _ = marching_cubes(crop, level=0.5)
    verts = (verts + lo) @ np.asarray(affine, float)[:3, :3].T + np.asarray(affine, float)[:3, 3]
    mesh = trimesh.Trimesh(verts, faces, process=True)
    return _largest_component(mesh)


def extract_surface(mask, affine, smooth_sigma_mm=0.6, taubin_iterations=10, target_faces=10000, pad=3):
    """Watertight, outward-wound surface of a binary mask in world mm (see the module doc)."""
    import trimesh

    mesh = marching_cubes_world(mask, affine, smooth_sigma_mm, pad)
    if taubin_iterations > 0:
        trimesh.smoothing.filter_taubin(mesh, lamb=0.5, nu=0.53, iterations=int(taubin_iterations))
    repair(mesh)
    if not target_faces or len(mesh.faces) <= target_faces:
        if not is_valid_surface(mesh):
            raise MeshExtractionError("marching-cubes surface is not watertight")
        return mesh
    last = None
    for tries, count in enumerate([target_faces, target_faces + 2, target_faces - 2, target_faces + 6,
                                   target_faces - 6, target_faces + 12]):
        dec = mesh.simplify_quadric_decimation(face_count=int(count))
        dec = repair(_largest_component(dec))
        last = dec
        if is_valid_surface(dec):
            return dec
    raise MeshExtractionError(f"decimated surface not watertight (faces {len(last.faces)}, watertight "
                              f"{last.is_watertight})")
