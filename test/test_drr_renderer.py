# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""Known answers of the EGL two-layer mesh DRR renderer (paper Eq. 2) and its float64 reference."""
import numpy as np
import pytest

from xdrr_ros.anatomy.vertebra import TwoLayerMesh
from xdrr_ros.drr import cpu_raster
from xdrr_ros.drr.reference import ReferenceDRRRenderer
from xdrr_ros.drr.renderer import GeometryBehindSourceError, MeshDRRRenderer
from xdrr_ros.drr.synthetic import ap_lat_views, blob_mesh, sphere_mesh
from xdrr_ros.geometry.pose import pose_vector_to_matrix


BACKENDS = ["gl", "cpu"]


@pytest.fixture(scope="module")
def blob():
    return blob_mesh(subdivisions=3, seed=3)


@pytest.fixture(scope="module", params=BACKENDS)
def backend(request):
    if request.param == "cpu" and not cpu_raster.available():
        pytest.skip("no C compiler for the cpu rasteriser")
    return request.param


@pytest.fixture(scope="module")
def renderer(blob, backend):
    r = MeshDRRRenderer(ap_lat_views(64), backend=backend)
    r.add_object("blob", blob)
    return r


def _poses(seed, n, t_sd=4.0, r_sd=40.0):
    rng = np.random.default_rng(seed)
    return pose_vector_to_matrix(np.c_[rng.normal(0, t_sd, (n, 3)), rng.normal(0, r_sd, (n, 3))])


def test_sphere_centre_is_cortex_plus_tenth_of_cancellous(backend):
    mesh = sphere_mesh(radius=20.0, cortex=1.0, subdivisions=5)
    r = MeshDRRRenderer(ap_lat_views(65), backend=backend)  # odd size: the principal ray hits the centre pixel (32, 32)
    r.add_object("s", mesh)
    img = r.render("s", np.eye(4)[None])
    # Faceting: the inscribed facets lie between c*R and R from the centre, c = min plane distance / R, so
    # the centre ray's chord of each layer is in [2cR, 2R]: 2 r_o - 1.8 r_i is within the bounds below.
    v = mesh.outer / 20.0
    f = mesh.faces
    nrm = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    c = np.min(np.abs(np.einsum("ij,ij->i", nrm / np.linalg.norm(nrm, axis=1, keepdims=True), v[f[:, 0]])))
    lo, hi = 40.0 * c - 1.8 * 19.0, 40.0 - 1.8 * 19.0 * c
    assert 1 - c < 5e-4                                    # subdivision 5: facets within 0.3 per mille
    for view in range(2):
        assert lo - 1e-4 <= img[0, view, 32, 32] <= hi + 1e-4, (img[0, view, 32, 32], lo, hi)
        assert abs(img[0, view, 32, 32] - 5.8) < 40.0 * (1 - c) + 1e-4
    assert img[0, :, 0, 0].tolist() == [0.0, 0.0]           # corners miss the sphere


def test_image_orientation_v_down(backend):
    """A sphere placed superior (+z, LPS) appears in the upper rows (small v) of the AP view."""
    r = MeshDRRRenderer(ap_lat_views(64), backend=backend)
    r.add_object("s", sphere_mesh(5.0, 1.0, 3))
    pose = np.eye(4)
    pose[:3, 3] = [10.0, 0.0, 20.0]
    img = r.render("s", pose[None])[0, 0]
    vv, uu = np.nonzero(img)
    expect = r.views[0].project(pose[:3, 3])
    assert abs(uu.mean() - expect[0]) < 0.5 and abs(vv.mean() - expect[1]) < 0.5
    assert vv.mean() < 31.5


def test_matches_float64_reference_on_nonconvex_mesh(renderer, blob):
    poses = _poses(7, 3)
    ours = renderer.render("blob", poses)
    ref = ReferenceDRRRenderer(renderer.views)
    ref.add_object("blob", blob)
    exact = ref.render("blob", poses)
    err = np.abs(ours - exact)
    peak = exact.max()
    assert peak > 5.0
    assert np.percentile(err, 99.9) < 1e-3 * peak
    assert np.mean(err > 1e-2 * peak) < 1e-4


def test_batched_equals_single(renderer):
    poses = _poses(11, 5)
    batch = renderer.render("blob", poses)
    single = np.concatenate([renderer.render("blob", p[None]) for p in poses])
    assert batch.shape == (5, 2, 64, 64) and batch.dtype == np.float32
    np.testing.assert_allclose(batch, single, rtol=0, atol=1e-6)


def test_chunked_batch_equals_single(blob, backend):
    r = MeshDRRRenderer(ap_lat_views(32), max_layers=4, backend=backend)       # GL: 2 poses per chunk
    r.add_object("blob", blob)
    poses = _poses(12, 5)
    single = np.concatenate([r.render("blob", p[None]) for p in poses])
    np.testing.assert_allclose(r.render("blob", poses), single, rtol=0, atol=1e-6)


