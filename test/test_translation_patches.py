# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Translator patch geometry and paired augmentation: known answers on synthetic vertebrae (no CT)."""
from dataclasses import replace

import numpy as np
import pytest

from xdrr_ros.anatomy.vertebra import VertebraModel
from xdrr_ros.drr.synthetic import sphere_mesh
from xdrr_ros.geometry.patch import vertebra_patch_field_mm, vertebra_patch_transform
from xdrr_ros.phantom.geometry import CArmGeometry, carm_view
from xdrr_ros.translation.appearance import normalise_patch
from xdrr_ros.translation.dataset import Augmentation, PairSampler, VariantData
from xdrr_ros.translation.patches import crop_patch, elastic_field, endplate_homography, warp_elastic, warp_patch

LANDMARKS = np.array([[-22.0, 10.0, 0.0], [-22.0, -10.0, 0.0], [0.0, 0.0, 11.0], [0.0, 0.0, -11.0]])
SIZE = 64


def _model(label, z_mm, offset=(0.0, 0.0, 0.0), radius=12.0):
    pose = np.eye(4)
    pose[:3, 3] = np.array([0.0, 0.0, z_mm]) + offset
    return VertebraModel(label, sphere_mesh(radius=radius, cortex=1.0, subdivisions=3), LANDMARKS, pose)


def _view():
    return carm_view((0.0, -1.0, 0.0), (0.0, 0.0, -1.0), np.zeros(3), CArmGeometry().scaled(256))


def _dot_image(view, point, shape=(256, 256)):
    """An image with one bright pixel-wide Gaussian dot at the projection of ``point``."""
    u, v = view.project(np.asarray(point, float))
    vv, uu = np.mgrid[0:shape[0], 0:shape[1]]
    return np.exp(-((uu - u) ** 2 + (vv - v) ** 2) / (2 * 1.5 ** 2)).astype(np.float32)


def _peak(img):
    """Sub-pixel location (u, v) of the intensity centroid of an image's bright part."""
    w = np.where(img > 0.5 * img.max(), img, 0.0)
    vv, uu = np.mgrid[0:img.shape[0], 0:img.shape[1]]
    return np.array([(uu * w).sum() / w.sum(), (vv * w).sum() / w.sum()])


@pytest.mark.parametrize("shift, scale, rotation", [((0, 0, 0), 1.0, 0.0), ((4.0, -3.0, 5.0), 0.9, 17.0)])
def test_crop_lands_world_points_where_the_transform_says(shift, scale, rotation):
    view = _view()
    initial = _model("T8", 0.0, offset=(3.0, 2.0, -4.0))         # a run-time crop: initial model off by mm
    a, side_px = vertebra_patch_transform(view, initial, SIZE, shift_mm=shift, scale=scale, rotation_deg=rotation)
    patch_view = view.with_patch_transform(a, SIZE, SIZE)
    for point in ([0.0, 0.0, 0.0], [8.0, 0.0, 10.0], [-10.0, 0.0, -6.0]):
        crop = crop_patch(_dot_image(view, point), a, SIZE)
        np.testing.assert_allclose(_peak(crop), patch_view.project(np.array(point)), atol=0.15)
    centre = initial.pose[:3, 3] + np.asarray(shift, float)
    np.testing.assert_allclose(patch_view.project(centre), [(SIZE - 1) / 2] * 2, atol=1e-9)
    assert side_px > 0


@pytest.mark.parametrize("tilt_deg", [0.0, 25.0, -40.0, 120.0])
def test_aligned_crop_turns_the_vertebra_axis_up_the_patch(tilt_deg):
    """align=True: the projected cranial axis (pose Z) of a vertebra tilted in the image plane points up the
    patch (-v), its VBC stays at the centre, and a crop still lands world points where the transform says."""
    from scipy.spatial.transform import Rotation

    view = _view()                                               # looks along +y: the x-z plane is the image
    model = _model("T8", 0.0, offset=(3.0, 2.0, -4.0))
    model.pose[:3, :3] = Rotation.from_euler("y", tilt_deg, degrees=True).as_matrix()
    a, _ = vertebra_patch_transform(view, model, SIZE, align=True)
    pv = view.with_patch_transform(a, SIZE, SIZE)
    c = model.pose[:3, 3]
    du, dv = pv.project(c + 10.0 * model.pose[:3, 2]) - pv.project(c)
    assert abs(du) < 1e-6 and dv < 0, (du, dv)
    np.testing.assert_allclose(pv.project(c), [(SIZE - 1) / 2] * 2, atol=1e-9)
    point = c + [5.0, 0.0, 8.0]
    np.testing.assert_allclose(_peak(crop_patch(_dot_image(view, point), a, SIZE)), pv.project(point), atol=0.15)


