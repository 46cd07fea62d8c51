# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Translator training: seeded, checkpointed, and a resumed run continues exactly where it stopped."""
import json

import numpy as np
import pytest

from xdrr_ros.translation.dataset import Augmentation, PairSampler, VariantData
from xdrr_ros.translation.training import TrainConfig, from_network, to_network, train

from test_translation_patches import _model, _view


def _sampler(seed=0):
    view = _view()
    models = {lv: _model(lv, z) for lv, z in (("T7", 30.0), ("T8", 0.0), ("T9", -30.0))}
    soft = (0.5 + 0.1 * np.random.default_rng(0).random((256, 256))).astype(np.float16)
    data = VariantData(0, {"pa": view}, {"pa": soft}, {"pa": np.zeros((256, 256), np.float16)}, models)
    return PairSampler([data], "pa", ["T8"], 64, Augmentation(), seed=seed)


def _run(folder, iterations):
    sampler = _sampler()
    val_x, val_y = _sampler(seed=9).batch(2)
    cfg = TrainConfig(size=64, ngf=4, ndf=4, batch=2, iterations=iterations, validate_every=2, threads=1)
    return train(cfg, sampler, val_x, val_y, folder, progress=False)


def test_resumed_training_equals_an_uninterrupted_run(tmp_path):
    straight, new = _run(tmp_path / "straight", 4)
    assert new is None
    assert _run(tmp_path / "resumed", 2).resumed_from_iteration is None
    resumed, resumed_from = _run(tmp_path / "resumed", 4)     # continues from the checkpoint at iteration 2
    assert resumed_from == 2                                  # what the exported metadata records
    a = json.loads((straight / "history.json").read_text())["history"]
    b = json.loads((resumed / "history.json").read_text())["history"]
    assert [h["iteration"] for h in a] == [h["iteration"] for h in b] == [2, 4]
    assert b[1]["seconds"] >= b[0]["seconds"]                 # wall time counts over both sessions
    for key in ("train_l1_mm", "val_l1_mm", "gan_g", "gan_d"):
        np.testing.assert_allclose([h[key] for h in a], [h[key] for h in b], rtol=1e-6)
    for name in ("best.pt", "checkpoint.pt", "loss_curve.png"):
        assert (resumed / name).stat().st_size > 0


def test_target_scaling_round_trips():
    mm = np.array([0.0, 3.0, 12.0, 23.9])
    np.testing.assert_allclose(from_network(to_network(mm)), mm, atol=1e-5)
    assert to_network(-1.0) == -1.0 and from_network(-3.0) == 0.0


def test_training_seeds_come_from_the_reserved_pool():
    from xdrr_ros.translation import dataset as ds

    assert ds.training_seeds() == ds.TRAIN_SEEDS == tuple(range(100, 116))
    assert ds.training_seeds(48) == tuple(range(100, 148))
    evaluated = set(ds.evaluation_seeds(0, 3)) | set(ds.VALIDATION_SEEDS)
    assert not evaluated & set(ds.TRAIN_SEED_POOL)
    with pytest.raises(ValueError):
        ds.training_seeds(101)


def test_case_seeds_are_evaluation_or_validation_variants():
    from xdrr_ros.translation import dataset as ds

    assert ds.case_seeds(1, 2) == ds.evaluation_seeds(1, 2) == (1100, 1101)
    assert ds.case_seeds(1, 2, validation=True) == ds.VALIDATION_SEEDS == (200, 201)
    assert ds.case_seeds(5, 1, validation=True) == (200,)                    # the seed does not pick them
    with pytest.raises(ValueError):
        ds.case_seeds(0, 3, validation=True)


def test_context_data_is_built_once_then_read_from_the_cache(tmp_path, monkeypatch):
    from xdrr_ros.translation import dataset as ds

    monkeypatch.setenv("XDRR_CACHE", str(tmp_path))
    rng = np.random.default_rng(3)
    made = {n: (rng.random((8, 8)).astype(np.float16), rng.random((8, 8)).astype(np.float16)) for n in ("pa", "lat")}
    calls = []
    monkeypatch.setattr(ds, "build_context_data", lambda seed, size: calls.append((seed, size)) or made)
    first = ds.context_data(7, 8)
    second = ds.context_data(7, 8)
    assert calls == [(7, 8)]                                   # the second call read the file
    assert sorted(tmp_path.rglob("*.npz"))[0].name == "7-8-context.npz"
    for n in ("pa", "lat"):
        for a, b, c in zip(first[n], second[n], made[n]):
            np.testing.assert_array_equal(a, c)
            np.testing.assert_array_equal(b, c)
