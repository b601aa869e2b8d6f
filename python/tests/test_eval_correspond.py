"""Pose evaluation and semantic correspondence: the module's numbers against `dinemo evaluate`
and `dinemo correspond` on the same files."""

import json

import numpy as np
import pytest

import dinemo
from conftest import run


def g6(v):
    """A number as the CLI's CSV writes it (std::ostream's default: %g with 6 digits)."""
    return f"{v:.6g}" if isinstance(v, float) else str(v)


@pytest.fixture(scope="module")
def predictions(cli, cars, model, tmp_path_factory):
    out = tmp_path_factory.mktemp("pred") / "P.jsonl"
    run(cli, "estimate", "--dataset", cars, "--mesh", model / "neural_mesh.glb", "--backbone", "classical",
        "--out", out)
    return out


def test_evaluate_equals_cli(cli, cars, predictions, tmp_path):
    run(cli, "evaluate", "--predictions", predictions, "--annotations", cars, "--out", tmp_path, "--no-plot")
    gt = dinemo.read_ground_truth(cars)
    preds = dinemo.read_predictions(predictions)
    assert len(gt) == len(preds) == 4
    ev = dinemo.evaluate_poses(gt, preds)
    with open(tmp_path / "metrics.csv") as f:
        header, *rows = [line.split(",") for line in f.read().splitlines()]
    assert header == ["level", "images", "acc_pi_6", "acc_pi_18", "median_deg", "failed", "front_back",
                      "left_right", "front_back_left_right"]
    mine = [("L" + str(level), acc) for level, acc in ev["per_level"].items()] + [("all", ev["overall"])]
    assert len(mine) == len(rows)
    for (name, acc), row in zip(mine, rows):
        assert [name] + [g6(acc["count" if k == "images" else k]) for k in header[1:]] == row
    # The accuracy curve of the CLI's plot.
    with open(tmp_path / "accuracy_curve.csv") as f:
        curve = [line.split(",") for line in f.read().splitlines()[1:]]
    errs = ev["errors"][ev["levels"] == 0]
    mine_curve = dinemo.accuracy_curve(errs, [float(t) for t in range(91)])
    assert [g6(c) for c in mine_curve] == [r[1] for r in curve]
    assert ev["missing"] == 0 and len(ev["confusions"]) == 4


def test_evaluate_estimates_directly(cars, model, predictions):
    """(id, Estimate) pairs evaluate as the predictions file of the same estimates."""
    ds = dinemo.read_dataset(cars)
    nm = dinemo.load_neural_mesh(model / "neural_mesh.glb")
    ex = dinemo.classical_extractor()
    est = dinemo.PoseEstimator()
    pairs = []
    for r in ds.records:
        inp = dinemo.load_record_input(ds, r, ex)
        pairs.append((r.id, est.estimate(nm, inp.features, inp.camera, inp.mask)))
    a = dinemo.evaluate_poses(dinemo.read_ground_truth(cars), pairs)
    b = dinemo.evaluate_poses(dinemo.read_ground_truth(cars), dinemo.read_predictions(predictions))
    # The file holds the angles in degrees: radians back from them differ in the last bit.
    np.testing.assert_allclose(a["errors"], b["errors"], rtol=0, atol=1e-12)
    for k in ("count", "failed", "acc_pi_6", "acc_pi_18", "front_back", "left_right", "other"):
        assert a["overall"][k] == b["overall"][k]
    assert a["overall"]["median_deg"] == pytest.approx(b["overall"]["median_deg"], abs=1e-9)
    # The predictions written from them are the CLI's lines but for the time.
    preds = [dinemo.Prediction(i, e) for i, e in pairs]
    cli = dinemo.read_predictions(predictions)
    for p, q in zip(preds, cli):
        assert (p.id, p.score, p.std_deg, p.iterations, p.status) == (q.id, q.score, q.std_deg, q.iterations, q.status)
    missing = dinemo.evaluate_poses(dinemo.read_ground_truth(cars), pairs[1:])
    assert missing["missing"] == 1 and np.isnan(missing["errors"][0])
    with pytest.raises(dinemo.Error, match="no prediction for image"):
        dinemo.evaluate_poses(dinemo.read_ground_truth(cars), pairs[1:], allow_missing=False)


def test_correspond_equals_cli(cli, cars, model, tmp_path):
    run(cli, "correspond", "--dataset", cars, "--mesh", model / "neural_mesh.glb", "--out", tmp_path,
        "--draw", 0)
    with open(tmp_path / "correspondence.json") as f:
        summary = json.load(f)
    ds = dinemo.read_dataset(cars)
    by_id = {r.id: r for r in ds.records}
    nm = dinemo.load_neural_mesh(model / "neural_mesh.glb")
    mesh = nm.mesh
    ex = dinemo.classical_extractor()
    estimator = dinemo.PoseEstimator()
    views = {}

    def view(i):
        if i not in views:
            r = by_id[i]
            inp = dinemo.load_record_input(ds, r, ex, require_image=True)
            pose = estimator.estimate(nm, inp.features, inp.camera, inp.mask).pose
            views[i] = (inp.features, r.camera, pose)
        return views[i]

    totals = {"mesh": [0, 0, 0.0, 0], "nn": [0, 0, 0.0, 0]}  # correct, points, image sum, images
    pair_files = sorted((cars / "pairs").glob("*.json"))
    assert len(pair_files) == summary["pairs"] == 3
    for path in pair_files:
        pair = dinemo.read_keypoint_pair(path)
        fs, cs, Ts = view(pair.src_id)
        ft, ct, Tt = view(pair.trg_id)
        target, on_mesh, visible = dinemo.transfer_points(mesh, Ts, cs, Tt, ct, pair.src_kps)
        assert target.shape == pair.src_kps.shape and on_mesh.dtype == bool
        nn = dinemo.nearest_feature_match(fs, ft, pair.src_kps, ex.stride)
        for key, pred in (("mesh", target), ("nn", nn)):
            ok, n = dinemo.pck(pred, pair.trg_kps, pair.trg_bndbox, 0.1)
            if n:
                t = totals[key]
                t[0] += ok
                t[1] += n
                t[2] += ok / n
                t[3] += 1
    assert totals["mesh"][1] == summary["keypoints"]
    for key in ("mesh", "nn"):
        c, n, s, i = totals[key]
        assert c / n == summary[f"{key}_per_point"]
        assert s / i == summary[f"{key}_per_image"]


def test_transfer_identity_and_pck():
    mesh = dinemo.cuboid_template(*dinemo.car_box(), 500)
    cam = dinemo.PinholeCamera(300.0, 300.0, 80.0, 60.0, 160, 120)
    T = dinemo.viewpoint_to_pose(dinemo.Viewpoint(0.6, 0.3, 0.0, 6.0))
    covered = np.argwhere(dinemo.rasterize(mesh, cam, T).face_id >= 0)
    assert len(covered) > 100
    # Pixel centres the mesh covers, and a corner far from it.
    pts = np.vstack([covered[:: len(covered) // 5][:, ::-1] + 0.5, [[0.5, 0.5]]])
    target, on_mesh, visible = dinemo.transfer_points(mesh, T, cam, T, cam, pts)
    # The same pose on both sides maps a covered pixel's surface point back onto the pixel centre.
    np.testing.assert_allclose(target[:-1], pts[:-1], atol=1e-6)
    assert on_mesh.tolist() == [True] * (len(pts) - 1) + [False] and visible[:-1].all()
    assert np.isnan(target[-1]).all()
    assert dinemo.pck(target, pts, [0, 0, 100, 50], 0.1) == (len(pts) - 1, len(pts))
