# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The prior-guided translator's shape-prior input: known answers on synthetic vertebrae (no CT)."""
from dataclasses import replace

import numpy as np
import pytest

from test_translation_patches import SIZE, _dot_image, _model, _peak, _view
from xdrr_ros.drr.renderer import MeshDRRRenderer
from xdrr_ros.geometry.patch import vertebra_patch_transform
from xdrr_ros.geometry.pose import matrix_to_pose_vector
from xdrr_ros.translation.dataset import Augmentation, PairSampler, VariantData
from xdrr_ros.translation.prior import displaced_prior, prior_patch
from xdrr_ros.translation.training import from_network

SPINE_Z_MM = (("T1", 50.0), ("T2", 25.0), ("T7", 30.0), ("T8", 0.0), ("T9", -30.0))


def test_prior_channels_are_the_models_drrs_and_zero_for_an_absent_neighbour():
    view = _view()
    models = {lv: _model(lv, z) for lv, z in SPINE_Z_MM}
    r = MeshDRRRenderer(backend="cpu")
    for lv, m in models.items():
        r.add_object(lv, m.mesh)
    for level, absent in (("T8", None), ("T1", 0)):                  # T1 has no superior neighbour (C7)
        a, _ = vertebra_patch_transform(view, models[level], SIZE)
        pv = view.with_patch_transform(a, SIZE, SIZE)
        prior = prior_patch(r, pv, level, models)
        assert prior.shape == (3, SIZE, SIZE)
        r.set_views([pv])
        np.testing.assert_array_equal(prior[1], r.render(level, models[level].pose[None])[0, 0])
        np.testing.assert_allclose(_peak(prior[1]), [(SIZE - 1) / 2] * 2, atol=0.3)   # the crop's centre
        if absent is not None:
            assert not prior[absent].any()
            assert prior[2].any()
        else:
            assert prior[0].any() and prior[2].any()


def test_displaced_prior_is_the_template_moved_within_the_ranges_about_its_own_frame():
    from scipy.spatial.transform import Rotation

    template = _model("T8", 0.0, radius=10.0)
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_euler("xyz", [10.0, -20.0, 35.0], degrees=True).as_matrix()
    pose[:3, 3] = (5.0, -3.0, 40.0)
    draws = [displaced_prior(template, pose, np.random.default_rng([1, k]), 4.0, 8.0) for k in range(50)]
    dv = np.array([matrix_to_pose_vector(np.linalg.inv(pose) @ d.pose) for d in draws])
    assert np.abs(dv[:, :3]).max() <= 4.0 and np.abs(dv[:, :3]).max() > 3.0
    assert np.abs(dv[:, 3:]).max() <= 8.0 + 1e-9 and np.abs(dv[:, 3:]).max() > 6.0
    assert all(d.mesh is template.mesh and d.label == "T8" for d in draws)
    again = displaced_prior(template, pose, np.random.default_rng([1, 0]), 4.0, 8.0)
    np.testing.assert_array_equal(again.pose, draws[0].pose)            # seeded


def test_pair_sampler_crops_about_the_displaced_prior_and_pairs_it_with_the_truth():
    """With prior templates the input has 4 channels; the middle prior (a smaller sphere: the mean shape is
    not the truth) sits at the crop's centre, the X-ray and target where the truth is, and they stay paired."""
    view = _view()
    truth = {lv: _model(lv, z) for lv, z in SPINE_Z_MM}
    templates = {lv: _model(lv, z, radius=10.0) for lv, z in SPINE_Z_MM}
    data = VariantData(0, {"pa": view}, {}, {}, truth)
    still = replace(Augmentation(), shift_mm=0.0, scale=(1.0, 1.0), rotation_deg=0.0, endplate_deg=0.0)
    sampler = PairSampler([data], "pa", ["T8"], SIZE, still, prior_templates=templates)
    dot = _dot_image(view, truth["T8"].pose[:3, 3])
    offsets = []
    for k in range(4):
        x, y = sampler.pair(0, "T8", np.random.default_rng(k), display=dot)
        assert x.shape == (4, SIZE, SIZE)
        prior = from_network(x[1:])
        np.testing.assert_allclose(_peak(prior[1]), [(SIZE - 1) / 2] * 2, atol=0.3)
        np.testing.assert_allclose(_peak(x[0]), _peak(y[1]), atol=1.0)
        assert prior[1].max() < y[1].max()                           # the smaller mean shape, not the truth
        assert prior[0].any() and prior[2].any()                      # the neighbours' priors too
        offsets.append(np.linalg.norm(_peak(y[1]) - _peak(prior[1])))
    assert max(offsets) > 1.0                                         # the prior was displaced


