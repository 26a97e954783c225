"""The compiled RK4 (numba, optional) takes the same steps as the Python one."""

import math

import numpy as np
import pytest

from parachute_sim import compiled
from parachute_sim.parameters import Parameters
from parachute_sim.simulator import Simulator

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")


def run(params, python: bool, seconds=60.0, period=0.02, kick_at=None):
    sim = Simulator(params, 0.02)
    if python:
        sim.model._advance = None
    rows = []
    for k in range(int(round(seconds / period))):
        if kick_at is not None and k == kick_at:
            sim.apply_gust(0.3, 0.1)
        sim.step(period)
        rows.append((sim.t, *sim.state))
        if sim.ground_contact is not None:
            break
    return np.array(rows), sim.ground_contact


@pytest.mark.parametrize("kw", [dict(), dict(porosity=0.0, gamma0=0.4), dict(porosity=0.042),
                                dict(atmosphere="isa", altitude=8000.0),
                                dict(load_mass=60.0, line_length=5.0)])
def test_same_trajectory_as_python(kw):
    params = Parameters.create(**kw)
    a, _ = run(params, python=False, kick_at=700)
    b, _ = run(params, python=True, kick_at=700)
    assert a.shape == b.shape
    assert np.max(np.abs(a - b)) < 1e-11


def test_same_ground_contact_and_substeps():
    params = Parameters.create(altitude=120.0, atmosphere="isa", porosity=0.042)
    a, ta = run(params, python=False, period=0.05)        # 3 substeps per call
    b, tb = run(params, python=True, period=0.05)
    assert ta == pytest.approx(tb, abs=1e-12) and ta is not None
    assert np.max(np.abs(a - b)) < 1e-9
    assert a[-1, 5] == pytest.approx(120.0, abs=1e-6)


def test_nan_angle_of_attack_gives_nan_not_a_crash():
    sim = Simulator(Parameters.create(), 0.02)
    sim.state = (math.nan, 0.0, 0.0, 0.1, 0.0, 0.0)
    sim.step(0.02)
    assert math.isnan(sim.state[0])
