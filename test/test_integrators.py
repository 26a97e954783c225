"""The one RK4 and the one ground-contact search, on every backend."""

import math

import numpy as np
import pytest

from parachute_sim.physics.batch import simulate_batch
from parachute_sim.physics.integrators import locate_contact, rk4
from parachute_sim.physics.parameters import Parameters
from parachute_sim.physics.simulator import Simulator


def test_contact_search_finds_the_root_where_plain_regula_falsi_stalls():
    """A strongly convex height: plain regula falsi keeps one end fixed and crawls; the Illinois
    search halves the stale end's value and converges in a few evaluations."""
    calls = []

    def height(dt):
        calls.append(dt)
        return 1.0 - (dt / 0.02) ** 0.1 * 1.5          # 0 at dt = 0.02 / 1.5**10
    root = 0.02 / 1.5 ** 10
    dt = locate_contact(height, 0.02, 1.0)
    assert dt == pytest.approx(root, abs=1e-12)
    assert height(dt) <= 0.0
    assert len(calls) < 40


def test_rk4_is_fourth_order_on_floats_and_arrays():
    def rhs(y, args=None, t=0.0):                        # harmonic oscillator and a decay
        return (y[1], -y[0], -y[2], 0.0 * y[3], 1.0 + 0.0 * y[4], 0.0 * y[5])
    step = rk4(rhs)
    errors = []
    for n in (10, 20):
        y = (1.0, 0.0, 1.0, 0.0, 0.0, 0.0)
        for _ in range(n):
            y = step(y, 1.0 / n)
        errors.append(abs(y[0] - math.cos(1.0)))
    assert 14.0 < errors[0] / errors[1] < 18.0
    Y = np.array([[1.0, 2.0], [0.0, 0.0], [1.0, 1.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    Z = step(Y, np.array([0.1, 0.2]))                   # arrays of cases, a step per case
    assert Z[0][0] == step((1.0, 0.0, 1.0, 0.0, 0.0, 0.0), 0.1)[0]
    assert Z[0][1] == step((2.0, 0.0, 1.0, 0.0, 0.0, 0.0), 0.2)[0]


@pytest.mark.parametrize("kw", [{"altitude": 100.0},
                                {"altitude": 300.0, "atmosphere": "isa", "porosity": 0.042},
                                {"altitude": 150.0, "gamma0": -0.3, "omega0": 0.1, "porosity": 0.0}])
def test_simulator_and_batch_find_the_same_contact_to_1e9_s(kw):
    params = Parameters.create(**kw)
    sim = Simulator(params, 0.02)
    while sim.ground_contact is None:
        sim.step(0.1)
    batch = simulate_batch([params], 60.0, 0.1, method="rk4", integration_step=0.02)
    assert batch.ground_contact[0] == pytest.approx(sim.ground_contact, abs=1e-9)
    assert sim.altitude == pytest.approx(0.0, abs=1e-9)
    assert params.altitude - batch.contact_states[0, 4] == pytest.approx(0.0, abs=1e-9)
