"""The compiled backend of the spatial model (numba): the same steps as the Python step, bit for
bit, and a look-ahead whose periods are those the Simulator takes."""

import math

import numpy as np
import pytest

from parachute_sim.physics import compiled
from parachute_sim.physics.parameters import Parameters
from parachute_sim.physics.simulator import Simulator, simulate
from parachute_sim.physics.spatial import SpatialModel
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


def test_turbulence_takes_the_python_path():
    assert SpatialModel(Parameters.create(VALUES, turbulence="light")).compiled is None


def test_a_batch_flies_compiled_spatial_cases_as_simulate_does():
    from parachute_sim.physics.batch import simulate_batch
    cases = [Parameters.create(VALUES, altitude=30.0, gamma0=g) for g in (0.1, -0.3)]
    for params, result in zip(cases, simulate_batch(cases, 10.0, 0.1, method="rk4"), strict=True):
        reference = simulate(params, 10.0, 0.1, method="rk4")
        np.testing.assert_array_equal(result.table, reference.table)
        assert result.ground_contact == reference.ground_contact
        assert math.isfinite(result.ground_contact)
