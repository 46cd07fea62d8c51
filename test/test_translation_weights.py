# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""The shipped translator weights: loading, a held-out patch's quality, determinism, clear errors."""
import pathlib
import shutil

import numpy as np
import pytest

from xdrr_ros.evaluation.translator_quality import patch_scores
from xdrr_ros.translation.training import DRR_SCALE_MM
from xdrr_ros.translation.translator import (WEIGHTS_DIR, Translator, TranslatorWeightsError, load_generator,
                                             weights_path)

FIXTURE = pathlib.Path(__file__).parent / "data" / "translator_heldout_patches.npz"
# Middle-channel SSIM of the shipped weights (prior-guided: the X-ray patch + the initial models' DRRs) on the
# fixture's held-out patches (T4, T8, L1 of evaluation variant 1000, radiographs with the bone slope of
# 2026-12-15, phantom.xray.BONE_SLOPE; inputs high-passed as the weights' input_highpass_px says):
# pa 0.74 / 0.69 / 0.74, lat 0.79 / 0.79 / 0.80 (mean 0.72 / 0.79; tools/make_translator_fixture.py prints them,
# 2026-12-22; the plain weights shipped before: 0.69 / 0.77). The floor sits
# below with a margin for float differences across machines; an untrained generator scores ~0.05 on the same
# patches.
MIN_MIDDLE_SSIM = {"pa": 0.65, "lat": 0.72}


@pytest.fixture(scope="module")
def translator():
    return Translator()


def test_shipped_weights_load_with_their_metadata(translator):
    for view in ("pa", "lat"):
        meta = translator.metadata[view]
        assert meta["view"] == view and meta["patch_size"] == translator.size == 128
        assert len(meta["held_out_levels"]) >= 3 and not set(meta["held_out_levels"]) & set(meta["train_levels"])
        assert meta["train_seeds"] and meta["command"].startswith("xdrr train translator")
    total = sum(weights_path(v).stat().st_size for v in ("pa", "lat"))
    assert total <= 30 * 2 ** 20


def test_shipped_weights_crop_upright_vertebrae(translator):
    """The shipped weights were trained on crops turned upright along the vertebra's projected axis, and the
    translator crops so at run time (the same transform as the training pairs)."""
    from xdrr_ros.geometry.patch import vertebra_patch_transform
    from xdrr_ros.phantom.models import ct_vertebra_models
    from xdrr_ros.phantom.geometry import biplanar_views

    assert all(translator.metadata[v]["crop_alignment"] == "vertebra" for v in ("pa", "lat")) and translator.align
    model = ct_vertebra_models(["T8"])["T8"]
    view = biplanar_views()["lat"]
    image = np.zeros((view.height, view.width), np.float32)
    _, a, _ = translator.crops(image, "lat", view, {"T8": model})["T8"]
    np.testing.assert_allclose(a, vertebra_patch_transform(view, model, translator.size, align=True)[0])
    assert not np.allclose(a, vertebra_patch_transform(view, model, translator.size)[0])


def test_held_out_fixture_quality(translator):
    with np.load(FIXTURE) as z:
        for view in ("pa", "lat"):
            x, y = z[f"{view}_input"].astype(np.float32), z[f"{view}_target"].astype(np.float32)
            pred, _ = translator.run_network(view, x)
            ssim = [patch_scores(p, t, DRR_SCALE_MM)["middle"][0] for p, t in zip(pred, y)]
            assert np.mean(ssim) > MIN_MIDDLE_SSIM[view], (view, ssim)


def _inputs(translator, view, n, seed):
    """Random network inputs (n, C, 128, 128) of the shipped weights of ``view``."""
    c = translator.generators[view].config["in_channels"]
    return np.random.default_rng(seed).normal(size=(n, c, 128, 128)).astype(np.float32)


def test_deterministic_inference_is_bit_identical(translator):
    x = _inputs(translator, "pa", 3, 0)
    a, _ = translator.run_network("pa", x)
    b, _ = translator.run_network("pa", x)
    np.testing.assert_array_equal(a, b)
    one, _ = translator.run_network("pa", x[:1])
    np.testing.assert_allclose(one[0], a[0], atol=1e-4)           # batching does not change the answer


