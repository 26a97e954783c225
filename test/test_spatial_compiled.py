"""The compiled backend of the spatial model (numba): the same steps as the Python step, bit for
bit, and a look-ahead whose periods are those the Simulator takes."""

import math

import numpy as np
import pytest

from parachute_sim.physics import compiled
from parachute_sim.physics.parameters import Parameters
from parachute_sim.physics.simulator import Simulator, simulate
from parachute_sim.physics.spatial import SpatialAirState, SpatialModel, wind_axes
from parachute_sim.physics.wind import Gust

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")

VALUES = {"model": "spatial", "porosity": 0.042, "wind_speed": 3.0, "wind_direction": 200.0,
          "wind_profile": "power_law", "azimuth0": 0.5, "omega0": 0.3, "omega0_vertical": 0.4,
          "atmosphere": "isa", "altitude": 300.0}


def test_the_compiled_steps_are_the_python_steps():
    """From the same states, with a horizontal and a vertical gust: the compiled advance and the
    Python fixed step (spatial.rk4, the quaternion renormalised) give the same numbers."""
    sim = Simulator(Parameters.create(VALUES))
    assert sim.model.compiled is not None
    sim.add_wind_gust(2.0, 3.0)
    sim.air.add_gust(Gust(1.0, 2.0, -1.5, "vertical"))
    python_step = sim.model.fixed_step()
    y, t, h = sim.state, 0.0, 0.02
    for _ in range(300):
        args = (sim.air.steady, sim.air.gust_table, sim.air.prepare_step(t, h, y))
        expected = python_step(y, h, args, t)
        z, k, previous, _ = sim.model.compiled.advance(t, y, h, 1, sim.air)
        assert (k, previous) == (1, y)
        assert z == expected
        y, t = z, t + h


def test_a_compiled_flight_is_the_python_flight(monkeypatch):
    params = Parameters.create(VALUES, altitude=60.0)
    fast = Simulator(params, 0.02)
    assert fast.model.compiled is not None
    monkeypatch.setenv("PARACHUTE_SIM_COMPILED", "0")        # the documented switch
    python = Simulator(params, 0.02)
    assert python.model.compiled is None
    for sim in (python, fast):
        sim.add_wind_gust(3.0, 2.0)
        while sim.ground_contact is None:
            sim.step(0.1)
    assert fast.ground_contact == python.ground_contact is not None
    assert fast.state == python.state


def test_the_look_ahead_periods_are_the_simulator_periods():
    sim = Simulator(Parameters.create(VALUES, altitude=40.0))
    sim.add_wind_gust(2.0, 1.0)
    times, states, rows = sim.run_ahead(0.1, 200, 50.0, 10.0)
    assert 20 < len(times) < 200                    # stops before the period reaching the ground
    for t, state, row in zip(times, states, rows, strict=True):
        sim.step(0.1)
        assert (sim.t, list(sim.state)) == (t, state)
        assert tuple(row) == sim.model.output_row(sim.t, sim.state)
    sim.step(0.1)
    assert sim.ground_contact is not None
    # the limits: a state beyond them ends the look-ahead before it
    sim = Simulator(Parameters.create(VALUES))
    assert sim.run_ahead(0.1, 5, 1.0, 10.0)[0] == []
    assert len(sim.run_ahead(0.1, 5, 50.0, 10.0)[0]) == 5


LEVELS = ("light", "moderate", "severe")


def _python_and_compiled(monkeypatch, params, dt=0.02):
    """Two simulators of ``params``: one on the Python step (PARACHUTE_SIM_COMPILED=0), one
    compiled."""
    fast = Simulator(params, dt)
    assert fast.model.compiled is not None
    with monkeypatch.context() as m:
        m.setenv("PARACHUTE_SIM_COMPILED", "0")
        python = Simulator(params, dt)
        assert python.model.compiled is None        # decided (once) here
    return python, fast


@pytest.mark.parametrize("level", LEVELS)
def test_the_compiled_steps_with_turbulence_are_the_python_steps(level, monkeypatch):
    """Step by step from the same states, with turbulence and a gust: the compiled advance
    generates the same samples (u, w and the lateral v) and takes the same step as the air's
    prepare_step and the Python fixed step."""
    params = Parameters.create(VALUES, turbulence=level, turbulence_seed=11)
    python, fast = _python_and_compiled(monkeypatch, params)
    assert isinstance(fast.air, SpatialAirState) and fast.air.turbulence is not None
    for sim in (python, fast):
        sim.add_wind_gust(2.0, 3.0)
    python_step = python.model.fixed_step()
    y, t, h = python.state, 0.0, 0.02
    lateral = set()
    for _ in range(300):
        interval = python.air.prepare_step(t, h, y)
        expected = python_step(y, h, (python.air.steady, python.air.gust_table, interval), t)
        z, k, previous, fast_interval = fast.model.compiled.advance(t, y, h, 1, fast.air)
        assert (k, previous, fast_interval) == (1, y, interval)
        assert z == expected
        assert fast.air.segment() == python.air.segment()
        lateral.add(interval[7])
        y, t = z, t + h
    assert len(lateral) > 100                        # the lateral component is there and varies