def test_render_objects_sum_equals_sum_of_channels(renderer):
    renderer.add_object("sphere", sphere_mesh(8.0, 1.0, 3))
    pa, pb = _poses(1, 3), _poses(2, 3, t_sd=8.0)
    items = [("blob", pa), ("sphere", pb)]
    summed = renderer.render_objects(items, combine="sum")
    chans = renderer.render_objects(items, combine="channels")
    assert chans.shape == (3, 2, 2, 64, 64)
    np.testing.assert_allclose(summed, chans.sum(axis=2), rtol=0, atol=1e-5)
    np.testing.assert_allclose(chans[:, :, 0], renderer.render("blob", pa), rtol=0, atol=1e-6)
    np.testing.assert_allclose(chans[:, :, 1], renderer.render("sphere", pb), rtol=0, atol=1e-6)


def test_shape_modes_equal_explicitly_deformed_mesh(blob, backend):
    rng = np.random.default_rng(5)
    n = blob.outer.shape[0]
    k = 3
    # smooth modes: low-order polynomial displacement fields, same for both layers
    x = blob.outer / 20.0
    modes = np.stack([np.stack([np.stack([x[:, (i + 1) % 3] ** 2, x[:, i] * x[:, (i + 2) % 3], x[:, i]], 1)] * 2)
                      for i in range(k)])
    assert modes.shape == (k, 2, n, 3)
    coeffs = rng.normal(0, 2.0, (4, k))
    views = ap_lat_views(48)
    r = MeshDRRRenderer(views, backend=backend)
    r.add_object("m", blob, modes=modes)
    poses = _poses(6, 4)
    got = r.render("m", poses, shape_coefficients=coeffs)
    for i in range(4):
        d = np.tensordot(coeffs[i], modes, axes=1)
        r.add_object("explicit", TwoLayerMesh(blob.outer + d[0], blob.inner + d[1], blob.faces))
        want = r.render("explicit", poses[i][None])[0]
        err = np.abs(got[i] - want)
        assert np.percentile(err, 99.9) < 1e-4 * want.max()
        assert np.mean(err > 1e-2 * want.max()) < 1e-3
    # one shape for the whole batch (a fit at a fixed shape; the CPU backend applies it once): the same images
    same = r.render("m", poses, np.repeat(coeffs[:1], 4, axis=0))
    d = np.tensordot(coeffs[0], modes, axes=1)
    r.add_object("explicit", TwoLayerMesh(blob.outer + d[0], blob.inner + d[1], blob.faces))
    want = r.render("explicit", poses)
    assert np.percentile(np.abs(same - want), 99.9) < 1e-4 * want.max()
    np.testing.assert_allclose(same[0], got[0], rtol=0, atol=1e-3 * want.max())
    # zero coefficients == no modes
    r.add_object("plain", blob)
    np.testing.assert_allclose(r.render("m", poses, np.zeros((4, k))), r.render("plain", poses), atol=1e-6)


def test_geometry_at_or_behind_source_raises(renderer):
    src = renderer.views[0].source_position
    pose = np.eye(4)
    pose[:3, 3] = src
    with pytest.raises(GeometryBehindSourceError):
        renderer.render("blob", pose[None])
    pose[:3, 3] = src * 1.5                                        # fully behind the AP source
    with pytest.raises(GeometryBehindSourceError):
        renderer.render("blob", pose[None])


def test_set_views_and_input_checks(blob, backend):
    r = MeshDRRRenderer(ap_lat_views(32), backend=backend)
    r.add_object("b", blob)
    a = r.render("b", np.eye(4)[None])
    r.set_views(ap_lat_views(40))
    assert r.render("b", np.eye(4)[None]).shape == (1, 2, 40, 40)
    r.set_views(ap_lat_views(32)[::-1])
    np.testing.assert_array_equal(r.render("b", np.eye(4))[0, ::-1], a[0])
    with pytest.raises(KeyError):
        r.render("nope", np.eye(4)[None])
    with pytest.raises(ValueError):
        r.render("b", np.full((1, 4, 4), np.nan))
    with pytest.raises(ValueError):
        r.set_views([ap_lat_views(32)[0], ap_lat_views(40)[1]])


def test_backends_agree(blob):
    if not cpu_raster.available():
        pytest.skip("no C compiler for the cpu rasteriser")
    views = ap_lat_views(64)
    poses = _poses(21, 4)
    out = []
    for backend in BACKENDS:
        r = MeshDRRRenderer(views, backend=backend)
        r.add_object("blob", blob)
        out.append(r.render("blob", poses))
    err = np.abs(out[0] - out[1])
    assert np.percentile(err, 99.9) < 1e-3 * out[1].max()
    assert np.mean(err > 1e-2 * out[1].max()) < 1e-4


def test_cpu_backend_thread_counts_agree(blob):
    if not cpu_raster.available():
        pytest.skip("no C compiler for the cpu rasteriser")
    views = ap_lat_views(40)
    poses = _poses(22, 3)
    imgs = []
    for threads in (1, 2, 3):
        r = MeshDRRRenderer(views, backend="cpu", threads=threads)
        r.add_object("blob", blob)
        imgs.append(r.render("blob", poses))
    np.testing.assert_array_equal(imgs[0], imgs[1])
    np.testing.assert_array_equal(imgs[0], imgs[2])


