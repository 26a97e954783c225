"""Shared fixtures: the repository paths and a runner for the command line."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

REPO = Path(__file__).resolve().parents[1]
# The ROS wheels install share/<pkg> into the virtual environment: let the ament index find it.
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)


def run_cli(*args, timeout=120, **kw):
    """Run ``parachute-sim`` as a separate process (python -m parachute_sim.cli)."""
    return subprocess.run([sys.executable, "-m", "parachute_sim.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, cwd=kw.pop("cwd", REPO),
                          env={**os.environ, **kw.pop("env", {})}, **kw)


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels():
    """Compile the numba kernels (or load them from numba's cache) once, before any test: in a
    clean clone the first compile of the spatial kernels takes about two minutes, which a test
    that runs the command line (with its timeout) must not pay."""
    from parachute_sim.physics.parameters import Parameters
    from parachute_sim.physics.simulator import model_of
    from parachute_sim.ros import cdr
    for model in ("planar", "spatial"):
        model_of(Parameters.create(model=model)).compiled
    cdr.load_kernels()


@pytest.fixture
def cli():
    return run_cli


@pytest.fixture
def ros_client():
    """An rclpy client node in the test process (own context), closed afterwards."""
    from ros_helpers import RosClient
    client = RosClient()
    yield client
    client.close()


@pytest.fixture
def start_node(tmp_path):
    """Start ``parachute_sim_node`` processes; every one is stopped at the end of the test."""
    from ros_helpers import NodeProcess
    procs = []

    def start(*ros_args, record_path="default", **kw):
        if record_path == "default":
            record_path = tmp_path / f"run{len(procs)}.mcap"
        p = NodeProcess(*ros_args, record_path=record_path, cwd=kw.pop("cwd", tmp_path), **kw)
        procs.append(p)
        return p
    yield start
    for p in procs:
        p.stop()