def test_endplate_homography_moves_a_marker_identically_in_input_and_target():
    h = endplate_homography(SIZE, 4.0, -5.0)
    marker = np.zeros((SIZE, SIZE), np.float32)
    marker[14:17, 40:43] = 1.0
    xray, target = warp_patch(marker, h), warp_patch(np.stack([0 * marker, marker, 0 * marker]), h)
    np.testing.assert_array_equal(xray, target[1])
    moved = _peak(xray)
    expected = h @ np.array([41.0, 15.0, 1.0])
    np.testing.assert_allclose(moved, expected[:2] / expected[2], atol=0.2)
    assert np.linalg.norm(moved - [41.0, 15.0]) > 0.5            # it did move


def test_pair_sampler_pairs_input_and_target_under_augmentation():
    view = _view()
    models = {lv: _model(lv, z) for lv, z in (("T7", 30.0), ("T8", 0.0), ("T9", -30.0))}
    # the X-ray's only structure: a dot at the middle vertebra's centre; target: the rendered spheres
    dot = _dot_image(view, models["T8"].pose[:3, 3])
    data = VariantData(0, {"pa": view}, {"pa": np.zeros((256, 256), np.float16)},
                       {"pa": np.zeros((256, 256), np.float16)}, models)
    sampler = PairSampler([data], "pa", ["T8"], SIZE, Augmentation(), seed=3)
    rng = np.random.default_rng(5)
    for _ in range(4):
        x, y = sampler.pair(0, "T8", rng, display=dot)
        assert x.shape == (1, SIZE, SIZE) and y.shape == (3, SIZE, SIZE)
        # the dot (input) and the middle sphere's DRR (target) stay on the same pixel (a projective warp moves
        # a disc's centroid slightly differently from a point's: < 1 px; an unpaired warp moves it by several)
        np.testing.assert_allclose(_peak(x[0]), _peak(y[1]), atol=1.0)
        sup, inf = (_peak(y[c]) for c in (0, 2))
        assert np.linalg.norm(sup - _peak(y[1])) > 10 and np.linalg.norm(inf - _peak(y[1])) > 10


def test_mirror_augmentation_mirrors_input_and_target_alike():
    view = _view()
    models = {lv: _model(lv, z) for lv, z in (("T7", 30.0), ("T8", 0.0), ("T9", -30.0))}
    dot = _dot_image(view, models["T8"].pose[:3, 3] + [8.0, 0.0, 0.0])   # off the patch's vertical axis
    data = VariantData(0, {"pa": view}, {}, {}, models)
    still = replace(Augmentation(), shift_mm=0.0, scale=(1.0, 1.0), rotation_deg=0.0, endplate_deg=0.0)
    x, y = PairSampler([data], "pa", ["T8"], SIZE, still).pair(0, "T8", np.random.default_rng(1), display=dot)
    xm, ym = PairSampler([data], "pa", ["T8"], SIZE, replace(still, mirror=1.0)).pair(
        0, "T8", np.random.default_rng(1), display=dot)
    np.testing.assert_allclose(xm, x[..., ::-1], atol=1e-6)
    np.testing.assert_allclose(ym, y[..., ::-1], atol=1e-6)
    assert abs(_peak(xm[0])[0] - _peak(x[0])[0]) > 5        # the dot did move: it is off the mirror axis


def test_elastic_field_has_the_asked_amplitude_and_warps_a_marker_by_it():
    rng = np.random.default_rng(2)
    field = elastic_field(SIZE, 3.0, 8.0, rng)
    assert field.shape == (2, SIZE, SIZE)
    np.testing.assert_allclose(np.sqrt((field ** 2).mean()), 3.0, rtol=1e-5)
    marker = np.zeros((SIZE, SIZE), np.float32)
    marker[30:33, 20:23] = 1.0
    moved = _peak(warp_elastic(marker, field))    # output pixel p samples p + field(p): p + field(p) = the marker
    u, v = np.rint(moved).astype(int)
    np.testing.assert_allclose(moved + field[:, v, u], [21.0, 31.0], atol=0.5)
    assert np.linalg.norm(moved - [21.0, 31.0]) > 1.0
    np.testing.assert_array_equal(warp_elastic(np.stack([marker, marker]), field)[1], warp_elastic(marker, field))