def test_unknown_backend():
    with pytest.raises(ValueError):
        MeshDRRRenderer(ap_lat_views(16), backend="vulkan")


def test_pixel_centres_exactly_on_shared_edges_count_once(backend):
    """Box faces' diagonals project exactly through pixel centres (|u - c| = |v - c|): the tie rule must count
    each crossing once. Known answer: chord through the slabs |y| < h along the ray, outer h = 10, inner 8."""
    import trimesh

    box = trimesh.creation.box(extents=(20.0, 20.0, 20.0))
    v, f = np.asarray(box.vertices), np.asarray(box.faces, dtype=np.int32)
    mesh = TwoLayerMesh(v, 0.8 * v, f)
    views = ap_lat_views(65, field_mm=40.0)            # 0.615 mm pixels at the isocentre
    r = MeshDRRRenderer(views, backend=backend)
    r.add_object("box", mesh)
    img = r.render("box", np.eye(4)[None])[0, 0]
    uu, vv = np.meshgrid(np.arange(65.0), np.arange(65.0))
    src, d = views[0].pixel_rays(np.stack([uu, vv], -1))
    per_y = 1.0 / np.abs(d[..., 1])                     # ray length per mm of y
    want = (20.0 - 0.9 * 16.0) * per_y
    inside = (np.abs(uu - 32) <= 12) & (np.abs(vv - 32) <= 12)      # rays through both faces of both slabs
    on_diag = inside & (np.abs(uu - 32) == np.abs(vv - 32))
    assert on_diag.sum() == 49
    np.testing.assert_allclose(img[inside], want[inside], rtol=0, atol=2e-3)


def test_choose_backend_prefers_hardware_gl_then_cpu(monkeypatch, caplog):
    from xdrr_ros.drr import gl_context, renderer

    monkeypatch.setenv("XDRR_DRR_BACKEND", "GL")
    assert renderer.choose_backend() == "gl"
    monkeypatch.delenv("XDRR_DRR_BACKEND")
    monkeypatch.setattr(cpu_raster, "available", lambda: True)
    monkeypatch.setattr(gl_context, "hardware_gpu", lambda: True)
    assert renderer.choose_backend() == "gl"
    monkeypatch.setattr(gl_context, "hardware_gpu", lambda: False)
    assert renderer.choose_backend() == "cpu"
    monkeypatch.setattr(cpu_raster, "available", lambda: False)
    with caplog.at_level("WARNING"):
        assert renderer.choose_backend() == "gl"
    assert "llvmpipe" in caplog.text                    # the fallback is loud

    def no_egl():
        raise RuntimeError("no EGL display")

    monkeypatch.setattr(gl_context, "hardware_gpu", no_egl)
    assert renderer.choose_backend() == "cpu"


def test_auto_probe_creates_no_gl_context_when_it_picks_cpu(monkeypatch):
    from xdrr_ros.drr import gl_context, renderer

    monkeypatch.delenv("XDRR_DRR_BACKEND", raising=False)
    monkeypatch.setattr(cpu_raster, "available", lambda: True)

    def no_context():
        raise AssertionError("the probe created an EGL context")

    monkeypatch.setattr(gl_context, "shared_context", no_context)
    assert renderer.choose_backend() in ("gl", "cpu")   # "gl" only where EGL lists a hardware GPU
    assert isinstance(gl_context.hardware_gpu(), bool)


def test_renderer_before_any_view(backend):
    r = MeshDRRRenderer(backend=backend)
    r.add_object("s", sphere_mesh(5.0, 1.0, 2))
    with pytest.raises(ValueError, match="set_views"):
        r.render("s", np.eye(4)[None])
    r.set_views(ap_lat_views(16))
    assert r.render("s", np.eye(4)[None]).shape == (1, 2, 16, 16)


def test_raster_status_codes_mirror_the_c_header():
    import pathlib
    import re

    header = (pathlib.Path(__file__).parents[1] / "xdrr_ros" / "drr" / "raster.h").read_text()
    in_c = {name: int(value) for name, value in re.findall(r"XDRR_RASTER_(\w+) = (\d+)", header)}
    assert in_c == {s.name: int(s) for s in cpu_raster.RasterStatus}


def test_raster_status_errors():
    cpu_raster.check_status(cpu_raster.RasterStatus.OK)
    with pytest.raises(MemoryError):
        cpu_raster.check_status(cpu_raster.RasterStatus.OUT_OF_MEMORY)
    with pytest.raises(GeometryBehindSourceError):
        cpu_raster.check_status(cpu_raster.RasterStatus.BEHIND_SOURCE)
    with pytest.raises(ValueError):
        cpu_raster.check_status(cpu_raster.RasterStatus.COORDINATES_TOO_LARGE)
