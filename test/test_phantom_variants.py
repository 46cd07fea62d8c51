# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Deformed patient variants: ground truth = applied transform o undeformed pose, exact rigid bone motion."""
import numpy as np
import pytest

from xdrr_ros.phantom.ct import load_ct
from xdrr_ros.phantom.models import ct_vertebra_models
from xdrr_ros.phantom.variants import deformity_angles, deformity_transforms, make_variant


@pytest.fixture(scope="module")
def variant():
    return make_variant(seed=2, cobb_deg=30.0, apex="T9", jitter_deg=1.0, jitter_mm=0.5)


def test_ground_truth_pose_is_transform_times_pose(variant):
    base = ct_vertebra_models()
    assert list(variant.models) == list(base)
    for lv, m in variant.models.items():
        t = variant.transforms[lv]
        np.testing.assert_allclose(m.pose, t @ base[lv].pose, atol=1e-12)
        r = t[:3, :3]
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(m.landmarks_world(), base[lv].landmarks_local @ m.pose[:3, :3].T
                                   + m.pose[:3, 3], atol=1e-9)
        np.testing.assert_array_equal(m.mesh.outer, base[lv].mesh.outer)


def test_cobb_angle_between_end_vertebrae():
    base = ct_vertebra_models()
    t = deformity_transforms(base, cobb_deg=40.0, apex="T8", half_span=4, apex_rotation_deg=0.0)

    def coronal_tilt(lv):
        z = t[lv][:3, :3] @ base[lv].pose[:3, 2]
        z0 = base[lv].pose[:3, 2]
        return np.degrees(np.arctan2(z[0], z[2]) - np.arctan2(z0[0], z0[2]))
    cobb = coronal_tilt("T4") - coronal_tilt("T12")
    assert abs(abs(cobb) - 40.0) < 2.0
    phi, alpha = deformity_angles(list(base), 40.0, "T8", 4, 16.0)
    assert phi["T4"] == pytest.approx(20.0) and phi["T12"] == pytest.approx(-20.0) and phi["T8"] == 0
    assert alpha["T8"] == pytest.approx(-16.0) and alpha["T4"] == pytest.approx(0.0, abs=1e-12)
    # convex to the patient's right: the apex moves to -x relative to the end vertebrae
    c = {lv: t[lv][:3, :3] @ base[lv].pose[:3, 3] + t[lv][:3, 3] - base[lv].pose[:3, 3] for lv in base}
    assert c["T8"][0] < c["T4"][0] - 10 and c["T8"][0] < c["T12"][0] - 10
    # zero deformity, zero jitter: identity
    t0 = deformity_transforms(base)
    for lv in base:
        np.testing.assert_allclose(t0[lv], np.eye(4), atol=1e-12)


def test_bone_voxels_move_rigidly(variant):
    ct = load_ct()
    rng = np.random.default_rng(0)
    for lv in ("T9", "L1"):
        lid = ct.level_ids[lv]
        t = variant.transforms[lv]
        idx = np.argwhere(ct.labels == lid)
        pick = idx[rng.choice(len(idx), 200, replace=False)]
        # keep voxels whose 3x3x3 neighbourhood is all bone of this level (interpolation stays inside)
        inner = [p for p in pick if np.all(ct.labels[p[0] - 1:p[0] + 2, p[1] - 1:p[1] + 2, p[2] - 1:p[2] + 2]
                                           == lid)]
        assert len(inner) > 20
        src = np.array(inner, float)
        dst = ct.world_to_voxel(ct.voxel_to_world(src) @ t[:3, :3].T + t[:3, 3])
        near = np.round(dst).astype(int)
        # the label moved with the bone
        assert (variant.labels[near[:, 0], near[:, 1], near[:, 2]] == lid).mean() > 0.95
        # HU at the moved position equals the original HU interpolated at its pre-image
        from scipy.ndimage import map_coordinates

        back = ct.world_to_voxel((ct.voxel_to_world(near) - t[:3, 3]) @ t[:3, :3])
        expect = map_coordinates(np.asarray(ct.hu), back.T, order=1)
        got = variant.hu[near[:, 0], near[:, 1], near[:, 2]]
        np.testing.assert_allclose(got, expect, atol=0.5)


def test_same_seed_same_variant_ground_truth():
    a = make_variant(seed=7, cobb_deg=25.0, warp=False)
    b = make_variant(seed=7, cobb_deg=25.0, warp=False)
    c = make_variant(seed=8, cobb_deg=25.0, warp=False)
    for lv in a.models:
        np.testing.assert_array_equal(a.models[lv].pose, b.models[lv].pose)
    for n in a.views:
        np.testing.assert_array_equal(a.views[n].p, b.views[n].p)
    assert not np.allclose(a.models["T8"].pose, c.models["T8"].pose)


