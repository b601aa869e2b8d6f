"""The Python module against the CLI (same files, same numbers) and against numpy."""

import json
import math
import struct
import threading
import zlib

import numpy as np
import pytest

import dinemo
from conftest import assert_same_pose, run

DEG = 180.0 / math.pi  # the CLI's factor (predictions_io): the same double


def records(dataset):
    with open(dataset / "annotations.jsonl") as f:
        return [json.loads(line) for line in f]


def camera_arg(r):
    return f"{r['fx']!r},{r['fy']!r},{r['cx']!r},{r['cy']!r}"


def write_png_grey(path, a):
    """An 8-bit grey PNG of a (H, W) uint8 array (filter 0 on every row)."""
    h, w = a.shape
    raw = b"".join(b"\x00" + a[r].tobytes() for r in range(h))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


# --- estimation ---------------------------------------------------------------------------------

@pytest.mark.parametrize("index", [0, 1])
def test_estimate_equals_cli(cli, dataset, index):
    r = records(dataset)[index]
    feats = dataset / r["features"]
    nm = dinemo.load_neural_mesh(dataset / "neural_mesh.glb")
    cam = dinemo.PinholeCamera(r["fx"], r["fy"], r["cx"], r["cy"])
    est = dinemo.PoseEstimator().estimate(nm, np.load(feats), cam)
    line = run(cli, "estimate", "--mesh", dataset / "neural_mesh.glb", "--features", feats,
               "--camera", camera_arg(r))
    assert_same_pose(est, line)


def test_estimate_options_and_mask_equal_cli(cli, dataset, tmp_path):
    r = records(dataset)[0]
    feats = dataset / r["features"]
    nm = dinemo.load_neural_mesh(dataset / "neural_mesh.glb")
    cam = dinemo.PinholeCamera(r["fx"], r["fy"], r["cx"], r["cy"], r["width"], r["height"])
    # The mask: the template's silhouette at the true viewpoint, rasterised by the module.
    vp = dinemo.Viewpoint(r["azimuth"], r["elevation"], r["theta"], r["distance"])
    mask = dinemo.rasterize(nm.mesh, cam, vp).mask
    assert 0 < mask.sum() < mask.size
    write_png_grey(tmp_path / "mask.png", mask * 255)
    est = dinemo.PoseEstimator(num_refine=3, dense_polish_iterations=4, pyramid_levels=2,
                               likelihood="dinemo").estimate(nm, np.load(feats), cam, mask=mask)
    line = run(cli, "estimate", "--mesh", dataset / "neural_mesh.glb", "--features", feats,
               "--camera", camera_arg(r) + f",{r['width']},{r['height']}", "--mask", tmp_path / "mask.png",
               "--refine", 3, "--polish", 4, "--levels", 2)
    assert_same_pose(est, line)
    unmasked = dinemo.PoseEstimator(num_refine=3, dense_polish_iterations=4, pyramid_levels=2).estimate(
        nm, np.load(feats), cam)
    assert unmasked.score != est.score  # the mask reached the estimator


def test_estimate_result_fields(dataset):
    r = records(dataset)[0]
    nm = dinemo.load_neural_mesh(dataset / "neural_mesh.glb")
    cam = dinemo.PinholeCamera(r["fx"], r["fy"], r["cx"], r["cy"])
    est = dinemo.PoseEstimator().estimate(nm, np.load(dataset / r["features"]), cam)
    d = est.to_dict()
    assert d["score"] == est.score == -est.loss
    assert d["status"] == "ok"
    np.testing.assert_array_equal(d["pose"], est.pose)
    # The pose and the viewpoint agree (the module's own conversion).
    vp = dinemo.pose_to_viewpoint(est.pose)
    assert vp.azimuth == pytest.approx(est.azimuth, abs=1e-9)
    assert vp.distance == pytest.approx(est.distance, abs=1e-9)


