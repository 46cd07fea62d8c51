# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Ground-truth vertebra models of the real CT: per complete level a :class:`VertebraModel` holding the
two-layer mesh and landmarks in the vertebra LOCAL frame (origin VBC, axes Eq. 6-8) and the pose (local ->
world, LPS mm) from the automatically detected landmarks.

Disk cache: ``xdrr_ros.cache_dir() / "phantom_meshes" / <level>-<hash>.npz``, the hash covering the level,
every parameter, :data:`CODE_VERSION` and the CT file's size + mtime, so a second run only reads ~200 kB per
level. In-process results are memoised too.

Typical use (registration)::

    from xdrr_ros.phantom.models import ct_vertebra_models
    models = ct_vertebra_models()          # {'T1': VertebraModel, ..., 'L2': ...}, undeformed CT
    m = models["L1"]; m.mesh (TwoLayerMesh, local), m.pose (4x4 local -> world), m.landmarks_world()
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
import time

import numpy as np

from .. import cache_dir
from ..anatomy.labels import LEVELS, level_index
from ..anatomy.landmarks import detect_landmarks
from ..anatomy.mesh_extraction import extract_surface
from ..anatomy.two_layer import build_two_layer
from ..anatomy.vertebra import TwoLayerMesh, VertebraModel
from ..geometry.pose import apply_transform, invert_rigid
from .ct import data_dir, load_ct

CODE_VERSION = "phantom-mesh-4"
DEFAULT_MESH_PARAMS = {"target_faces": 10000, "smooth_sigma_mm": 0.6, "taubin_iterations": 10}


def _ct_stamp():
    st = os.stat(data_dir() / "mask.nii.gz")
    return [st.st_size, int(st.st_mtime)]


def cache_key(level, params):
    blob = json.dumps({"level": level, "params": params, "code": CODE_VERSION, "ct": _ct_stamp()},
                      sort_keys=True)
    return hashlib.sha1(blob.encode()).hexdigest()[:16]


def _cranial_hint(ct, level):
    """Spine tangent at a level from the label centroids of its neighbours (cut ones included)."""
    i = level_index(level)
    cen = {}
    for lv in (LEVELS[i - 1] if i > 0 else None, level, LEVELS[i + 1] if i + 1 < len(LEVELS) else None):
        if lv is not None and lv in ct.level_ids:
            cen[lv] = ct.label_points(lv).mean(axis=0)
    up = cen.get(LEVELS[i - 1] if i > 0 else None, cen[level])
    down = cen.get(LEVELS[i + 1] if i + 1 < len(LEVELS) else None, cen[level])
    d = up - down
    return d if np.linalg.norm(d) > 1e-6 else np.array([0.0, 0.0, 1.0])


def build_vertebra_model(level, ct=None, **params):
    """Extract (no cache) the model of one level -> (VertebraModel, info dict with timings / flags)."""
    p = dict(DEFAULT_MESH_PARAMS, **params)
    ct = ct or load_ct()
    t0 = time.perf_counter()
    points = ct.label_points(level)
    lm = detect_landmarks(points, ct.spacing, cranial_hint=_cranial_hint(ct, level), prior_weight=1.0)
    t1 = time.perf_counter()
    surface = extract_surface(ct.mask(level), ct.affine, smooth_sigma_mm=p["smooth_sigma_mm"],
                              taubin_iterations=p["taubin_iterations"], target_faces=p["target_faces"])
    t2 = time.perf_counter()
    pose = lm.frame
    world_to_local = invert_rigid(pose)
    outer = apply_transform(world_to_local, surface.vertices)
    landmarks_local = apply_transform(world_to_local, lm.landmarks)
    mesh, report = build_two_layer(outer, surface.faces, landmarks_local)
    t3 = time.perf_counter()
    info = {"seconds_landmarks": t1 - t0, "seconds_surface": t2 - t1, "seconds_two_layer": t3 - t2,
            "region": report.region, "wall": report.wall, "thin_flagged": report.thin_flagged,
            "pedicle_areas_mm2": lm.pedicle_areas}
    return VertebraModel(level, mesh, landmarks_local, pose), info


def _to_npz(path, model, info):
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, outer=model.mesh.outer, inner=model.mesh.inner, faces=model.mesh.faces,
             thickness=model.mesh.thickness, landmarks_local=model.landmarks_local, pose=model.pose,
             region=info["region"], wall=info["wall"], thin_flagged=info["thin_flagged"])
    os.replace(tmp, path)


def _from_npz(path, level):
    with np.load(path) as z:
        mesh = TwoLayerMesh(z["outer"], z["inner"], z["faces"].astype(np.int32), z["thickness"])
        info = {"region": z["region"], "wall": z["wall"], "thin_flagged": z["thin_flagged"]}
        return VertebraModel(level, mesh, z["landmarks_local"].copy(), z["pose"].copy()), info


@functools.lru_cache(maxsize=64)
def _cached(level, params_json, use_disk):
    params = json.loads(params_json)
    path = cache_dir() / "phantom_meshes" / f"{level}-{cache_key(level, params)}.npz"
    if use_disk and path.exists():
        try:
            return _from_npz(path, level)
        except (OSError, ValueError, KeyError):
            pass
    model, info = build_vertebra_model(level, **params)
    if use_disk:
        path.parent.mkdir(parents=True, exist_ok=True)
        _to_npz(path, model, info)
    return model, info


def _copy(model):
    m = model.mesh
    return VertebraModel(model.label, TwoLayerMesh(m.outer.copy(), m.inner.copy(), m.faces.copy(),
                                                   None if m.thickness is None else m.thickness.copy()),
                         model.landmarks_local.copy(), model.pose.copy(), model.shape_coefficients.copy())


def ct_vertebra_model(level, cache=True, **params):
    """VertebraModel of one complete level of the undeformed CT (cached on disk and in-process; a fresh
    copy is returned). params: target_faces (per layer), smooth_sigma_mm, taubin_iterations."""
    ct = load_ct()
    if level not in ct.complete_levels:
        raise ValueError(f"{level} is not a complete vertebra of this CT (complete: {ct.complete_levels})")
    key = json.dumps(dict(DEFAULT_MESH_PARAMS, **params), sort_keys=True)
    if not cache:
        return build_vertebra_model(level, ct, **json.loads(key))[0]
    return _copy(_cached(level, key, True)[0])


def ct_vertebra_info(level, **params):
    """Diagnostics of a cached model: region per vertex, wall thickness, thin-wall flags."""
    key = json.dumps(dict(DEFAULT_MESH_PARAMS, **params), sort_keys=True)
    return _cached(level, key, True)[1]


def ct_vertebra_models(levels=None, **params):
    """{level: VertebraModel} for ``levels`` (default: all complete levels T1-L2), cranial -> caudal."""
    levels = load_ct().complete_levels if levels is None else levels
    return {lv: ct_vertebra_model(lv, **params) for lv in levels}