def test_elastic_augmentation_warps_input_and_target_alike(monkeypatch):
    """The elastic augmentation warps the input and the target of a pair by one and the same field: the pair
    equals the unwarped pair (same crop) warped by the field the sampler drew (the input up to its z-scoring)."""
    import xdrr_ros.translation.dataset as ds

    drawn = []
    monkeypatch.setattr(ds, "elastic_field", lambda *a: drawn.append(elastic_field(*a)) or drawn[-1])
    view = _view()
    models = {lv: _model(lv, z) for lv, z in (("T7", 30.0), ("T8", 0.0), ("T9", -30.0))}
    dot = _dot_image(view, models["T8"].pose[:3, 3] + [6.0, 0.0, 4.0])
    data = VariantData(0, {"pa": view}, {}, {}, models)
    still = replace(Augmentation(), shift_mm=0.0, scale=(1.0, 1.0), rotation_deg=0.0, endplate_deg=0.0)
    x, y = PairSampler([data], "pa", ["T8"], SIZE, still).pair(0, "T8", np.random.default_rng(1), display=dot)
    xe, ye = PairSampler([data], "pa", ["T8"], SIZE, replace(still, elastic_px=4.0)).pair(
        0, "T8", np.random.default_rng(1), display=dot)
    (field,) = drawn
    np.testing.assert_allclose(ye, warp_elastic(y, field), atol=1e-5)
    assert np.corrcoef(xe.ravel(), warp_elastic(x, field).ravel())[0, 1] > 0.99   # z-scoring clips the dot
    assert np.abs(ye - y).max() > 1.0 and np.linalg.norm(_peak(xe[0]) - _peak(x[0])) > 0.5   # it did warp


SPINE_Z_MM = (("T6", 50.0), ("T7", 25.0), ("T8", 0.0), ("T9", -25.0), ("T10", -50.0))


@pytest.mark.parametrize("middle, hidden_level", [("T7", "T8"), ("T8", "T10")])
def test_unsupervised_levels_carry_no_target_anywhere(middle, hidden_level):
    """A held-out level's pixels (its silhouette dilated 2 px) are NaN in every channel of a pair it shows in,
    as the neighbour or two levels away; everything else is the unmasked target."""
    data = VariantData(0, {"pa": _view()}, {}, {}, {lv: _model(lv, z) for lv, z in SPINE_Z_MM})
    dot = np.zeros((256, 256), np.float32)
    still = replace(Augmentation(), shift_mm=0.0, scale=(1.0, 1.0), rotation_deg=0.0)
    _, plain = PairSampler([data], "pa", [middle], SIZE, still).pair(0, middle, np.random.default_rng(4), display=dot)
    _, masked = PairSampler([data], "pa", [middle], SIZE, still, unsupervised_levels=(hidden_level, "L1")).pair(
        0, middle, np.random.default_rng(4), display=dot)
    hidden = np.isnan(masked)
    assert hidden.any() and (hidden == hidden[:1]).all()                    # the same pixels in every channel
    np.testing.assert_array_equal(masked[~hidden], plain[~hidden])
    assert hidden[0][plain[1] > 1.0].mean() < 0.25                          # the middle but where it touches
    if hidden_level == "T8":
        assert np.isnan(masked[:, plain[2] > 0.0]).all()                    # all of the inferior neighbour


def test_a_held_out_level_three_away_is_masked_where_the_crop_shows_it():
    """The strict hold-out does not assume how far a patch reaches: with the levels 12 mm apart, a held-out
    level three levels from the middle one shows in the crop, and its pixels carry no target."""
    data = VariantData(0, {"pa": _view()}, {}, {}, {lv: _model(lv, z / 2.0) for lv, z in SPINE_Z_MM})
    still = replace(Augmentation(), shift_mm=0.0, scale=(1.0, 1.0), rotation_deg=0.0)
    sampler = PairSampler([data], "pa", ["T7"], SIZE, still, unsupervised_levels=("T10",))
    _, masked = sampler.pair(0, "T7", np.random.default_rng(4), display=np.zeros((256, 256), np.float32))
    assert np.isnan(masked).any() and (np.isnan(masked) == np.isnan(masked[:1])).all()


