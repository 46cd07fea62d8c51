# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""How far the coarse mesh at a fixed shape lies from the full shaped mesh, two ways (throw-away, 2026-12-22):
the decimated mean mesh with the shape model's modes carried onto it (what the registration renders) and the
shaped mesh decimated. Distances from each coarse vertex to 400 000 points sampled on the full shaped mesh.

usage: tools/venv_exec.sh python docs/results/warm_shape/carried_modes_error.py
"""
import numpy as np
import trimesh
from scipy.spatial import cKDTree
from xdrr_ros.phantom.models import ct_vertebra_models
from xdrr_ros.anatomy.shape_model import build_shape_model
from xdrr_ros.registration.multires import decimate_two_layer
ct = ct_vertebra_models()
rng = np.random.default_rng(0)
for lv in ["T3", "T8", "L1"]:
    m = ct[lv]
    sm = build_shape_model(lv, m.mesh, m.landmarks_local, seed=0, max_modes=10)
    u = rng.uniform(-1, 1, sm.n_modes)
    full = trimesh.Trimesh(sm.outer(u), m.mesh.faces, process=False)
    small, modes = decimate_two_layer(m.mesh, 1500, sm.modes)
    a = small.outer + np.tensordot(u, modes[:, 0], 1)
    b = decimate_two_layer(sm.mesh(u), 1500)[0].outer
    pts = trimesh.sample.sample_surface(full, 400000, seed=1)[0]
    tree = cKDTree(pts)
    da, db = tree.query(a)[0], tree.query(b)[0]
    # displacement magnitude of the shape
    disp = np.linalg.norm(sm.outer(u) - sm.outer(None), axis=1)
    print(f"{lv} carried modes: mean {da.mean():.3f} max {da.max():.3f} | decimated shaped: mean {db.mean():.3f} "
          f"max {db.max():.3f} | shape displacement mean {disp.mean():.2f} mm")
