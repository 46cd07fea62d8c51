# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Initial vertebra models from 3D body centres (a detector's, triangulated picks, or simulated).

Error model of the simulated detections (:func:`simulate_centre_detections`): the true body centre (VBC) plus
independent N(0, sigma^2) per world axis, seeded; sigma = :data:`DEFAULT_DETECTION_SD_MM` by default, chosen
so that the initial landmark error on the phantom variants is of the order of the paper's initial solution
(Table IV: 2.6 +- 2.2 mm; the measured figure is in the pipeline experiment's JSON).

Construction (:func:`initial_poses`) from the centres c_i (cranial -> caudal):

1. scale s = the centres' arc length / the template's over the same levels (patient size; clipped 0.8-1.2);
2. orientation: the template vertebra's rotation turned by the minimal rotation taking the template's
   centre-curve tangent to the patient's (central differences, one-sided at the ends);
3. axial rotation: vertebrae turn with the frontal curve (towards the convexity); the spine model predicts
   ``alpha_i = k * d_i`` about the vertebra's own Z, d_i = the lateral (x) deviation of c_i from the chord
   between the end centres minus the template's own deviation, k = :data:`AXIAL_COUPLING_DEG_PER_MM`
   fitted by least squares on the ground truth of the translator's TRAINING variants only
   (:func:`xdrr_ros.evaluation.spine_calibration.fit_axial_coupling`);
4. a robust fit of the spine model to the centres (:func:`~xdrr_ros.spine.fit.fit_spine`, template-mean
   prior, orientations anchored to steps 2-3 with ``anchor_deg``) smooths the chain;
5. each model = the level's MEAN shape: the template (undeformed CT) mesh and landmarks of the level, never
   the patient's own mesh (the phantom's shape variation is zero-mean around the template, so it is a fair
   population mean of the level), shape coefficients zero.
"""
from __future__ import annotations

import numpy as np

from ..anatomy.labels import sort_cranial_to_caudal
from ..anatomy.vertebra import VertebraModel
from ..geometry.vertebra_frame import body_centre
from .fit import fit_spine

DEFAULT_DETECTION_SD_MM = 2.0
# deg of axial rotation per mm of lateral deviation, fitted on the training variants (TRAIN_SEEDS) with
# `python -m xdrr_ros.evaluation.spine_calibration` (see that module)
AXIAL_COUPLING_DEG_PER_MM = 0.68


def simulate_centre_detections(truth_models, sigma_mm=DEFAULT_DETECTION_SD_MM, seed=0):
    """{label: detected body centre (3,)}: the true VBC + N(0, sigma^2 I) (seeded), from ground-truth models."""
    rng = np.random.default_rng([int(seed), 77])
    labels = sort_cranial_to_caudal(truth_models)
    noise = rng.normal(0.0, sigma_mm, (len(labels), 3))
    return {lv: body_centre(truth_models[lv].landmarks_world()) + noise[i] for i, lv in enumerate(labels)}


def _tangents(c):
    """Unit cranial tangents (n, 3) of a centre curve (n, 3) ordered cranial -> caudal."""
    t = np.empty_like(c)
    t[1:-1] = c[:-2] - c[2:]
    t[0], t[-1] = c[0] - c[1], c[-2] - c[-1]
    return t / np.linalg.norm(t, axis=1, keepdims=True)


def _min_rotation(a, b):
    """The smallest rotation taking unit vector a to unit vector b."""
    v, cos = np.cross(a, b), float(a @ b)
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k / (1.0 + cos)


def lateral_deviation(c):
    """x-deviation (n,) mm of each centre from the chord between the end centres (frontal plane)."""
    z0, z1 = c[0, 2], c[-1, 2]
    f = (c[:, 2] - z0) / (z1 - z0) if abs(z1 - z0) > 1e-6 else np.zeros(len(c))
    return c[:, 0] - (c[0, 0] + f * (c[-1, 0] - c[0, 0]))


def _rot_z(deg):
    a = np.deg2rad(deg)
    return np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])


def constructed_poses(centres, stats, coupling=AXIAL_COUPLING_DEG_PER_MM):
    """Steps 1-3 of the module doc: {label: 4x4 pose} from {label: centre}, no fit."""
    labels = [lv for lv in stats.levels if lv in centres]
    c = np.array([centres[lv] for lv in labels], float)
    tc = np.array([stats.template_poses[lv][:3, 3] for lv in labels])
    s = 1.0
    if len(labels) >= 3:
        arc = float(np.linalg.norm(np.diff(c, axis=0), axis=1).sum())
        s = float(np.clip(arc / stats.arc_length_mm(labels), 0.8, 1.2))
    t, tt = _tangents(c), _tangents(tc)
    alpha = coupling * (lateral_deviation(c) - lateral_deviation(tc)) if len(labels) >= 3 else np.zeros(len(c))
    out = {}
    for i, lv in enumerate(labels):
        pose = np.eye(4)
        rot = _min_rotation(tt[i], t[i]) @ stats.template_poses[lv][:3, :3]
        pose[:3, :3] = s * rot @ _rot_z(alpha[i])
        pose[:3, 3] = c[i]
        out[lv] = pose
    return out


def initial_poses(centres, stats, weights=None, sigma_mm=DEFAULT_DETECTION_SD_MM,
                  coupling=AXIAL_COUPLING_DEG_PER_MM, anchor_deg=(10.0, 10.0, 3.0)):
    """{label: 4x4 initial pose} from {label: body centre (3,)} (steps 1-4 of the module doc); ``weights``
    {label: detection confidence} (default 1); ``anchor_deg`` (world x, y, z): how far the fit may turn
    the constructed orientations (tight about z: the centres say nothing about axial rotation beyond the
    coupling; loose tilts, which the centre chain determines)."""
    start = constructed_poses(centres, stats, coupling)
    fit = fit_spine(stats, start, centres={lv: centres[lv] for lv in start}, weights=weights,
                    sigma_centre_mm=sigma_mm, anchor_deg=anchor_deg)
    return fit.poses


def initial_models(centres, stats, templates, **kw):
    """{label: VertebraModel} with the level's mean shape (``templates`` {label: VertebraModel}, the
    undeformed CT) at the initial poses from ``centres`` (keywords: :func:`initial_poses`)."""
    poses = initial_poses(centres, stats, **kw)
    return {lv: VertebraModel(lv, templates[lv].mesh, templates[lv].landmarks_local, pose)
            for lv, pose in poses.items()}