def test_the_training_loss_ignores_unsupervised_pixels():
    import torch

    from xdrr_ros.translation.training import TrainConfig, _Run

    run = _Run(TrainConfig(size=SIZE, ngf=4, ndf=4, gan_weight=0.0), "cpu")
    x = torch.zeros((1, 1, SIZE, SIZE))
    with torch.no_grad():
        fake = run.g(x)
    y = fake.clone()
    y[..., :SIZE // 2] = float("nan")             # unsupervised half; the supervised half is exact
    assert run.step(x, y, TrainConfig(size=SIZE, ngf=4, gan_weight=0.0))[0] == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("align", [True, False])
def test_pair_sampler_crops_with_its_alignment(align):
    """Without augmentation the sampler's crop is exactly the vertebra's patch transform of its alignment
    (upright for the shipped weights, image axes for older ones): training and run time share one geometry."""
    from scipy.spatial.transform import Rotation

    view = _view()
    model = _model("T8", 0.0)
    model.pose[:3, :3] = Rotation.from_euler("y", 30.0, degrees=True).as_matrix()
    data = VariantData(0, {"pa": view}, {}, {}, {"T8": model})
    still = replace(Augmentation(), shift_mm=0.0, scale=(1.0, 1.0), rotation_deg=0.0)
    sampler = PairSampler([data], "pa", ["T8"], SIZE, still, align=align)
    a, px_per_mm = sampler._geometry(view, data.models["T8"], np.random.default_rng(0))
    np.testing.assert_allclose(a, vertebra_patch_transform(view, model, SIZE, align=align)[0], atol=1e-12)
    assert px_per_mm == pytest.approx(SIZE / vertebra_patch_field_mm(model))
    assert np.allclose(a, vertebra_patch_transform(view, model, SIZE)[0]) != align


def test_context_shift_moves_the_surroundings_and_not_the_spine():
    """A dot in the context (ribs, organs) moves by the drawn offset (<= context_shift_mm per patch axis); a dot
    on the spine (in the full line integral, not in the context) stays on its pixel."""
    view = _view()
    models = {"T8": _model("T8", 0.0)}
    zero = np.zeros((256, 256), np.float32)
    context_dot = _dot_image(view, [25.0, 0.0, 10.0])
    spine_dot = _dot_image(view, [0.0, 0.0, 0.0])
    still = replace(Augmentation(), shift_mm=0.0, scale=(1.0, 1.0), rotation_deg=0.0, endplate_deg=0.0)
    for bone, context, moves in ((context_dot, context_dot, True), (spine_dot, zero, False)):
        data = VariantData(0, {"pa": view}, {"pa": zero}, {"pa": bone}, models,
                           context={"pa": (zero, context)})
        sampler = PairSampler([data], "pa", ["T8"], SIZE, still, context_shift_mm=6.0)
        a, px_per_mm = sampler._geometry(view, data.models["T8"], np.random.default_rng(0))
        before = crop_patch(bone, a, SIZE)
        _, after = sampler._shifted_context(data, a, crop_patch(zero, a, SIZE), before, px_per_mm,
                                            np.random.default_rng(4))
        offset = np.random.default_rng(4).uniform(-1.0, 1.0, 2) * 6.0 * px_per_mm
        if moves:
            np.testing.assert_allclose(_peak(after) - _peak(before), offset, atol=0.2)
            assert np.all(np.abs(offset) <= 6.0 * px_per_mm) and np.linalg.norm(offset) > 1.0
        else:
            np.testing.assert_allclose(after, before, atol=1e-6)
    with pytest.raises(ValueError, match="context"):
        PairSampler([VariantData(0, {"pa": view}, {"pa": zero}, {"pa": zero}, models)], "pa", ["T8"], SIZE,
                    context_shift_mm=6.0)


def test_spine_mask_takes_the_cortical_rim_outside_the_labels():
    from xdrr_ros.translation.dataset import spine_mask

    labels = np.zeros((11, 11, 11), np.uint8)
    labels[5, 5, 5], labels[1, 1, 1] = 36, 7                      # a vertebra voxel; another structure's
    mask = spine_mask(labels, [36])
    assert mask[5, 5, 5] and mask[3, 5, 5] and mask[5, 7, 5] and mask[4, 4, 5]   # 2 voxels across the slices
    assert mask[5, 5, 4] and mask[5, 5, 6] and not mask[5, 5, 3]                 # 1 along them
    assert not mask[2, 5, 5] and not mask[1, 1, 1]


def test_normalise_patch_conventions():
    rng = np.random.default_rng(1)
    img = rng.uniform(0.2, 0.8, (32, 32)).astype(np.float32)
    z = normalise_patch(img)
    assert abs(z.mean()) < 1e-5 and abs(z.std() - 1.0) < 1e-3
    np.testing.assert_allclose(normalise_patch(65535 * img), z, atol=1e-4)         # any scale / encoding
    np.testing.assert_allclose(normalise_patch(1.0 - img, bone_bright=False), z, atol=1e-4)
    assert not normalise_patch(np.full((8, 8), 3.0)).any()


def test_input_high_pass_removes_the_large_scale_background():
    """High-passed, small bone-like bumps on a broad soft-tissue layout (a ramp and a wide hump) look as the
    bumps alone do away from the border (correlation); without it the layout dominates."""
    yy, xx = np.mgrid[0:128, 0:128].astype(np.float32)
    rng = np.random.default_rng(4)
    bumps = sum(np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * 2.0 ** 2)) for cx, cy in rng.uniform(24, 104, (12, 2)))
    layout = 0.05 * xx + 20.0 * np.exp(-((xx - 40) ** 2 + (yy - 90) ** 2) / (2 * 150.0 ** 2))

    def inner_correlation(sigma):
        a, b = (normalise_patch(img, highpass_sigma_px=sigma)[24:-24, 24:-24].ravel()
                for img in (bumps, bumps + layout))
        return np.corrcoef(a, b)[0, 1]

    assert inner_correlation(6.0) > 0.99 and inner_correlation(0.0) < 0.5