@pytest.mark.parametrize("level", LEVELS)
def test_a_compiled_turbulent_flight_is_the_python_flight(level, monkeypatch):
    """Whole flights of Simulator.step (several steps a call), a gust and a kick on the way: the
    same states, output rows and ground contact, bit for bit."""
    params = Parameters.create(VALUES, altitude=50.0, turbulence=level, turbulence_seed=3)
    python, fast = _python_and_compiled(monkeypatch, params)
    for sim in (python, fast):
        sim.add_wind_gust(3.0, 2.0)
    while python.ground_contact is None:
        for sim in (python, fast):
            if abs(sim.t - 4.0) < 1e-9:
                sim.apply_gust(0.2, 0.1, azimuth=1.0)
            sim.step(0.1)
        assert (fast.t, fast.state) == (python.t, python.state)
        assert fast.model.output_row(fast.t, fast.state) == python.model.output_row(
            python.t, python.state)
    assert fast.ground_contact == python.ground_contact is not None
    assert fast.state == python.state


def test_the_turbulent_look_ahead_periods_are_the_python_periods(monkeypatch):
    """run_ahead with turbulence leaves the air as it was; taking its periods (take, with and
    without settling at once) brings the air to them, so that stepping on goes on as the Python
    flight does."""
    params = Parameters.create(VALUES, altitude=60.0, turbulence="moderate", turbulence_seed=5)
    python, fast = _python_and_compiled(monkeypatch, params)
    for sim in (python, fast):
        sim.add_wind_gust(2.0, 1.0)
    before = (fast.air.segment(), fast.air.run_v.tolist(), fast.air.lateral_stream.state.tolist())
    times, states, rows = fast.run_ahead(0.1, 40, 50.0, 10.0)
    assert len(times) == 40
    assert before == (fast.air.segment(), fast.air.run_v.tolist(),
                      fast.air.lateral_stream.state.tolist())
    for j, (t, state, row) in enumerate(zip(times, states, rows, strict=True)):
        python.step(0.1)
        assert (python.t, list(python.state)) == (t, state)
        assert tuple(row) == python.model.output_row(python.t, python.state)
        fast.take(t, tuple(state), settle=j % 2 == 0)
    fast.settle()
    assert fast.air.segment() == python.air.segment()
    while python.ground_contact is None:              # on from the periods taken: the same flight
        for sim in (python, fast):
            sim.step(0.1)
        assert (fast.t, fast.state) == (python.t, python.state)
    assert fast.ground_contact == python.ground_contact is not None
    # a look-ahead stops before the period reaching the ground, as without turbulence
    sim = Simulator(Parameters.create(VALUES, altitude=30.0, turbulence="severe"))
    times, _, _ = sim.run_ahead(0.1, 400, 50.0, 10.0)
    assert 20 < len(times) < 400
    for t in times:
        sim.step(0.1)
        assert sim.t == t
    sim.step(0.1)
    assert sim.ground_contact is not None


@pytest.mark.parametrize("lateral", [True, False])
def test_a_compiled_rk4_simulation_with_turbulence_is_the_python_one(lateral, monkeypatch):
    """simulate(method='rk4') with turbulence: compiled and Python give the same table; without
    the lateral component (SpatialModel.lateral_turbulence False) v stays 0 in both."""
    params = Parameters.create(VALUES, altitude=40.0, turbulence="moderate", turbulence_seed=2)
    monkeypatch.setattr(SpatialModel, "lateral_turbulence", lateral)
    fast = simulate(params, 30.0, 0.1, method="rk4")
    monkeypatch.setenv("PARACHUTE_SIM_COMPILED", "0")
    python = simulate(params, 30.0, 0.1, method="rk4")
    np.testing.assert_array_equal(fast.table, python.table)
    assert fast.ground_contact == python.ground_contact is not None
    east, north = wind_axes(params.wind_direction)[1]           # the lateral axis
    v = fast["w_east"] * east + fast["w_north"] * north
    assert (np.max(np.abs(v)) > 0.1) if lateral else (np.max(np.abs(v)) < 1e-12)


def test_a_batch_flies_compiled_spatial_cases_as_simulate_does():
    from parachute_sim.physics.batch import simulate_batch
    cases = [Parameters.create(VALUES, altitude=30.0, gamma0=g) for g in (0.1, -0.3)]
    for params, result in zip(cases, simulate_batch(cases, 10.0, 0.1, method="rk4"), strict=True):
        reference = simulate(params, 10.0, 0.1, method="rk4")
        np.testing.assert_array_equal(result.table, reference.table)
        assert result.ground_contact == reference.ground_contact
        assert math.isfinite(result.ground_contact)