def test_silhouettes_match_warped_labels(variant):
    """Ground-truth mesh silhouettes cover the projected footprint of the moved vertebra labels."""
    from scipy import ndimage

    from xdrr_ros.phantom.geometry import biplanar_views, CArmGeometry
    from xdrr_ros.phantom.simulate_cli import silhouette_mask

    ct = load_ct()
    views = biplanar_views(geometry=CArmGeometry().scaled(256))
    for name, view in views.items():
        for lv in ("T4", "T9", "L1"):
            m = variant.models[lv]
            uv = np.round(view.project(ct.voxel_to_world(np.argwhere(variant.labels == ct.level_ids[lv]))))
            uv = uv.astype(int)
            fp = np.zeros((256, 256), bool)
            fp[uv[:, 1], uv[:, 0]] = True
            fp = ndimage.binary_closing(fp, iterations=2)
            sil = silhouette_mask(view, m.mesh_world().outer, m.mesh.faces) > 0
            assert (fp & sil).sum() / (fp | sil).sum() > 0.8, (name, lv)


def test_shape_varied_volume_matches_the_varied_ground_truth():
    """With anatomical shape variation the warped labels follow the varied mesh, not the CT's own shape."""
    from scipy import ndimage
    from scipy.spatial import cKDTree

    from xdrr_ros.anatomy.vertebra import VertebraModel

    ct = load_ct()
    v = make_variant(seed=3, cobb_deg=20.0, levels=["T7", "T8", "T9"], shape_variation=1.5)
    base = ct_vertebra_models(["T8"])["T8"]
    lab = v.labels == ct.level_ids["T8"]
    boundary = cKDTree(ct.voxel_to_world(np.argwhere(lab & ~ndimage.binary_erosion(lab))))
    varied = boundary.query(v.models["T8"].mesh_world().outer)[0]
    rigid = VertebraModel("T8", base.mesh, base.landmarks_local, v.transforms["T8"] @ base.pose)
    unvaried = boundary.query(rigid.mesh_world().outer)[0]
    assert np.median(varied) < 1.1 and np.median(varied) < 0.8 * np.median(unvaried)
    assert np.abs(v.models["T8"].landmarks_world() - rigid.landmarks_world()).max() > 0.5


def test_patient_motion_is_one_global_motion_plus_bounded_relative_ones():
    """``patient_motion`` without relative motion moves every vertebra by one rigid transform within the stated
    bounds; with it, each vertebra's motion differs from that by at most its own bounds."""
    from xdrr_ros.geometry.pose import invert_rigid, matrix_to_euler
    from xdrr_ros.phantom.variants import patient_motion

    base = ct_vertebra_models()
    transforms = deformity_transforms(base, 30.0, "T8", 4, None, 1.0, 0.5, np.random.default_rng(3))
    rigid = patient_motion(base, transforms, 3, 1, relative_mm=0.0, relative_deg=0.0)
    motions = [rigid[lv] @ invert_rigid(transforms[lv]) for lv in base]
    for g in motions[1:]:
        np.testing.assert_allclose(g, motions[0], atol=1e-9)
    assert np.all(np.abs(matrix_to_euler(motions[0][:3, :3])) <= 1.5 + 1e-9)
    centre = np.mean([(transforms[lv] @ base[lv].pose)[:3, 3] for lv in base], axis=0)
    assert np.all(np.abs(motions[0][:3, :3] @ centre + motions[0][:3, 3] - centre) <= 2.0 + 1e-9)
    assert np.abs(matrix_to_euler(motions[0][:3, :3])).max() > 0.1    # it does move
    moved = patient_motion(base, transforms, 3, 1)
    for lv, g in zip(base, motions):
        relative = invert_rigid(g) @ moved[lv] @ invert_rigid(transforms[lv])   # about the vertebra's centre
        c = (transforms[lv] @ base[lv].pose)[:3, 3]
        assert np.all(np.abs(matrix_to_euler(relative[:3, :3])) <= 1.0 + 1e-9)
        assert np.all(np.abs(relative[:3, :3] @ c + relative[:3, 3] - c) <= 1.0 + 1e-9)
    other = patient_motion(base, transforms, 3, 2)
    assert not np.allclose(other["T8"], moved["T8"])


def test_moved_variant_keeps_the_anatomy_and_the_c_arm():
    """``make_variant(..., motion_seed=k)``: the same patient (varied shapes, C-arm) after the motion."""
    from xdrr_ros.phantom.variants import patient_motion

    a = make_variant(seed=7, cobb_deg=25.0, warp=False, shape_variation=1.0)
    b = make_variant(seed=7, cobb_deg=25.0, warp=False, shape_variation=1.0, motion_seed=1)
    base = ct_vertebra_models()
    expected = patient_motion(base, a.transforms, 7, 1)
    for lv in a.models:
        np.testing.assert_array_equal(b.models[lv].mesh.outer, a.models[lv].mesh.outer)
        np.testing.assert_array_equal(b.models[lv].landmarks_local, a.models[lv].landmarks_local)
        np.testing.assert_allclose(b.transforms[lv], expected[lv], atol=1e-12)
        shift = np.linalg.norm(b.models[lv].landmarks_world() - a.models[lv].landmarks_world(), axis=1)
        assert 0.1 < shift.max() < 8.0
    for n in a.views:
        np.testing.assert_array_equal(a.views[n].p, b.views[n].p)
    assert b.params["motion_seed"] == 1
