# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Known-answer tests of xdrr_ros.nodes.conversions (core mm/deg <-> messages m/quaternions)."""
from __future__ import annotations

import array
import math

import numpy as np
import pytest
from conftest import KNOWN_VERTEBRAE, LANDMARKS_LOCAL_MM, rz_pose_mm
from geometry_msgs.msg import Pose
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import CameraInfo, Image

from xdrr_ros.anatomy.vertebra import TwoLayerMesh, VertebraModel
from xdrr_ros.geometry.projection import ProjectionModel
from xdrr_ros.nodes import conversions as cv
from xdrr_ros.nodes.conversions import ImageConversionError, MessageConversionError

S45 = math.sqrt(0.5)


def _xyz(p):
    return [p.x, p.y, p.z]


def _q(pose):
    return [pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w]


# --- headers ----------------------------------------------------------------------------------------------
def test_header_stamps():
    h = cv.make_header("xray_world", 12.25)
    assert (h.frame_id, h.stamp.sec, h.stamp.nanosec) == ("xray_world", 12, 250_000_000)
    assert cv.stamp_to_seconds(h.stamp) == 12.25
    assert cv.make_header().stamp.sec == 0 and cv.make_header().frame_id == "xray_world"
    with pytest.raises(MessageConversionError):
        cv.make_header("x", -1.0)


# --- poses ------------------------------------------------------------------------------------------------
def test_pose_mm_to_msg_known_answer():
    msg, scale = cv.pose_to_msg(rz_pose_mm([10.0, 20.0, 30.0], 90.0))
    assert _xyz(msg.position) == pytest.approx([0.01, 0.02, 0.03], abs=1e-15)
    assert _q(msg) == pytest.approx([0.0, 0.0, S45, S45], abs=1e-12)
    assert scale == pytest.approx(1.0)


def test_pose_with_scale_round_trip():
    t = rz_pose_mm([-5.0, 7.5, 400.0], 30.0, scale=1.2)
    msg, scale = cv.pose_to_msg(t)
    assert scale == pytest.approx(1.2, abs=1e-12)
    assert _xyz(msg.position) == pytest.approx([-0.005, 0.0075, 0.4], abs=1e-15)
    assert _q(msg) == pytest.approx([0.0, 0.0, math.sin(math.radians(15)), math.cos(math.radians(15))])
    np.testing.assert_allclose(cv.msg_to_pose(msg, scale), t, atol=1e-12)


