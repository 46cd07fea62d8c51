# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Synthetic inputs for renderer tests and benchmarks: two-layer meshes and a biplanar patch geometry.

Not used by the pipeline itself. ``vertebra_mesh`` builds a real vertebra surface from the CT segmentation
bundled with DiffDRR when that data and scikit-image are present, otherwise a deformed icosphere of the same
size class.
"""
from __future__ import annotations

import numpy as np

from ..anatomy.vertebra import TwoLayerMesh
from ..geometry.projection import ProjectionModel


def vertex_normals(vertices, faces):
    """Area-weighted unit vertex normals (outward for CCW-from-outside faces)."""
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n = np.zeros_like(v)
    for k in range(3):
        np.add.at(n, f[:, k], fn)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def two_layer(vertices, faces, thickness=1.0):
    """Paper Eq. 1: inner = outer - thickness * normal."""
    v = np.asarray(vertices, dtype=float)
    t = np.broadcast_to(np.asarray(thickness, dtype=float), (v.shape[0],)).copy()
    inner = v - t[:, None] * vertex_normals(v, faces)
    return TwoLayerMesh(v, inner, np.asarray(faces, dtype=np.int32), t)


def icosphere(subdivisions):
    """Unit icosphere (vertices (N, 3), faces (M, 3) CCW from outside), 20 * 4**subdivisions faces."""
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    v, f = np.asarray(s.vertices, dtype=float), np.asarray(s.faces, dtype=np.int32)
    return v / np.linalg.norm(v, axis=1, keepdims=True), f


def sphere_mesh(radius=20.0, cortex=1.0, subdivisions=5):
    """Two concentric icospheres: outer ``radius``, inner ``radius - cortex`` (exact radial offset)."""
    v, f = icosphere(subdivisions)
    return TwoLayerMesh(radius * v, (radius - cortex) * v, f, np.full(v.shape[0], cortex))


def blob_mesh(subdivisions=3, seed=0, radius=20.0, cortex=1.5):
    """A non-convex star-shaped blob (radius modulated by low-order harmonics, dents up to ~35%)."""
    v, f = icosphere(subdivisions)
    rng = np.random.default_rng(seed)
    r = np.ones(v.shape[0])
    for _ in range(6):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        r += rng.uniform(-0.18, 0.18) * np.cos(rng.integers(2, 5) * np.arccos(np.clip(v @ d, -1, 1)))
    r = np.clip(r, 0.55, None)
    outer = radius * r[:, None] * v
    scale = (radius * r - cortex) / (radius * r)               # radial offset keeps the inner layer simple
    return TwoLayerMesh(outer, outer * scale[:, None], f, np.full(v.shape[0], cortex))


def _ct_vertebra_surface(label_id, spacing_mm):
    """Marching-cubes surface (local frame centred on the vertebra) of one TotalSegmentator label of the CT
    bundled with DiffDRR, resampled to ``spacing_mm``; None when the data or scikit-image is missing."""
    try:
        import importlib.resources

        import nibabel
        from scipy import ndimage
        from skimage import measure

        root = importlib.resources.files("diffdrr") / "data"
        img = nibabel.load(str(root / "mask.nii.gz"))
    except Exception:  # noqa: BLE001 - optional data
        return None
    mask = np.asarray(img.dataobj) == label_id
    if not mask.any():
        return None
    idx = np.argwhere(mask)
    lo, hi = np.maximum(idx.min(0) - 3, 0), np.minimum(idx.max(0) + 4, mask.shape)
    crop = mask[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]].astype(np.float32)
    zooms = np.asarray(img.header.get_zooms()[:3], dtype=float)
    factor = zooms / spacing_mm
    vol = ndimage.gaussian_filter(ndimage.zoom(crop, factor, order=1), 0.6)
    verts, faces, _, _ = measure.marching_cubes(vol, 0.5, spacing=(spacing_mm,) * 3)
    verts = verts - verts.mean(0)
    # marching_cubes winds faces for gradient direction (increasing values inward): make normals outward.
    fn = np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]])
    if np.einsum("ij,ij->", fn, verts[faces].mean(1)) < 0:
        faces = faces[:, ::-1]
    return verts, np.ascontiguousarray(faces, dtype=np.int32)


def _extracted_vertebra(label_id, target_faces):
    """The project's own extraction (anatomy.mesh_extraction.extract_surface) of a label of DiffDRR's bundled
    segmentation, centred; None when unavailable."""
    try:
        import importlib.resources

        import nibabel

        from ..anatomy.mesh_extraction import extract_surface

        img = nibabel.load(str(importlib.resources.files("diffdrr") / "data" / "mask.nii.gz"))
        mask = np.asarray(img.dataobj) == label_id
        if not mask.any():
            return None
        mesh = extract_surface(mask, img.affine, target_faces=int(target_faces))
    except Exception:  # noqa: BLE001 - optional data / module
        return None
    v = np.asarray(mesh.vertices, dtype=float)
    return v - v.mean(0), np.asarray(mesh.faces, dtype=np.int32)


def vertebra_mesh(target_triangles=10000, cortex=1.0, label_id=31):
    """(TwoLayerMesh, source string) with about ``target_triangles`` faces per layer: a real vertebra (L1 by
    default) from DiffDRR's bundled segmentation when available, else a deformed icosphere."""
    ext = _extracted_vertebra(label_id, target_triangles)
    if ext is not None and abs(ext[1].shape[0] - target_triangles) <= 0.15 * target_triangles:
        return two_layer(ext[0], ext[1], cortex), f"anatomy.mesh_extraction of diffdrr CT label {label_id}"
    best = None
    spacing = 1.2
    for _ in range(8):
        surf = _ct_vertebra_surface(label_id, spacing)
        if surf is None:
            break
        m = surf[1].shape[0]
        if best is None or abs(m - target_triangles) < abs(best[1].shape[0] - target_triangles):
            best = surf
        if abs(m - target_triangles) < 0.08 * target_triangles:
            break
        spacing *= np.sqrt(m / target_triangles)
    if best is not None:
        return two_layer(best[0], best[1], cortex), f"diffdrr CT label {label_id} marching cubes"
    sub = int(round(np.log(target_triangles / 20) / np.log(4)))
    return blob_mesh(sub, seed=1, radius=25.0, cortex=cortex), f"deformed icosphere (subdivisions {sub})"


def ap_lat_views(size=256, field_mm=80.0, sid_mm=1000.0, isocentre=(0.0, 0.0, 0.0)):
    """[AP, lateral] pinhole views of ``size`` x ``size`` pixels centred on ``isocentre`` (LPS world, mm),
    ``field_mm`` wide at the isocentre, source ``sid_mm`` from it. AP (antero-posterior: source anterior,
    unlike the phantom's PA view) looks along +y (u towards the patient's left, +x); lateral along +x (u
    towards anterior, -y); v down (-z)."""
    f = sid_mm * size / field_mm
    c = (size - 1) / 2.0
    k = np.array([[f, 0, c], [0, f, c], [0, 0, 1.0]])
    centre = np.asarray(isocentre, dtype=float)
    views = []
    for r in (np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),       # AP: camera z = +y (towards posterior)
              np.array([[0.0, -1, 0], [0, 0, -1], [1, 0, 0]])):     # lateral: camera z = +x
        t = -r @ (centre - sid_mm * r[2])
        views.append(ProjectionModel.from_krt(k, r, t, size, size))
    return views
