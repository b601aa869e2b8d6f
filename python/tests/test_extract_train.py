"""Extractors from Python, estimation from images, pseudo-labels and training: the module against
the CLI (`estimate --image`, `train`) on the same files, and the callable path against the
native one and against precomputed features."""

import json
import math

import numpy as np
import pytest

import dinemo
from conftest import assert_same_pose, run

DEG = 180.0 / math.pi


def records(folder):
    with open(folder / "annotations.jsonl") as f:
        return [json.loads(line) for line in f]


def as_callable(native, identity=None):
    """A Python callable extractor that computes what `native` computes."""
    return dinemo.Extractor(lambda image: native.extract(image), stride=native.stride,
                            identity=identity if identity is not None else native.identity)


# --- extractors ---------------------------------------------------------------------------------

def test_callable_extractor_equals_native(cars):
    native = dinemo.classical_extractor()
    assert (native.stride, native.dim, native.identity) == (8, 128, "classical:stride=8:dim=128")
    image = dinemo.read_image(cars / records(cars)[0]["image"])
    seen = []

    def fn(img):
        seen.append((img.shape, img.dtype, img.flags.c_contiguous))
        return native.extract(img)

    cb = dinemo.Extractor(fn, stride=8)
    assert cb.identity == "python:test_callable_extractor_equals_native.<locals>.fn" and cb.dim == 0
    f = cb.extract(image)
    assert seen == [(image.shape, np.uint8, True)]
    np.testing.assert_array_equal(f, native.extract(image))
    assert f.shape == (image.shape[0] // 8, image.shape[1] // 8, 128) and cb.dim == 128
    # A non-contiguous float32 result is copied into the map as it is laid out.
    perm = dinemo.Extractor(lambda img: np.ascontiguousarray(native.extract(img).transpose(2, 0, 1)).transpose(1, 2, 0),
                            stride=8)
    np.testing.assert_array_equal(perm.extract(image), f)


def test_callable_extractor_errors(cars):
    image = dinemo.read_image(cars / records(cars)[0]["image"])
    h, w = image.shape[0] // 8, image.shape[1] // 8
    with pytest.raises(TypeError, match="expected dtype float32, got float64"):
        dinemo.Extractor(lambda im: np.zeros((h, w, 4)), stride=8).extract(image)
    with pytest.raises(TypeError, match=r"expected a numpy.ndarray \(a torch tensor"):
        dinemo.Extractor(lambda im: [[0.0]], stride=8).extract(image)
    with pytest.raises(ValueError, match=rf"needs a map of {h}x{w} .* got 3x3"):
        dinemo.Extractor(lambda im: np.zeros((3, 3, 4), np.float32), stride=8).extract(image)
    with pytest.raises(ValueError, match="D = 4, but the extractor's dim is 5"):
        dinemo.Extractor(lambda im: np.ones((h, w, 4), np.float32), stride=8, dim=5).extract(image)
    with pytest.raises(ZeroDivisionError):
        dinemo.Extractor(lambda im: 1 / 0, stride=8).extract(image)
    with pytest.raises(ValueError, match="stride must be >= 1"):
        dinemo.Extractor(lambda im: im, stride=0)
    with pytest.raises(TypeError, match="must be callable"):
        dinemo.Extractor(3, stride=8)
    with pytest.raises(ValueError, match=r"expected shape \(any, any, 3\)"):
        dinemo.classical_extractor().extract(image[:, :, :2].copy())
    nan = dinemo.Extractor(lambda im: np.full((h, w, 4), np.nan, np.float32), stride=8)
    t = dinemo.cuboid_template(*dinemo.car_box(), 200)
    vf = np.zeros((t.num_vertices, 4), np.float32)
    vf[:, 0] = 1
    nm = dinemo.NeuralMesh(t, vf)
    with pytest.raises(dinemo.Error, match="not finite"):
        dinemo.PoseEstimator().estimate_image(nm, image, dinemo.PinholeCamera(375.0, 375.0, 168.0, 64.0), nan,
                                              allow_backbone_mismatch=True)


# --- estimation from an image -------------------------------------------------------------------

@pytest.mark.parametrize("through_python", [False, True])
def test_estimate_image_equals_cli(cli, cars, model, through_python):
    r = records(cars)[1]
    nm = dinemo.load_neural_mesh(model / "neural_mesh.glb")
    native = dinemo.classical_extractor()
    assert nm.backbone == native.identity
    extractor = as_callable(native) if through_python else native
    image = dinemo.read_image(cars / r["image"])
    mask = dinemo.read_image(cars / r["mask"], channels=1)
    cam = dinemo.PinholeCamera(r["fx"], r["fy"], r["cx"], r["cy"])
    est = dinemo.PoseEstimator(num_refine=2).estimate_image(nm, image, cam, extractor, mask=mask)
    line = run(cli, "estimate", "--mesh", model / "neural_mesh.glb", "--image", cars / r["image"], "--mask",
               cars / r["mask"], "--camera", f"{r['fx']!r},{r['fy']!r},{r['cx']!r},{r['cy']!r}", "--refine", 2,
               "--backbone", "classical")
    assert_same_pose(est, line)


def test_estimate_image_refuses_another_backbone(cars, model):
    r = records(cars)[0]
    nm = dinemo.load_neural_mesh(model / "neural_mesh.glb")
    other = as_callable(dinemo.classical_extractor(), identity="python:other")
    image = dinemo.read_image(cars / r["image"])
    cam = dinemo.PinholeCamera(r["fx"], r["fy"], r["cx"], r["cy"])
    with pytest.raises(dinemo.Error, match="trained on backbone 'classical:stride=8:dim=128' but the extractor is "
                       "'python:other'; pass allow_backbone_mismatch=True"):
        dinemo.PoseEstimator().estimate_image(nm, image, cam, other)
    # The override gives the native extractor's pose: the features are the same.
    a = dinemo.PoseEstimator().estimate_image(nm, image, cam, other, allow_backbone_mismatch=True)
    b = dinemo.PoseEstimator().estimate_image(nm, image, cam, dinemo.classical_extractor())
    assert (a.azimuth, a.score) == (b.azimuth, b.score)
    with pytest.raises(ValueError, match="camera: size 10x10 is not the image's"):
        dinemo.PoseEstimator().estimate_image(nm, image, dinemo.PinholeCamera(1.0, 1.0, 0, 0, 10, 10), other)


def test_load_record_input_equals_numpy(dataset):
    ds = dinemo.read_dataset(dataset)
    assert len(ds) == 2 and ds.records[0].id == records(dataset)[0]["id"]
    r = ds.records[0]
    inp = dinemo.load_record_input(ds, r)
    np.testing.assert_array_equal(inp.features, np.load(dataset / r.features))
    assert inp.stride == 0 and inp.image is None
    assert (inp.camera.width, inp.camera.height) == inp.features.shape[1::-1]
    vp = r.viewpoint
    np.testing.assert_array_equal(r.pose, dinemo.viewpoint_to_pose(vp))


# --- pseudo-labels and training -----------------------------------------------------------------

def cli_template(cars):
    """The template and references `dinemo train --reference` builds: the 99% box of the CAD model."""
    ref = dinemo.read_textured_mesh(cars / "reference_car.glb")
    assert ref.has_appearance
    return dinemo.cuboid_template(*dinemo.coverage_box([ref.mesh]), 1000), ref


@pytest.fixture(scope="module")
def trained(cars):
    """Images, template and template features through the classical extractor, as the CLI builds them."""
    ds = dinemo.read_dataset(cars)
    ex = dinemo.classical_extractor()
    images = [dinemo.TrainingImage.from_record(ds, r, ex) for r in ds.records]
    templ, ref = cli_template(cars)
    tf = dinemo.build_template_features(templ, images[0].camera, ex, references=[ref])
    return ds, images, templ, ref, tf


def test_train_equals_cli(cars, model, trained):
    ds, images, templ, _, tf = trained
    assert tf.num_views == 36 and tf.num_vertices == templ.num_vertices and tf.dim == 128
    steps = []
    nm = dinemo.learn_neural_mesh(images, templ, tf, epochs=2, batch=2, category="reference_car",
                                  on_step=lambda s: steps.append(s))
    cli_nm = dinemo.load_neural_mesh(model / "neural_mesh.glb")
    np.testing.assert_array_equal(nm.vertex_features, cli_nm.vertex_features)
    np.testing.assert_array_equal(nm.background_features, cli_nm.background_features)
    np.testing.assert_array_equal(nm.vertices, cli_nm.vertices)
    assert (nm.backbone, nm.category) == (cli_nm.backbone, cli_nm.category)
    # The loss curve: one call per optimiser step, the CLI's loss.csv rows.
    with open(model / "loss.csv") as f:
        rows = [line.split(",") for line in f.read().splitlines()[1:]]
    assert [s["step"] for s in steps] == [int(r[0]) for r in rows] == list(range(4))
    for s, r in zip(steps, rows):
        assert s["epoch"] == int(r[1]) and f"{s['loss']:.6g}" == r[2]


def test_measure_pseudo_labels_equals_cli(model, trained):
    _, images, templ, _, tf = trained
    q = dinemo.measure_pseudo_labels(images, templ, tf)
    with open(model / "train.json") as f:
        report = json.load(f)
    cli = report["pseudo_labels_within_8px"]
    assert q["raw"] == cli["raw"] and q["bidirectional"] == cli["bidirectional"]
    assert q["raw_side_views"] == cli["raw_side_views"] and q["images"] == cli["images"] == 4
    vote = report["orientation_vote"]
    assert (q["vote_correct_bin"], q["vote_adjacent_bin"], q["vote_opposite_bin"], q["vote_ambiguous"],
            q["vote_overruled"]) == (vote["correct_bin"], vote["adjacent_bin"], vote["opposite_bin"], vote["ambiguous"],
                                     vote["overruled"])
    # One image's labels: every labelled vertex has a finite position inside the image.
    labels = dinemo.pseudo_labels(tf, images[0])
    ok = np.isfinite(labels["scores"])
    assert labels["num_labelled"] == ok.sum() > 0 and 0 <= labels["voted_bin"] < 12
    pos = labels["positions"][ok]
    assert np.isfinite(pos).all() and (pos[:, 0] < images[0].camera.width).all()
    assert np.isnan(labels["positions"][~ok]).all()
    raw = dinemo.pseudo_labels(tf, images[0], bidirectional=False)
    assert raw["voted_bin"] == -1


def test_train_from_precomputed_features_equals_extractor(cars, trained):
    """TrainingImage(features=...) (the user's own arrays) gives the model of from_record."""
    ds, images, templ, _, tf = trained
    ex = dinemo.classical_extractor()
    pre = []
    for r in ds.records:
        image = dinemo.read_image(ds.resolve(r.image))
        f = ex.extract(image)
        mask = dinemo.mask_to_feature_map(dinemo.read_image(ds.resolve(r.mask), channels=1), f.shape[1], f.shape[0])
        pre.append(dinemo.TrainingImage(f, r.camera, stride=8, mask=mask, pose=r.pose, id=r.id))
    for a, b in zip(pre, images):
        np.testing.assert_array_equal(a.features, b.features)
        np.testing.assert_array_equal(a.mask, b.mask)
    a = dinemo.learn_neural_mesh(pre, templ, tf, epochs=1, batch=2, labels="raw")
    b = dinemo.learn_neural_mesh(images, templ, tf, epochs=1, batch=2, labels="raw")
    np.testing.assert_array_equal(a.vertex_features, b.vertex_features)
    assert a.backbone == ex.identity


def test_template_features_through_python_equal_native(trained):
    _, images, templ, ref, tf = trained
    cb = as_callable(dinemo.classical_extractor())
    tf2 = dinemo.build_template_features(templ, images[0].camera, cb, references=[ref])
    np.testing.assert_array_equal(tf2.features, tf.features)
    np.testing.assert_array_equal(tf2.visible, tf.visible)
    assert tf2.mirror == tf.mirror and tf2.backbone == tf.backbone


def test_training_stops_and_errors(trained):
    _, images, templ, _, tf = trained
    calls = []
    dinemo.learn_neural_mesh(images, templ, tf, epochs=3, batch=2, on_step=lambda s: calls.append(s) or len(calls) < 2)
    assert len(calls) == 2

    def boom(_):
        raise KeyError("stop here")

    with pytest.raises(KeyError, match="stop here"):
        dinemo.learn_neural_mesh(images, templ, tf, epochs=1, on_step=boom)
    with pytest.raises(TypeError, match="unknown option 'epoch'"):
        dinemo.learn_neural_mesh(images, templ, tf, epoch=1)
    with pytest.raises(TypeError, match="epochs must be an int"):
        dinemo.learn_neural_mesh(images, templ, tf, epochs=1.0)
    with pytest.raises(dinemo.Error, match="labels: expected baseline, raw, bidirectional or oracle"):
        dinemo.learn_neural_mesh(images, templ, tf, labels="x")
    with pytest.raises(dinemo.Error, match="batch_size must be >= 1"):
        dinemo.learn_neural_mesh(images, templ, tf, batch=0)
    f = images[0].features
    with pytest.raises(ValueError, match="has a 42x16 feature map, the features are 41x16"):
        dinemo.TrainingImage(np.ascontiguousarray(f[:, :41]), images[0].camera, stride=8)
    small = dinemo.TrainingImage(np.ascontiguousarray(f[:, :, :16]) * 1.0, images[0].camera, stride=8)
    with pytest.raises(ValueError, match="has D = 16, the template features 128"):
        dinemo.learn_neural_mesh([small], templ, tf)


def test_shared_extractors_in_threads_match_serial(cars, model):
    """One Python callable and one native extractor shared by estimators in several threads."""
    import threading

    nm = dinemo.load_neural_mesh(model / "neural_mesh.glb")
    native = dinemo.classical_extractor()
    shared = as_callable(native)
    recs = records(cars)
    inputs = [(dinemo.read_image(cars / r["image"]), dinemo.PinholeCamera(r["fx"], r["fy"], r["cx"], r["cy"]))
              for r in recs]
    serial = [dinemo.PoseEstimator().estimate_image(nm, im, cam, native).score for im, cam in inputs]
    assert len(set(serial)) == len(serial)
    out = {}

    def work(i, ex):
        out[(i, ex.identity, id(ex))] = dinemo.PoseEstimator().estimate_image(nm, *inputs[i], ex).score

    threads = [threading.Thread(target=work, args=(i, ex)) for ex in (shared, native) for i in range(len(inputs))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(out) == 2 * len(inputs)
    for (i, _, _), score in out.items():
        assert score == serial[i]