def test_msg_to_pose_known_answer():
    p = Pose()
    p.position.x, p.position.y, p.position.z = 0.1, -0.2, 0.3
    p.orientation.z, p.orientation.w = 1.0, 1.0  # not normalised: 90 deg about z
    t = cv.msg_to_pose(p)
    np.testing.assert_allclose(t[:3, 3], [100.0, -200.0, 300.0], atol=1e-12)
    np.testing.assert_allclose(t[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)


@pytest.mark.parametrize("bad", [np.diag([1.0, 1.0, -1.0, 1.0]), np.diag([1.0, 2.0, 1.0, 1.0]),
                                 np.full((4, 4), np.nan), np.eye(3)])
def test_pose_rejects_non_similarity(bad):
    with pytest.raises(MessageConversionError):
        cv.pose_to_msg(bad)


def test_msg_to_pose_rejects_bad_input():
    p = Pose()
    p.orientation.w = 0.0
    with pytest.raises(MessageConversionError, match="zero quaternion"):
        cv.msg_to_pose(p)
    p.orientation.w = 1.0
    with pytest.raises(MessageConversionError, match="scale"):
        cv.msg_to_pose(p, 0.0)
    p.position.x = math.nan
    with pytest.raises(MessageConversionError, match="non-finite"):
        cv.msg_to_pose(p)


# --- calibration ------------------------------------------------------------------------------------------
K = np.array([[1000.0, 0.0, 128.0], [0.0, 1000.0, 96.0], [0.0, 0.0, 1.0]])


def test_camera_info_p_in_metres_known_answer():
    view = ProjectionModel.from_krt(K, np.eye(3), [0.0, 0.0, 1000.0], 256, 192)
    msg = cv.projection_to_camera_info(view, cv.make_header("xray_world"))
    assert (msg.width, msg.height, msg.header.frame_id) == (256, 192, "xray_world")
    # P acting on metres = P_mm @ diag(1000, 1000, 1000, 1)
    np.testing.assert_allclose(np.reshape(msg.p, (3, 4)), [[1e6, 0.0, 128e3, 128e3],
                                                           [0.0, 1e6, 96e3, 96e3],
                                                           [0.0, 0.0, 1e3, 1e3]], rtol=1e-12)
    np.testing.assert_allclose(np.reshape(msg.k, (3, 3)), K, atol=1e-9)
    np.testing.assert_allclose(np.reshape(msg.r, (3, 3)), np.eye(3), atol=1e-12)
    assert msg.distortion_model == "plumb_bob" and list(msg.d) == [0.0] * 5
    # the same world point in metres (through the message) and mm (through the core): pixel (138, 101)
    uvw = np.reshape(msg.p, (3, 4)) @ [0.01, 0.005, 0.0, 1.0]
    assert uvw[:2] / uvw[2] == pytest.approx([138.0, 101.0])
    assert view.project([10.0, 5.0, 0.0]) == pytest.approx([138.0, 101.0])


def test_camera_info_round_trip_rotated_view():
    c, s = math.cos(0.4), math.sin(0.4)
    r = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    view = ProjectionModel.from_krt(K, r, [5.0, -3.0, 900.0], 256, 192)
    msg = deserialize_message(serialize_message(cv.projection_to_camera_info(view)), CameraInfo)
    back = cv.camera_info_to_projection(msg)
    np.testing.assert_allclose(back.p, view.p, rtol=1e-12, atol=1e-9)
    assert (back.width, back.height) == (256, 192)
    np.testing.assert_allclose(np.reshape(msg.r, (3, 3)), r, atol=1e-12)
    np.testing.assert_allclose(np.reshape(msg.k, (3, 3)), K, atol=1e-9)


def test_camera_info_rejects_uncalibrated():
    with pytest.raises(MessageConversionError, match="not calibrated"):
        cv.camera_info_to_projection(CameraInfo(width=10, height=10))
    view = ProjectionModel.from_krt(K, np.eye(3), [0.0, 0.0, 1000.0], 256, 192)
    msg = cv.projection_to_camera_info(view)
    msg.width = 0
    with pytest.raises(MessageConversionError, match="size"):
        cv.camera_info_to_projection(msg)


# --- images -----------------------------------------------------------------------------------------------
def test_image_32fc1_round_trip():
    a = np.arange(20, dtype=np.float32).reshape(4, 5) * 0.5
    msg = cv.array_to_image_msg(a, cv.make_header("pa"))
    assert (msg.encoding, msg.height, msg.width, msg.step, len(msg.data), msg.is_bigendian) == \
        ("32FC1", 4, 5, 20, 80, 0)
    back = cv.image_msg_to_array(deserialize_message(serialize_message(msg), Image), "32FC1")
    assert back.dtype == np.float32 and back.shape == (4, 5)
    np.testing.assert_array_equal(back, a)
    back[0, 0] = 7.0  # a fresh, writeable array


def test_image_32fc3_round_trip_and_layout():
    a = np.random.default_rng(3).normal(size=(6, 7, 3)).astype(np.float32)
    msg = cv.array_to_image_msg(a)
    assert (msg.encoding, msg.step) == ("32FC3", 7 * 3 * 4)
    # interleaved channels, row-major: pixel (v=1, u=2), channel 2 sits at byte offset (1*7 + 2)*12 + 8
    off = (1 * 7 + 2) * 12 + 8
    assert np.frombuffer(bytes(msg.data[off:off + 4]), "<f4")[0] == a[1, 2, 2]
    np.testing.assert_array_equal(cv.image_msg_to_array(msg, "32FC3"), a)


def test_image_float64_input_is_cast():
    msg = cv.array_to_image_msg(np.full((2, 2), 1.5))
    assert msg.encoding == "32FC1"
    assert cv.image_msg_to_array(msg).tolist() == [[1.5, 1.5], [1.5, 1.5]]


def test_image_rejects_wrong_encoding():
    msg = cv.array_to_image_msg(np.zeros((4, 5), np.float32))
    with pytest.raises(ImageConversionError, match="expected 32FC3"):
        cv.image_msg_to_array(msg, "32FC3")
    msg.encoding = "bgr8"
    with pytest.raises(ImageConversionError, match="unsupported"):
        cv.image_msg_to_array(msg)
    with pytest.raises(ImageConversionError, match="channel"):
        cv.array_to_image_msg(np.zeros((4, 5, 3)), encoding="32FC1")


def test_image_rejects_size_mismatch():
    msg = cv.array_to_image_msg(np.zeros((4, 5), np.float32))
    msg.data = msg.data[:-4]
    with pytest.raises(ImageConversionError, match="expected step x height"):
        cv.image_msg_to_array(msg)
    msg = cv.array_to_image_msg(np.zeros((4, 5), np.float32))
    msg.step = 16
    with pytest.raises(ImageConversionError, match="shorter than a row"):
        cv.image_msg_to_array(msg)
    msg.width = 0
    with pytest.raises(ImageConversionError, match="empty"):
        cv.image_msg_to_array(msg)
    with pytest.raises(ImageConversionError):
        cv.array_to_image_msg(np.zeros((0, 5)))


def test_image_rejects_nan():
    a = np.ones((3, 3), np.float32)
    a[1, 1] = np.nan
    with pytest.raises(ImageConversionError, match="non-finite"):
        cv.array_to_image_msg(a)
    msg = cv.array_to_image_msg(a, allow_non_finite=True)
    with pytest.raises(ImageConversionError, match="1 non-finite"):
        cv.image_msg_to_array(msg)
    assert np.isnan(cv.image_msg_to_array(msg, allow_non_finite=True)[1, 1])


def test_image_row_padding_and_big_endian():
    a = np.arange(6, dtype=np.float32).reshape(2, 3)
    rows = [np.concatenate([a[i].astype(">f4").view(np.uint8), np.zeros(4, np.uint8)]) for i in range(2)]
    msg = Image(height=2, width=3, encoding="32FC1", is_bigendian=1, step=16)
    msg.data = array.array("B", np.concatenate(rows).tobytes())
    np.testing.assert_array_equal(cv.image_msg_to_array(msg), a)


def test_image_mono16():
    a = np.array([[0, 1000], [65535, 7]], np.uint16)
    msg = cv.array_to_image_msg(a, encoding="mono16")
    assert msg.step == 4
    np.testing.assert_array_equal(cv.image_msg_to_array(msg, ("mono16", "16UC1")), a.astype(np.float32))
    assert cv.image_msg_to_array(msg, dtype=None).dtype == np.uint16
    with pytest.raises(ImageConversionError, match="integers"):
        cv.array_to_image_msg(np.array([[70000]]), encoding="mono16")


# --- meshes and vertebrae ---------------------------------------------------------------------------------
def _mesh():
    v = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 10.0]])
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], np.int32)
    return TwoLayerMesh(outer=v, inner=v * 0.9, faces=f, thickness=np.full(4, 1.0))