@pytest.fixture(scope="module")
def prior_weights(tmp_path_factory):
    import torch

    from xdrr_ros.translation.networks import UNetGenerator
    from xdrr_ros.translation.translator import export_weights

    d = tmp_path_factory.mktemp("prior_weights")
    for view, prior in (("pa", True), ("lat", False)):
        torch.manual_seed(0)
        export_weights(UNetGenerator(in_channels=4 if prior else 1, ngf=4, depth=6), view,
                       d / f"translator_{view}.pt", {"patch_size": SIZE, "prior_input": prior,
                                                     "command": "xdrr train translator test"})
    return d


def test_a_prior_guided_translator_sees_the_models_priors(prior_weights):
    from xdrr_ros.translation.translator import Translator

    view = _view()
    models = {lv: _model(lv, z) for lv, z in SPINE_Z_MM}
    t = Translator(views=("pa",), weights_dir=prior_weights)
    assert t.prior_input
    image = np.random.default_rng(0).random((256, 256)).astype(np.float32)
    crops = t.crops(image, "pa", view, models, labels=["T8"])
    assert list(crops) == ["T8"]
    x, a, _ = crops["T8"]
    r = MeshDRRRenderer(backend="cpu")
    for lv, m in models.items():
        r.add_object(lv, m.mesh)
    expected = prior_patch(r, view.with_patch_transform(a, SIZE, SIZE), "T8", models)
    np.testing.assert_allclose(from_network(x[1:]), expected, atol=0.02)     # float32 [-1, 1] round trip
    out = t.translate(image, "pa", view, models, labels=["T8", "T9"])
    assert sorted(out) == ["T8", "T9"] and out["T8"].image.shape == (3, SIZE, SIZE)


def test_views_that_disagree_on_the_prior_input_are_a_clear_error(prior_weights):
    from xdrr_ros.translation.translator import Translator, TranslatorWeightsError

    with pytest.raises(TranslatorWeightsError, match="prior_input"):
        Translator(weights_dir=prior_weights)


def test_a_table3_trial_crops_about_the_mean_shape_at_the_start_and_displaced_neighbours():
    from xdrr_ros.evaluation.target_comparison import trial_initial_models

    truth = {lv: _model(lv, z) for lv, z in SPINE_Z_MM}
    templates = {lv: _model(lv, z, radius=10.0) for lv, z in SPINE_Z_MM}
    start = truth["T8"].pose.copy()
    start[:3, 3] += (3.0, -2.0, 4.0)
    initial = trial_initial_models("T8", start, truth, templates, np.random.default_rng(0))
    assert sorted(initial) == ["T7", "T8", "T9"]
    assert all(m.mesh is templates[lv].mesh for lv, m in initial.items())   # never the variant's own mesh
    np.testing.assert_array_equal(initial["T8"].pose, start)
    for lv in ("T7", "T9"):
        dv = matrix_to_pose_vector(np.linalg.inv(truth[lv].pose) @ initial[lv].pose)
        assert 0 < np.abs(dv[:3]).max() <= 5.0 and np.abs(dv[3:]).max() <= 10.0 + 1e-9


def test_training_steps_on_prior_guided_pairs_fit_them():
    """A generator and discriminator of 4 input channels train on the sampler's prior-guided batches: the L1
    on a fixed batch falls."""
    import torch

    from xdrr_ros.translation.training import TrainConfig, _Run, to_network

    view = _view()
    truth = {lv: _model(lv, z) for lv, z in SPINE_Z_MM}
    data = VariantData(0, {"pa": view}, {"pa": np.zeros((256, 256), np.float16)},
                       {"pa": np.zeros((256, 256), np.float16)}, truth)
    templates = {lv: _model(lv, z, radius=10.0) for lv, z in SPINE_Z_MM}
    x, y = PairSampler([data], "pa", ["T8"], SIZE, Augmentation(), seed=1, prior_templates=templates).batch(2)
    config = TrainConfig(size=SIZE, ngf=4, ndf=4, in_channels=4, gan_weight=1.0, lr=2e-3)
    torch.manual_seed(0)
    run = _Run(config, "cpu")
    x, y = torch.from_numpy(x), torch.from_numpy(to_network(y))
    losses = [run.step(x, y, config)[0] for _ in range(15)]
    assert x.shape[1] == 4 and np.isfinite(losses).all() and losses[-1] < 0.7 * losses[0]