def test_empty_mask_is_no_foreground(dataset):
    r = records(dataset)[0]
    nm = dinemo.load_neural_mesh(dataset / "neural_mesh.glb")
    f = np.load(dataset / r["features"])
    cam = dinemo.PinholeCamera(r["fx"], r["fy"], r["cx"], r["cy"])
    est = dinemo.PoseEstimator().estimate(nm, f, cam, mask=np.zeros(f.shape[:2], np.uint8))
    assert est.status == "no_foreground"


def test_estimators_in_threads_match_serial(dataset):
    recs = records(dataset)
    nm = dinemo.load_neural_mesh(dataset / "neural_mesh.glb")
    inputs = [(np.load(dataset / r["features"]), dinemo.PinholeCamera(r["fx"], r["fy"], r["cx"], r["cy"]))
              for r in recs]
    serial = [dinemo.PoseEstimator().estimate(nm, f, c).score for f, c in inputs]
    assert serial[0] != serial[1]  # two different scenes: the comparison below means something
    out = [None] * len(inputs)

    def work(i):
        out[i] = dinemo.PoseEstimator().estimate(nm, *inputs[i]).score

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(inputs))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert out == serial


# --- errors -------------------------------------------------------------------------------------

def test_estimate_input_errors(dataset):
    r = records(dataset)[0]
    nm = dinemo.load_neural_mesh(dataset / "neural_mesh.glb")
    f = np.load(dataset / r["features"])
    cam = dinemo.PinholeCamera(r["fx"], r["fy"], r["cx"], r["cy"])
    est = dinemo.PoseEstimator()
    with pytest.raises(TypeError, match="features: expected dtype float32, got float64"):
        est.estimate(nm, f.astype(np.float64), cam)
    with pytest.raises(TypeError, match="features: expected a numpy.ndarray"):
        est.estimate(nm, f.tolist(), cam)
    with pytest.raises(ValueError, match="features: expected 3 dimensions"):
        est.estimate(nm, f[0], cam)
    with pytest.raises(ValueError, match="C-contiguous"):
        est.estimate(nm, f[:, ::2], cam)
    with pytest.raises(ValueError, match="D = 8 but the neural mesh has 16"):
        est.estimate(nm, np.ascontiguousarray(f[:, :, :8]), cam)
    with pytest.raises(ValueError, match="camera: size 10x10 is not the feature map's"):
        est.estimate(nm, f, dinemo.PinholeCamera(r["fx"], r["fy"], r["cx"], r["cy"], 10, 10))
    with pytest.raises(TypeError, match="mask: expected dtype uint8, got bool"):
        est.estimate(nm, f, cam, mask=np.ones(f.shape[:2], bool))
    with pytest.raises(ValueError, match="mask: expected shape"):
        est.estimate(nm, f, cam, mask=np.ones((3, 3), np.uint8))
    bad = f.copy()
    bad[1, 2, 3] = np.nan
    with pytest.raises(dinemo.Error, match="estimate: features: value .* is not finite"):
        est.estimate(nm, bad, cam)


def test_option_errors():
    with pytest.raises(dinemo.Error, match=r"num_refine must be >= 1, got 0"):
        dinemo.PoseEstimator(num_refine=0)
    with pytest.raises(RuntimeError, match=r"pyramid_levels must be in 1\.\.8"):
        dinemo.PoseEstimator(pyramid_levels=9)
    with pytest.raises(TypeError, match="unknown option 'refine'"):
        dinemo.PoseEstimator(refine=2)
    with pytest.raises(TypeError, match="num_refine must be an int"):
        dinemo.PoseEstimator(num_refine=2.0)
    with pytest.raises(ValueError, match="cost must be one of vertex-score, dense, vertex-feature, got 'x'"):
        dinemo.PoseEstimator(cost="x")
    o = dinemo.PoseEstimator(num_refine=4, optimizer="adam").options
    assert o["num_refine"] == 4 and o["optimizer"] == "adam"
    assert set(o) == set(dinemo.PoseEstimator.option_names())