def test_mesh_metres_round_trip():
    m = _mesh()
    msg = cv.mesh_to_msg(m.outer, m.faces)
    assert _xyz(msg.vertices[1]) == [0.01, 0.0, 0.0]
    assert list(msg.triangles[3].vertex_indices) == [1, 2, 3]
    v, f = cv.msg_to_mesh(msg)
    np.testing.assert_allclose(v, m.outer)
    np.testing.assert_array_equal(f, m.faces)
    with pytest.raises(MessageConversionError):
        cv.mesh_to_msg(m.outer, [[0, 1, 4]])


def test_vertebra_to_msg_known_answer():
    model = VertebraModel("T9", _mesh(), LANDMARKS_LOCAL_MM, KNOWN_VERTEBRAE["T9"]["pose"], np.array([0.5, -0.25]))
    msg = cv.vertebra_to_msg(model, cv.make_header("xray_world", 3.0), include_mesh=True)
    assert msg.label == "T9" and msg.header.frame_id == "xray_world" and msg.header.stamp.sec == 3
    assert _xyz(msg.pose.position) == pytest.approx([0.010, -0.020, 0.300], abs=1e-15)
    assert _q(msg.pose) == pytest.approx([0.0, 0.0, S45, S45], abs=1e-12)
    assert msg.scale == pytest.approx(1.1)
    assert list(msg.shape_coefficients) == [0.5, -0.25]
    # left pedicle (-20, 12, 0) local -> 1.1 * Rz(90) -> (-13.2, -22, 0) + t = (-3.2, -42, 300) mm
    assert _xyz(msg.landmarks[0]) == pytest.approx([-0.0032, -0.042, 0.300], abs=1e-12)
    assert _xyz(msg.landmarks[2]) == pytest.approx([0.010, -0.020, 0.311], abs=1e-12)  # superior endplate
    assert msg.has_mesh and _xyz(msg.mesh.vertices[3]) == [0.0, 0.0, 0.01]  # local frame, metres

    back = cv.msg_to_vertebra(deserialize_message(serialize_message(msg), type(msg)))
    np.testing.assert_allclose(back.pose, model.pose, atol=1e-12)
    np.testing.assert_allclose(back.landmarks_local, LANDMARKS_LOCAL_MM, atol=1e-9)
    np.testing.assert_allclose(back.mesh.outer, model.mesh.outer, atol=1e-12)
    np.testing.assert_allclose(back.shape_coefficients, [0.5, -0.25])


