# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Real-CT loading: LPS affine, labels, complete levels."""
import numpy as np
import pytest

from xdrr_ros.phantom.ct import (RAS_TO_LPS, SOFT_TISSUE_CEILING_HU, find_complete_levels, load_ct, read_skeletal_ids,
                                 read_structures, remove_contrast)

EXPECTED = ("T1", "T2", "T3", "T4", "T5", "T6", "T7", "T8", "T9", "T10", "T11", "T12", "L1", "L2")


@pytest.fixture(scope="module")
def ct():
    return load_ct()


def test_complete_levels_and_ids(ct):
    assert ct.complete_levels == EXPECTED
    ids = read_structures()
    assert ids["T1"] == 43 and ids["L1"] == 31 and ids["L2"] == 30 and ids["C7"] == 44
    for cut in ("C7", "L3"):
        assert cut in ct.level_ids and cut not in ct.complete_levels


def test_l2_is_cut_behind_its_body_only(ct):
    """L2's label reaches slice 0 only with its posterior processes: the body (and so the inferior endplate)
    ends 15 mm above it, and the inferior endplate landmark lies > 15 mm above it (landmarks unaffected)."""
    from xdrr_ros.phantom.models import ct_vertebra_models

    model = ct_vertebra_models(["L2"])["L2"]
    lm = model.landmarks_world()
    pts = ct.label_points("L2")
    slice0_z = ct.voxel_to_world(np.zeros((1, 3)))[0, 2]
    on_slice0 = pts[np.isclose(pts[:, 2], slice0_z)]
    assert 300 < len(on_slice0) < 700
    assert on_slice0[:, 1].min() > lm[:2, 1].max()                 # all posterior of both pedicles (LPS +y)
    body = pts[pts[:, 1] < lm[:2, 1].min() - 5.0]                   # anterior of the pedicles
    assert body[:, 2].min() - slice0_z >= 12.5
    assert lm[3, 2] - slice0_z > 15.0


def test_affine_is_lps(ct):
    import nibabel as nib

    from xdrr_ros.phantom.ct import data_dir

    ras = nib.load(str(data_dir() / "cxr.nii.gz")).affine
    np.testing.assert_allclose(ct.affine, RAS_TO_LPS @ ras)
    np.testing.assert_allclose(ct.spacing, [0.703125, 0.703125, 2.5])
    # superior is +z; T1 above L2; the spine is posterior of the volume centre (y > ... ) in LPS
    assert ct.label_points("T1")[:, 2].mean() > ct.label_points("L2")[:, 2].mean()
    ijk = np.array([[10.0, 20.0, 30.0]])
    np.testing.assert_allclose(ct.world_to_voxel(ct.voxel_to_world(ijk)), ijk, atol=1e-9)


def test_hu_clamped_and_cached(ct):
    assert ct.hu.dtype == np.float32 and ct.hu.min() >= -1000.0 and ct.hu.max() > 1000
    assert load_ct() is ct
    assert not ct.hu.flags.writeable


def test_remove_contrast_known_answer():
    """Outside the skeleton (dilated one voxel) HU is capped; bone and its one-voxel rim keep their values."""
    hu = np.full((9, 9, 9), 300.0, np.float32)
    labels = np.zeros((9, 9, 9), np.uint8)
    labels[4, 4, 4] = 7
    out = remove_contrast(hu, labels, [7], ceiling=50.0)
    assert out[4, 4, 4] == 300.0 and out[3, 5, 3] == 300.0          # the bone voxel and its rim
    assert out[1, 4, 4] == 50.0 and out[4, 4, 7] == 50.0            # two voxels away: capped
    low = np.full_like(hu, -500.0)
    assert np.array_equal(remove_contrast(low, labels, [7]), low)   # below the ceiling: untouched
    assert hu[1, 4, 4] == 300.0                                     # input not modified


def test_loaded_ct_is_virtual_non_contrast(ct):
    """The bundled CT's enhanced aorta and heart (ids 52, 51: 370 / 310 HU in the file) are soft tissue
    once loaded (but for the voxels within one voxel of a bone); the vertebrae keep their bone values."""
    assert 52 not in read_skeletal_ids() and ct.level_ids["T8"] in read_skeletal_ids()
    for i in (52, 51):
        assert np.mean(ct.hu[ct.labels == i] > SOFT_TISSUE_CEILING_HU) < 0.01
    assert ct.hu[ct.mask("T8")].mean() > 200.0


def test_cut_detection_synthetic():
    lab = np.zeros((20, 20, 20), np.uint8)
    lab[5:10, 5:10, 0:6] = 1          # big cross-section on the first slice: cut
    lab[5:10, 5:10, 8:14] = 2         # inside: complete
    lab[8:10, 8:9, 14:20] = 2         # thin process grazing the last slice (< 25 %): still complete
    lab[0:3, 5:10, 8:12] = 3          # touches a side: cut
    assert find_complete_levels(lab, {"T1": 1, "T2": 2, "T3": 3}) == ("T2",)
