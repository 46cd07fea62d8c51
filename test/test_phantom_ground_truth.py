# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Ground-truth DRR patches and the ``xdrr simulate`` command."""
import json

import numpy as np
import pytest

from xdrr_ros.phantom.geometry import CArmGeometry, biplanar_views
from xdrr_ros.geometry.patch import vertebra_patch_transform
from xdrr_ros.phantom.ground_truth import ground_truth_patches
from xdrr_ros.phantom.models import ct_vertebra_models


@pytest.fixture(scope="module")
def case():
    models = ct_vertebra_models()
    views = biplanar_views(geometry=CArmGeometry().scaled(512))
    return models, views


def test_patch_transform_centres_vbc(case):
    models, views = case
    for name, view in views.items():
        a, side_px = vertebra_patch_transform(view, models["T8"], size=128)
        pv = view.with_patch_transform(a, 128, 128)
        np.testing.assert_allclose(pv.project(models["T8"].pose[:3, 3]), [63.5, 63.5], atol=1e-9)
        # the neighbours' body centres fall inside the patch
        for lv in ("T7", "T9"):
            u, v = pv.project(models[lv].pose[:3, 3])
            assert 5 < u < 123 and 5 < v < 123, (name, lv)
        assert 60 < side_px < 400


def test_patches_channels(case):
    models, views = case
    patches = ground_truth_patches(models, views, levels=["T1", "T8"], size=64)
    for name in views:
        p = patches["T8"][name]
        assert p.image.shape == (3, 64, 64) and p.labels == ("T7", "T8", "T9")
        sup, mid, inf = p.image
        assert mid[28:36, 28:36].mean() > 2.0          # ~2 x 0.5 mm cortex + 0.1 x ~28 mm cancellous
        rows = np.arange(64)[:, None]
        centroid = [(rows * ch).sum() / ch.sum() for ch in (sup, mid, inf)]
        assert centroid[0] < centroid[1] < centroid[2]  # superior above (v down = inferior)
        t1 = patches["T1"][name]
        assert t1.labels[0] is None and not t1.image[0].any() and t1.image[1].any()


def test_simulate_cli(tmp_path):
    import cv2
    import yaml

    from xdrr_ros.anatomy.vertebra_io import load_vertebrae
    from xdrr_ros.cli import main
    from xdrr_ros.geometry.projection import ProjectionModel

    out = tmp_path / "sim"
    assert main(["simulate", "--undeformed", "--size", "192", "--patch-size", "64", "--out", str(out)]) == 0
    for name in ("pa", "lat"):
        img = np.load(out / f"{name}.npy")
        png = cv2.imread(str(out / f"{name}.png"), cv2.IMREAD_UNCHANGED)
        assert img.shape == (192, 192) and img.dtype == np.float32 and png.dtype == np.uint16
        np.testing.assert_array_equal(png, np.round(img * 65535).astype(np.uint16))
        cam = yaml.safe_load(open(out / f"{name}.yaml"))
        assert cam["image_width"] == 192 and cam["distortion_model"] == "plumb_bob"
        view = ProjectionModel.from_camera_info(cam["p"], cam["image_width"], cam["image_height"])
        doc = json.load(open(out / "ground_truth.json"))
        np.testing.assert_allclose(view.p, np.array(doc["views"][name]["p_mm"]), rtol=1e-12)
    frame, recs, _ = load_vertebrae(out / "ground_truth.json")
    models = ct_vertebra_models()
    assert frame == "xray_world" and list(recs) == list(models)
    for lv, r in recs.items():
        np.testing.assert_allclose(r["pose_mm"], models[lv].pose, atol=1e-9)
        np.testing.assert_allclose(r["landmarks_m"], r["landmarks_mm"] / 1000.0)
    assert (out / "overlay.png").exists()
    with np.load(out / "gt_patches.npz") as z:
        assert z["L1_pa_image"].shape == (3, 64, 64) and z["L1_lat_a"].shape == (3, 3)