def test_vertebra_without_mesh_and_bad_label():
    model = VertebraModel("L1", None, LANDMARKS_LOCAL_MM)
    msg = cv.vertebra_to_msg(model)
    assert not msg.has_mesh and len(msg.mesh.vertices) == 0 and msg.scale == 1.0
    assert cv.msg_to_vertebra(msg).mesh is None
    with pytest.raises(MessageConversionError, match="no mesh"):
        cv.vertebra_to_msg(model, include_mesh=True)
    with pytest.raises(MessageConversionError, match="unknown vertebra label"):
        cv.vertebra_to_msg(VertebraModel("T13", None, LANDMARKS_LOCAL_MM))


def test_records_and_file_to_array(vertebra_json):
    from xdrr_ros.anatomy.vertebra_io import load_vertebrae, vertebra_record

    msg = cv.vertebra_file_to_msg(vertebra_json, frame_id="xray_world", stamp=2.5)
    assert [v.label for v in msg.vertebrae] == ["T8", "T9"]  # cranial -> caudal
    assert msg.header.frame_id == "xray_world" and msg.vertebrae[1].header.frame_id == "xray_world"
    assert msg.vertebrae[1].header.stamp.nanosec == 500_000_000
    t8, t9 = msg.vertebrae
    assert _xyz(t8.pose.position) == pytest.approx([0.012, -0.018, 0.330], abs=1e-15)
    assert _q(t8.pose) == pytest.approx([0.0, 0.0, 0.0, 1.0])
    assert _xyz(t8.landmarks[1]) == pytest.approx([-0.008, -0.030, 0.330], abs=1e-12)  # right pedicle
    assert t9.scale == pytest.approx(1.1) and list(t9.shape_coefficients) == [0.5, -0.25]

    # records given caudal first, as a list, sort the same way; and back to records
    recs = [vertebra_record(k, v["pose"], LANDMARKS_LOCAL_MM, v["coeffs"]) for k, v in KNOWN_VERTEBRAE.items()]
    assert [v.label for v in cv.vertebra_records_to_msg(recs).vertebrae] == ["T8", "T9"]
    back = cv.array_msg_to_vertebra_records(msg)
    _, loaded, _ = load_vertebrae(vertebra_json)
    for r in back:
        np.testing.assert_allclose(r["pose_mm"], loaded[r["label"]]["pose_mm"], atol=1e-12)
        np.testing.assert_allclose(r["landmarks_m"], loaded[r["label"]]["landmarks_m"], atol=1e-12)


