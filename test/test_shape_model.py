# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Affine MLS (Schaefer et al. 2006) and the MLS + PCA vertebra shape model: known answers, seeded."""
import numpy as np
import pytest

from xdrr_ros.anatomy.mls import mls_deform, mls_weight_matrix
from xdrr_ros.anatomy.shape_model import HANDLE_NAMES, ShapeModel, build_shape_model, find_handles
from xdrr_ros.evaluation.synthetic import synthetic_vertebra


@pytest.fixture(scope="module")
def vertebra():
    return synthetic_vertebra()


@pytest.fixture(scope="module")
def model(vertebra):
    return build_shape_model("L1", vertebra.mesh, vertebra.landmarks_local, n_samples=300, seed=3)


def _random_setup(seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(13, 3)) * 20, rng.normal(size=(500, 3)) * 25, rng


def test_mls_handles_at_rest_is_identity():
    handles, points, _ = _random_setup()
    np.testing.assert_allclose(mls_deform(points, handles, handles), points, atol=1e-9)
    # points on the handles themselves too
    np.testing.assert_allclose(mls_deform(handles, handles, handles), handles, atol=1e-9)


def test_mls_reproduces_global_affine_maps():
    handles, points, rng = _random_setup(1)
    lin = np.eye(3) + 0.3 * rng.normal(size=(3, 3))
    off = rng.normal(size=3) * 10
    np.testing.assert_allclose(mls_deform(points, handles, handles @ lin.T + off), points @ lin.T + off,
                               atol=1e-8)


def test_mls_is_linear_in_deformed_handles():
    handles, points, rng = _random_setup(2)
    a = mls_weight_matrix(points, handles)
    np.testing.assert_allclose(a.sum(1), 1.0, atol=1e-12)
    q1, q2 = handles + rng.normal(size=handles.shape), handles + rng.normal(size=handles.shape)
    np.testing.assert_allclose(mls_deform(points, handles, 0.3 * q1 + 0.7 * q2), 0.3 * (a @ q1) + 0.7 * (a @ q2),
                               atol=1e-9)


def test_mls_rejects_coplanar_handles():
    flat = np.c_[np.random.default_rng(0).normal(size=(6, 2)), np.zeros(6)]
    with pytest.raises(ValueError):
        mls_weight_matrix(np.zeros((1, 3)), flat)


def test_handles_found_on_template(vertebra):
    h = find_handles(vertebra.mesh.outer, vertebra.landmarks_local)
    assert h.shape == (len(HANDLE_NAMES), 3)
    names = dict(zip(HANDLE_NAMES, h))
    assert names["sup_anterior"][0] > names["sup_posterior"][0]          # X anterior
    assert names["sup_left"][1] > names["sup_right"][1]                  # Y left
    assert names["sup_anterior"][2] > names["inf_anterior"][2]           # Z cranial
    assert names["spinous_tip"][0] < names["left_pedicle"][0] < names["sup_posterior"][0]
    assert names["left_transverse_tip"][1] > names["left_pedicle"][1]


def test_pca_modes_orthonormal_and_sorted(model):
    c = model.components
    np.testing.assert_allclose(c @ c.T, np.eye(model.n_modes), atol=1e-10)
    assert np.all(np.diff(model.eigenvalues) <= 1e-12)
    assert np.all(np.diff(model.explained_variance_ratio) <= 1e-12)
    assert 0.95 <= model.explained_variance_ratio.sum() <= 1.0 + 1e-12
    assert model.modes.shape == (model.n_modes, 2, len(model.mean_outer), 3)


def test_shape_is_linear_and_mean_is_template(model, vertebra):
    np.testing.assert_allclose(model.outer(), vertebra.mesh.outer)
    np.testing.assert_allclose(model.inner(), vertebra.mesh.inner)
    np.testing.assert_allclose(model.landmarks(), vertebra.landmarks_local, atol=1e-6)
    u = np.linspace(-1, 1, model.n_modes)
    expect = vertebra.mesh.outer + np.tensordot(u, model.modes[:, 0], 1)
    np.testing.assert_allclose(model.outer(u), expect)
    # the vertex modes are the MLS images of the handle modes
    a = mls_weight_matrix(vertebra.mesh.outer, model.rest_handles)
    np.testing.assert_allclose(model.outer(u), a @ model.handles(u), atol=1e-8)


def test_mode_magnitudes_are_plausible(model):
    """One SD of the first mode moves the handles by millimetres, not by metres or microns."""
    rms = np.sqrt((model.handle_modes[0] ** 2).sum(-1).mean())
    assert 0.3 < rms < 5.0


def test_seeded_and_truncation(model, vertebra, tmp_path):
    again = build_shape_model("L1", vertebra.mesh, vertebra.landmarks_local, n_samples=300, seed=3)
    np.testing.assert_array_equal(again.modes, model.modes)
    small = model.truncated(2)
    assert small.n_modes == 2
    np.testing.assert_allclose(small.outer([0.5, -1]), model.outer([0.5, -1]))
    model.save(tmp_path / "m.npz")
    back = ShapeModel.load(tmp_path / "m.npz")
    np.testing.assert_allclose(back.outer([1.0]), model.outer([1.0]))
    assert back.label == "L1"


def test_max_modes_caps_the_modes_and_zero_is_refused(vertebra):
    """``max_modes`` keeps at most that many modes; 0 is refused (it used to mean "all")."""
    one = build_shape_model("L1", vertebra.mesh, vertebra.landmarks_local, n_samples=300, seed=3, max_modes=1)
    assert one.n_modes == 1
    with pytest.raises(ValueError, match="at least one mode"):
        build_shape_model("L1", vertebra.mesh, vertebra.landmarks_local, n_samples=300, seed=3, max_modes=0)


def _level_modes_with_one_thread(label, mesh, landmarks, n_modes):
    """level_shape_model's modes in a spawned process whose BLAS runs one thread (as a registration worker)."""
    from xdrr_ros.anatomy.shape_model import level_shape_model

    return level_shape_model(label, mesh, landmarks, n_modes).modes


def test_level_shape_model_is_the_same_in_every_process(vertebra, monkeypatch):
    """Shape coefficients cross process boundaries (registration workers, the spine node, a subscriber): the
    level's shape model built in a spawned one-thread process has the same modes, signs included."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from xdrr_ros.anatomy.shape_model import SHAPE_MODEL_SEED, level_shape_model

    here = level_shape_model("L1", vertebra.mesh, vertebra.landmarks_local, 4)
    ref = build_shape_model("L1", vertebra.mesh, vertebra.landmarks_local, seed=SHAPE_MODEL_SEED, max_modes=4)
    np.testing.assert_array_equal(here.modes, ref.modes)
    for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        monkeypatch.setenv(k, "1")
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        there = pool.submit(_level_modes_with_one_thread, "L1", vertebra.mesh, vertebra.landmarks_local,
                            4).result(timeout=120)
    assert here.n_modes == 4
    np.testing.assert_allclose(there, here.modes, atol=1e-9 * float(np.abs(here.modes).max()))