def test_reader_error_is_dinemo_error(tmp_path):
    p = tmp_path / "bad.off"
    p.write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n")
    with pytest.raises(dinemo.Error, match="bad.off") as e:
        dinemo.read_mesh(p)
    assert isinstance(e.value, RuntimeError)


# --- rasteriser ---------------------------------------------------------------------------------

def test_rasterize_equals_cli_render(cli, dataset, tmp_path):
    mesh = dinemo.read_mesh(dataset / "mesh.off")
    cam = dinemo.PinholeCamera(300.0, 300.0, 40.5, 30.25, 80, 60)
    vp = dinemo.Viewpoint(0.7, 0.35, -0.2, 5.5)
    r = dinemo.rasterize(mesh, cam, vp)
    run(cli, "render", "--mesh", dataset / "mesh.off", "--azimuth", repr(vp.azimuth), "--elevation",
        repr(vp.elevation), "--theta", repr(vp.theta), "--distance", repr(vp.distance),
        "--camera", "300,300,40.5,30.25,80,60", "--out", tmp_path)
    face_id = np.load(tmp_path / "face_id.npy")
    assert (face_id >= 0).sum() > 100
    np.testing.assert_array_equal(r.face_id, face_id)
    depth = np.load(tmp_path / "depth.npy")  # NaN where empty; the module keeps +inf there
    covered = face_id >= 0
    np.testing.assert_array_equal(r.depth[covered], depth[covered])
    assert np.all(np.isinf(r.depth[~covered]))
    np.testing.assert_array_equal(r.bary, np.load(tmp_path / "bary.npy"))
    np.testing.assert_array_equal(r.visible_vertices(), np.load(tmp_path / "vertex_visibility.npy"))
    # The same pose as a matrix gives the same coverage (the quaternion may round differently).
    r2 = dinemo.rasterize(mesh, cam, dinemo.viewpoint_to_pose(vp))
    assert (r2.face_id != face_id).mean() < 0.01


def test_raster_views_are_zero_copy_and_read_only(dataset):
    mesh = dinemo.read_mesh(dataset / "mesh.off")
    r = dinemo.rasterize(mesh, dinemo.PinholeCamera(100.0, 100.0, 16, 16, 32, 32), dinemo.Viewpoint(0.3, 0.2, 0, 5))
    a, b = r.face_id, r.face_id
    assert a.ctypes.data == b.ctypes.data  # one buffer, no copy per access
    assert not a.flags.writeable
    with pytest.raises(ValueError):
        a[0, 0] = 3
    del r  # the view keeps the frame alive
    assert a.shape == (32, 32)
    assert dinemo.rasterize(mesh, dinemo.PinholeCamera(100.0, 100.0, 16, 16, 32, 32), dinemo.Viewpoint(),
                            barycentrics=False).bary is None


def test_rasterize_errors(dataset):
    mesh = dinemo.read_mesh(dataset / "mesh.off")
    with pytest.raises(dinemo.Error, match="image size must be positive"):
        dinemo.rasterize(mesh, dinemo.PinholeCamera(100.0, 100.0, 16, 16), dinemo.Viewpoint())
    with pytest.raises(ValueError, match="not a rotation"):
        dinemo.rasterize(mesh, dinemo.PinholeCamera(100.0, 100.0, 16, 16, 32, 32), np.eye(4) * 2)


# --- geometry and files -------------------------------------------------------------------------

def numpy_viewpoint_pose(a, e, t, d):
    def rz(x):
        return np.array([[math.cos(x), -math.sin(x), 0], [math.sin(x), math.cos(x), 0], [0, 0, 1]])

    def rx(x):
        return np.array([[1, 0, 0], [0, math.cos(x), -math.sin(x)], [0, math.sin(x), math.cos(x)]])

    R = rx(math.pi) @ rz(t) @ rx(e - math.pi / 2) @ rz(-a)
    C = d * np.array([math.cos(e) * math.sin(a), -math.cos(e) * math.cos(a), math.sin(e)])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, -R @ C
    return T