def test_file_errors(tmp_path, vertebra_json):
    with pytest.raises(MessageConversionError, match="expected 'other_world'"):
        cv.vertebra_file_to_msg(vertebra_json, frame_id="other_world")
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema": "something else"}')
    with pytest.raises(MessageConversionError, match="invalid vertebra file"):
        cv.vertebra_file_to_msg(bad)
    bad.write_text("{not json")
    with pytest.raises(MessageConversionError):
        cv.vertebra_file_to_msg(bad)
    with pytest.raises(FileNotFoundError):
        cv.vertebra_file_to_msg(tmp_path / "missing.json")
    with pytest.raises(MessageConversionError, match="lacks pose_mm"):
        cv.vertebra_records_to_msg([{"label": "T1", "landmarks_local_mm": LANDMARKS_LOCAL_MM}])
    with pytest.raises(MessageConversionError, match="duplicate"):
        record = {"label": "T1", "pose_mm": np.eye(4), "landmarks_local_mm": LANDMARKS_LOCAL_MM}
        cv.vertebra_records_to_msg([record, record])


def test_vertebrae_array_round_trip():
    models = [VertebraModel(k, None, LANDMARKS_LOCAL_MM, v["pose"], np.asarray(v["coeffs"]))
              for k, v in KNOWN_VERTEBRAE.items()]
    msg = cv.vertebrae_to_array_msg(models, cv.make_header("xray_world"))
    back = cv.array_msg_to_vertebrae(deserialize_message(serialize_message(msg), type(msg)))
    assert [m.label for m in back] == ["T8", "T9"]
    np.testing.assert_allclose(back[1].pose, KNOWN_VERTEBRAE["T9"]["pose"], atol=1e-12)


# --- DRR patches ------------------------------------------------------------------------------------------
def test_drr_patch_round_trip():
    view = ProjectionModel.from_krt(K, np.eye(3), [0.0, 0.0, 1000.0], 256, 192)
    a = np.array([[0.5, 0.0, -40.0], [0.0, 0.5, -20.0], [0.0, 0.0, 1.0]])  # crop at (80, 40), half size
    img = np.random.default_rng(1).random((3, 32, 48)).astype(np.float32)  # channels first, as in the core
    msg = cv.drr_patch_to_msg("T8", "pa", img, a, view, cv.make_header("pa_image", 4.0),
                              uncertainty=np.full((32, 48), 0.1, np.float32))
    assert msg.image.encoding == "32FC3" and msg.uncertainty.encoding == "32FC1"
    assert list(msg.patch_transform) == a.reshape(9).tolist()
    data = cv.msg_to_drr_patch(deserialize_message(serialize_message(msg), type(msg)))
    assert (data.label, data.view_name, data.header.stamp.sec) == ("T8", "pa", 4)
    np.testing.assert_array_equal(data.image, img)
    np.testing.assert_allclose(data.view.p, view.p, rtol=1e-12)
    # a world point seen in the full image at (138, 101) lies in the patch at (0.5*138 - 40, 0.5*101 - 20)
    assert data.patch_view().project([10.0, 5.0, 0.0]) == pytest.approx([29.0, 30.5])
    assert (data.patch_view().width, data.patch_view().height) == (48, 32)
    assert data.uncertainty.shape == (32, 48)
    # the message holds (H, W, 3): channel c of the core image is component c of each pixel
    np.testing.assert_array_equal(cv.image_msg_to_array(msg.image, "32FC3")[..., 1], img[1])
    msg3 = cv.drr_patch_to_msg("T8", "pa", img, a, view, uncertainty=2 * img)
    assert msg3.uncertainty.encoding == "32FC3"
    np.testing.assert_array_equal(cv.msg_to_drr_patch(msg3).uncertainty, 2 * img)


def test_drr_patch_without_uncertainty_and_errors():
    view = ProjectionModel.from_krt(K, np.eye(3), [0.0, 0.0, 1000.0], 256, 192)
    msg = cv.drr_patch_to_msg("L2", "lat", np.zeros((3, 8, 8)), np.eye(3), view)
    assert cv.is_empty_image(msg.uncertainty) and cv.msg_to_drr_patch(msg).uncertainty is None
    with pytest.raises(MessageConversionError, match=r"\(3, H, W\)"):
        cv.drr_patch_to_msg("L2", "lat", np.zeros((8, 8)), np.eye(3), view)
    with pytest.raises(MessageConversionError, match="invertible"):
        cv.drr_patch_to_msg("L2", "lat", np.zeros((3, 8, 8)), np.zeros((3, 3)), view)
    msg.image = cv.array_to_image_msg(np.zeros((8, 8), np.float32))
    with pytest.raises(ImageConversionError, match="expected 32FC3"):
        cv.msg_to_drr_patch(msg)