def test_uncertainty_passes_are_seeded_and_keep_the_prediction(translator):
    x = _inputs(translator, "lat", 2, 1)
    det, _ = translator.run_network("lat", x)
    pred, sd = translator.run_network("lat", x, uncertainty_passes=4, seed=3)
    _, sd2 = translator.run_network("lat", x, uncertainty_passes=4, seed=3)
    np.testing.assert_array_equal(pred, det)
    np.testing.assert_array_equal(sd, sd2)
    assert sd.shape == pred.shape and (sd >= 0).all() and sd.max() > 0
    after, _ = translator.run_network("lat", x)
    np.testing.assert_array_equal(after, det)                    # dropout switched back off


def test_missing_and_mismatched_weights_are_clear_errors(tmp_path):
    with pytest.raises(TranslatorWeightsError, match="no translator weights for view 'pa'"):
        load_generator("pa", weights_dir=tmp_path)
    with pytest.raises(TranslatorWeightsError, match="trained for 128 px patches, not 256"):
        load_generator("pa", size=256)
    shutil.copy(weights_path("pa"), weights_path("lat", tmp_path))
    with pytest.raises(TranslatorWeightsError, match="holds weights for view 'pa', not 'lat'"):
        load_generator("lat", weights_dir=tmp_path)
    weights_path("pa", tmp_path).write_bytes(b"not a torch file")
    with pytest.raises(TranslatorWeightsError, match="cannot read"):
        load_generator("pa", weights_dir=tmp_path)
    with pytest.raises(TranslatorWeightsError, match="no weights for view 'ap'"):
        Translator(views=("pa",)).translate(np.zeros((8, 8)), "ap", None, {})
    assert WEIGHTS_DIR.is_dir()


@pytest.mark.parametrize("field, pa, lat", [("patch_size", 64, 32), ("dilation", 1.5, 2.0),
                                            ("crop_alignment", "vertebra", "image")])
def test_views_whose_weights_disagree_are_refused(tmp_path, field, pa, lat):
    from xdrr_ros.translation.networks import UNetGenerator
    from xdrr_ros.translation.translator import export_weights

    for view, value in (("pa", pa), ("lat", lat)):
        export_weights(UNetGenerator(ngf=2, depth=5), view, weights_path(view, tmp_path),
                       {"patch_size": 32, "dilation": 1.5, "crop_alignment": "image", field: value})
    with pytest.raises(TranslatorWeightsError, match=f"views 'pa' .*'lat' .*disagree on {field}"):
        Translator(weights_dir=tmp_path)
    assert Translator(views=("lat",), weights_dir=tmp_path).metadata["lat"][field] == lat


def test_each_view_is_fed_the_input_high_pass_its_weights_were_trained_with(tmp_path):
    """Weights trained with ``--input-highpass`` record its sigma; the translator applies it to that view's crops
    (weights without the field get none)."""
    from xdrr_ros.phantom.geometry import biplanar_views
    from xdrr_ros.phantom.models import ct_vertebra_models
    from xdrr_ros.translation.appearance import normalise_patch
    from xdrr_ros.translation.networks import UNetGenerator
    from xdrr_ros.translation.patches import crop_patch
    from xdrr_ros.translation.translator import export_weights

    for view, extra in (("pa", {"input_highpass_px": 6.0}), ("lat", {})):
        export_weights(UNetGenerator(ngf=2, depth=5), view, weights_path(view, tmp_path),
                       {"patch_size": 32, "crop_alignment": "vertebra", **extra})
    translator = Translator(weights_dir=tmp_path)
    assert translator.highpass_px == {"pa": 6.0, "lat": 0.0}
    assert translator.pair_settings("pa") == {"align": True, "highpass_px": 6.0}   # Table I's pairs: the same inputs
    model = ct_vertebra_models(["T8"])["T8"]
    views = biplanar_views()
    for name, sigma in translator.highpass_px.items():
        view = views[name]
        image = np.random.default_rng(2).uniform(0, 1, (view.height, view.width)).astype(np.float32)
        x, a, xray = translator.crops(image, name, view, {"T8": model})["T8"]
        np.testing.assert_array_equal(x, normalise_patch(crop_patch(image, a, 32), True, sigma)[None])
        np.testing.assert_array_equal(xray, translator.xray_patch(image, a))   # the same crop, no high-pass
        assert np.array_equal(xray, x[0]) == (sigma == 0)
