"""Fixtures of the Python module's tests: the CLI beside the module, and a small bag made by it."""
import os
import pathlib
import subprocess

import pytest


def run_cli(*args):
    """Runs the voxlens CLI (VOXLENS_BIN) and returns its standard output; fails on an error."""
    done = subprocess.run([os.environ["VOXLENS_BIN"], *map(str, args)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done.stdout


@pytest.fixture(scope="session")
def bag(tmp_path_factory):
    """A 128^3 synthetic bag written by `voxlens synth`."""
    path = tmp_path_factory.mktemp("bag") / "bag.vdb"
    run_cli("synth", "baggage", "--size", "128", "-o", path)
    return path


@pytest.fixture(scope="session")
def shared_data():
    return pathlib.Path(os.environ["VOXLENS_SHARED_DATA"])
