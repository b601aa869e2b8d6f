"""Fixtures: the CLI the ctest test points at (DINEMO_CLI) and a small synthetic feature dataset
written by it, so that every comparison runs the module and the CLI on the same files."""

import json
import math
import os
import subprocess

import pytest


def pytest_sessionfinish(session, exitstatus):
    """Under ctest (DINEMO_PYTEST_SKIP_RETURN_CODE set), a run that skipped any case exits with
    that code, so ctest reports the suite as skipped rather than passed; failures keep their
    own exit status."""
    code = os.environ.get("DINEMO_PYTEST_SKIP_RETURN_CODE")
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if code and exitstatus == 0 and reporter is not None and reporter.stats.get("skipped"):
        session.exitstatus = int(code)


@pytest.fixture(scope="session")
def cli():
    path = os.environ.get("DINEMO_CLI")
    if not path or not os.path.exists(path):
        pytest.skip("DINEMO_CLI does not name the dinemo executable (the ctest test sets it)")
    return path


def run(cli, *args):
    """Runs the CLI and returns its stdout; a failure shows its stderr."""
    done = subprocess.run([cli, *map(str, args)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done.stdout


DEG = 180.0 / math.pi


def assert_same_pose(py, cli_line):
    """Every pose field of the CLI's prediction equals the module's, bit for bit."""
    p = json.loads(cli_line)
    assert py.azimuth * DEG == p["azimuth_deg"]
    assert py.elevation * DEG == p["elevation_deg"]
    assert py.theta * DEG == p["theta_deg"]
    assert py.distance == p["distance"]
    assert py.score == p["score"]
    assert py.status == p["status"]
    assert py.iterations == p["iterations"]
    assert list(py.covariance) == p["std_deg"]


@pytest.fixture(scope="session")
def dataset(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("synth") / "ds"
    run(cli, "synth-features", "--out", out, "--count", 2, "--seed", 7, "--dim", 16, "--noise", 0.2)
    return out


@pytest.fixture(scope="session")
def cars(cli, tmp_path_factory):
    """A small SynthCars dataset: images, masks, poses, the reference CAD model and pairs."""
    out = tmp_path_factory.mktemp("cars") / "cars"
    run(cli, "synth-cars", "--out", out, "--count", 4, "--seed", 3, "--level", "L0", "--pairs", 3)
    return out


@pytest.fixture(scope="session")
def model(cli, cars, tmp_path_factory):
    """The CLI's zero-shot car mesh on `cars` with the classical extractor (2 epochs)."""
    out = tmp_path_factory.mktemp("model") / "model"
    run(cli, "train", "--dataset", cars, "--reference", cars / "reference_car.glb", "--epochs", 2, "--batch", 2,
        "--out", out)
    return out
