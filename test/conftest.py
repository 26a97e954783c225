"""Shared fixtures: the repository paths and a runner for the command line."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# The ROS wheels install share/<pkg> into the virtual environment: let the ament index find it.
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)


def run_cli(*args, timeout=120, **kw):
    """Run ``parachute-sim`` as a separate process (python -m parachute_sim.cli)."""
    return subprocess.run([sys.executable, "-m", "parachute_sim.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, cwd=kw.pop("cwd", REPO),
                          env={**os.environ, **kw.pop("env", {})}, **kw)


@pytest.fixture
def cli():
    return run_cli
