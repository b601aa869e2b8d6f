"""Fixtures: the CLI the ctest test points at (DINEMO_CLI) and a small synthetic feature dataset
written by it, so that every comparison runs the module and the CLI on the same files."""

import os
import subprocess

import pytest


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


@pytest.fixture(scope="session")
def dataset(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("synth") / "ds"
    run(cli, "synth-features", "--out", out, "--count", 2, "--seed", 7, "--dim", 16, "--noise", 0.2)
    return out