def test_drr_patch_carries_its_xray_patch():
    """The optional X-ray patch: absent -> empty field and None; present -> 32FC1 round trip; another size than
    the image's is refused both ways."""
    view = ProjectionModel.from_krt(K, np.eye(3), [0.0, 0.0, 1000.0], 256, 192)
    img = np.zeros((3, 8, 12), np.float32)
    assert cv.msg_to_drr_patch(cv.drr_patch_to_msg("T8", "pa", img, np.eye(3), view)).xray_patch is None
    xray = np.random.default_rng(2).normal(size=(8, 12)).astype(np.float32)
    msg = cv.drr_patch_to_msg("T8", "pa", img, np.eye(3), view, xray_patch=xray)
    assert msg.xray_patch.encoding == "32FC1" and (msg.xray_patch.width, msg.xray_patch.height) == (12, 8)
    back = cv.msg_to_drr_patch(deserialize_message(serialize_message(msg), type(msg)))
    np.testing.assert_array_equal(back.xray_patch, xray)
    with pytest.raises(MessageConversionError, match="X-ray patch shape"):
        cv.drr_patch_to_msg("T8", "pa", img, np.eye(3), view, xray_patch=xray[:4])
    msg.xray_patch = cv.array_to_image_msg(xray[:4], encoding="32FC1")
    with pytest.raises(ImageConversionError, match="X-ray patch is 12x4"):
        cv.msg_to_drr_patch(msg)


def test_marker_meshes_decimate_once_per_level_mesh_and_face_count():
    """``MarkerMeshes``: the decimated mesh is made once and reused while the level's mesh and the face count
    stay; a new mesh or another face count makes it anew (about that many faces)."""
    from xdrr_ros.evaluation.synthetic import synthetic_vertebra
    from xdrr_ros.nodes.result_conversions import MarkerMeshes

    mesh = synthetic_vertebra().mesh
    cache = MarkerMeshes()
    small = cache.get("T8", mesh, 200)
    assert cache.get("T8", mesh, 200) is small
    assert len(small.faces) <= 1.1 * 200 < len(mesh.faces)
    other = TwoLayerMesh(mesh.outer + 1.0, mesh.inner + 1.0, mesh.faces)
    moved = cache.get("T8", other, 200)

    def centre(m):
        return (m.outer.min(0) + m.outer.max(0)) / 2

    assert moved is not small and np.allclose(centre(moved), centre(small) + 1.0, atol=0.5)   # of the new mesh
    assert cache.get("T8", other, 100) is not moved and cache.get("L1", other, 100) is not moved


def test_marker_meshes_follow_a_fitted_shape_without_decimating_again():
    """With the level's shape model, the marker of a fitted shape lies on that shape's mesh (the mean shape's
    marker is off it by the shape's effect), and other coefficients reuse the same decimation."""
    from scipy.spatial import cKDTree

    from xdrr_ros.anatomy.shape_model import build_shape_model
    from xdrr_ros.evaluation.synthetic import synthetic_vertebra
    from xdrr_ros.nodes.result_conversions import MarkerMeshes

    m = synthetic_vertebra()
    sm = build_shape_model("T8", m.mesh, m.landmarks_local, n_samples=200, seed=0).truncated(3)
    u = np.array([2.0, -1.5, 1.0])
    cache = MarkerMeshes()
    mean, shaped = cache.get("T8", m.mesh, 300, sm), cache.get("T8", m.mesh, 300, sm, u)
    on_shape = cKDTree(sm.outer(u))
    assert on_shape.query(shaped.outer)[0].mean() < 0.3 * on_shape.query(mean.outer)[0].mean()
    assert shaped.faces is mean.faces and cache.get("T8", m.mesh, 300, sm, u / 2).faces is mean.faces
    assert cache.get("T8", m.mesh, 300, sm, np.zeros(3)) is mean
