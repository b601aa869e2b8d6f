"""examples/python/: estimate.py writes `dinemo estimate`'s predictions (poses bit for bit), and
the PyTorch pipeline runs end to end."""

import json
import os
import subprocess
import sys

import pytest

import dinemo
from conftest import run

EXAMPLES = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "examples", "python")


def run_example(name, *args):
    env = dict(os.environ)
    done = subprocess.run([sys.executable, os.path.join(EXAMPLES, name), *map(str, args)], capture_output=True,
                          text=True, env=env)
    assert done.returncode == 0, done.stderr
    return done.stdout


def lines_without_time(path):
    with open(path) as f:
        out = [json.loads(line) for line in f if line.strip()]
    for p in out:
        assert p.pop("time_ms") >= 0
    return out


@pytest.mark.parametrize("options", [[], ["--refine", 2, "--polish", 4, "--levels", 2, "--likelihood", "nemo"],
                                     ["--no-mask", "--cost", "dense", "--init-stride", 2, "--refine-confusions"],
                                     ["--refine", 3, "--polish-all", "--vs-minimizer", "lm"],
                                     ["--refine", 3, "--polish-top", 3, "--polish-stall", 0],
                                     ["--refine", 2, "--probe", 6.5, "--probe-rounds", 3], ["--probe", 0],
                                     ["--distance-reset", 0], ["--distance-reset", 1.01],
                                     ["--descent", 8, "--probe", 0], ["--descent", 3, "--descent-step", 4.5],
                                     ["--polish-silhouette"]])
def test_estimate_py_equals_cli(cli, dataset, tmp_path, options):
    run_example("estimate.py", "--dataset", dataset, "--mesh", dataset / "neural_mesh.glb", "--out",
                tmp_path / "py.jsonl", *options)
    run(cli, "estimate", "--dataset", dataset, "--mesh", dataset / "neural_mesh.glb", "--out", tmp_path / "cli.jsonl",
        *options)
    py, cli_lines = lines_without_time(tmp_path / "py.jsonl"), lines_without_time(tmp_path / "cli.jsonl")
    assert len(py) == 2 and py == cli_lines


def test_estimate_py_refuses_image_records(cars, model, tmp_path):
    done = subprocess.run([sys.executable, os.path.join(EXAMPLES, "estimate.py"), "--dataset", str(cars), "--mesh",
                           str(model / "neural_mesh.glb"), "--out", str(tmp_path / "p.jsonl")],
                          capture_output=True, text=True)
    assert done.returncode != 0 and "names no feature map" in done.stderr


def test_torch_pipeline_runs(cars, tmp_path):
    pytest.importorskip("torch")
    out = run_example("torch_pipeline.py", "--dataset", cars, "--reference", cars / "reference_car.glb", "--out",
                      tmp_path, "--epochs", 1, "--test", 1)
    assert "held-out Acc@pi/6" in out
    nm = dinemo.load_neural_mesh(tmp_path / "neural_mesh.glb")
    assert nm.backbone == "torch-dinov2:seeded-64x2" and nm.feature_dim == 64
    preds = dinemo.read_predictions(tmp_path / "predictions.jsonl")
    assert len(preds) == 1
    ds = dinemo.read_dataset(cars)
    last = ds.records[-1]
    assert preds[0].id == last.id
    picture = dinemo.read_image(tmp_path / f"pose_{last.id}.png")
    image = dinemo.read_image(ds.resolve(last.image))
    assert picture.shape == image.shape and (picture != image).any()