def test_viewpoint_pose_round_trip():
    for a, e, t, d in [(0.3, 0.2, 0.1, 5.0), (4.0, -0.5, -2.0, 7.5), (6.1, 1.2, 3.0, 2.0)]:
        T = dinemo.viewpoint_to_pose(dinemo.Viewpoint(a, e, t, d))
        np.testing.assert_allclose(T, numpy_viewpoint_pose(a, e, t, d), atol=1e-12)
        vp = dinemo.pose_to_viewpoint(T)
        assert (vp.azimuth, vp.elevation, vp.theta, vp.distance) == pytest.approx((a, e, t, d), abs=1e-9)


def test_camera():
    c = dinemo.PinholeCamera(100.0, 110.0, 32.0, 24.0, 64, 48)
    np.testing.assert_array_equal(c.K, [[100, 0, 32], [0, 110, 24], [0, 0, 1]])
    f = c.feature_map(8)
    assert (f.fx, f.cx, f.width, f.height) == (12.5, 4.0, 8, 6)
    np.testing.assert_allclose(c.project(np.array([[0.1, -0.2, 2.0]])), [[37.0, 13.0]])


def test_mesh_files_round_trip(dataset, tmp_path):
    mesh = dinemo.read_mesh(dataset / "mesh.off")
    dinemo.write_mesh(tmp_path / "m.off", mesh)
    back = dinemo.read_mesh(tmp_path / "m.off")
    np.testing.assert_array_equal(back.vertices, mesh.vertices)
    np.testing.assert_array_equal(back.faces, mesh.faces)
    m2 = dinemo.Mesh(mesh.vertices.astype(np.float32), mesh.faces.astype(np.int64))
    np.testing.assert_array_equal(m2.faces, mesh.faces)
    with pytest.raises(ValueError, match="face index 99999"):
        dinemo.Mesh(mesh.vertices, np.full((1, 3), 99999))
    with pytest.raises(TypeError, match="faces must be a numpy array of integers"):
        dinemo.Mesh(mesh.vertices, mesh.faces.astype(float))


def test_neural_mesh_files(dataset, tmp_path):
    nm = dinemo.load_neural_mesh(dataset / "neural_mesh.glb")
    # The glTF reader gives the arrays numpy reads from the dataset's .npy files.
    np.testing.assert_array_equal(nm.vertex_features, np.load(dataset / "vertex_features.npy"))
    np.testing.assert_array_equal(nm.background_features, np.load(dataset / "background_features.npy"))
    np.testing.assert_array_equal(nm.faces, dinemo.read_mesh(dataset / "mesh.off").faces)
    assert nm.feature_dim == 16 and not nm.vertex_features.flags.writeable
    made = dinemo.NeuralMesh(nm.mesh, nm.vertex_features, nm.background_features, category="car")
    dinemo.save_neural_mesh(tmp_path / "n.glb", made)
    back = dinemo.load_neural_mesh(tmp_path / "n.glb")
    np.testing.assert_array_equal(back.vertex_features, nm.vertex_features)
    assert back.category == "car"
    with pytest.raises(dinemo.Error, match="vertex_features row 0"):
        dinemo.NeuralMesh(nm.mesh, nm.vertex_features * 2)
    scaled = dinemo.NeuralMesh(nm.mesh, nm.vertex_features * 2, normalize=True)
    np.testing.assert_allclose(scaled.vertex_features, nm.vertex_features, atol=1e-6)


def test_cuboid_template():
    lo, hi = dinemo.car_box()
    m = dinemo.cuboid_template(lo, hi, 1000)
    v = m.vertices
    np.testing.assert_allclose(v.min(axis=0), lo)
    np.testing.assert_allclose(v.max(axis=0), hi)
    # Every vertex lies on the box surface.
    on_face = np.isclose(v, lo).any(axis=1) | np.isclose(v, hi).any(axis=1)
    assert on_face.all() and 800 < m.num_vertices < 1200
