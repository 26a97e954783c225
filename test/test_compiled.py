"""The compiled RK4 (numba, optional) takes the same steps as the Python one."""

import math

import numpy as np
import pytest

from parachute_sim.physics import compiled
from parachute_sim.physics.parameters import Parameters
from parachute_sim.physics.simulator import Simulator

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")


def run(params, python: bool, seconds=60.0, period=0.02, kick_at=None):
    sim = Simulator(params, 0.02)
    if python:
        sim.model._compiled = None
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


@pytest.mark.parametrize("kw, period", [(dict(), 0.02), (dict(porosity=0.0, gamma0=0.4), 0.05),
                                        (dict(atmosphere="isa", altitude=8000.0), 0.01)])
def test_run_ahead_is_what_step_would_take(kw, period):
    """The node's look-ahead: the same times, states (to the last bit) and output rows."""
    sim = Simulator(Parameters.create(**kw), 0.02)
    sim.step(period)
    sim.apply_gust(0.2, 0.05)
    times, states, rows = sim.run_ahead(period, 200, 1e4, 1e3)
    assert len(times) == len(states) == len(rows) == 200
    for t, state, row in zip(times, states, rows):
        sim.step(period)
        assert t == sim.t and tuple(state) == sim.state
        assert row == list(sim.model.output_row(sim.t, sim.state))          # the same bits


def test_run_ahead_stops_before_ground_contact_and_outside_the_limits():
    sim = Simulator(Parameters.create(altitude=20.0), 0.02)
    t0, state0 = sim.t, sim.state
    times, states, _ = sim.run_ahead(0.02, 1000, 1e4, 1e3)
    assert (sim.t, sim.state) == (t0, state0)                    # the simulator is unchanged
    k = len(times)
    for _ in range(k):
        sim.step(0.02)
    assert sim.ground_contact is None and tuple(states[-1]) == sim.state
    sim.step(0.02)                                               # the next period reaches the
    assert sim.ground_contact is not None                        # ground: step() takes it
    assert sim.run_ahead(0.02, 10, 1e4, 1e3) is None
    sim = Simulator(Parameters.create(gamma0=0.5), 0.02)
    assert sim.run_ahead(0.02, 10, 1e4, 1e-3) == ([], [], [])     # |omega| > 1e-3 at once
    _, states, _ = sim.run_ahead(0.02, 500, 1e4, 0.5)
    assert 0 < len(states) < 500 and all(abs(s[2]) <= 0.5 for s in states)


def test_run_ahead_keeps_to_its_budget_of_steps():
    sim = Simulator(Parameters.create(), 0.001)            # 20 steps a period of 0.02 s
    assert len(sim.run_ahead(0.02, 50, 1e4, 1e3, max_steps=200)[0]) == 10
    assert len(sim.run_ahead(0.02, 50, 1e4, 1e3, max_steps=10)[0]) == 1     # at least one
    assert len(sim.run_ahead(0.02, 50, 1e4, 1e3)[0]) == 50


def test_no_run_ahead_without_the_compiled_integrator():
    sim = Simulator(Parameters.create(), 0.02)
    sim.model._compiled = None
    assert sim.run_ahead(0.02, 10, 1e4, 1e3) is None
