"""One set of equations, three backends: floats, numpy arrays and numba give the same numbers."""

import math

import numpy as np
import pytest

from parachute_sim.physics import compiled, equations
from parachute_sim.physics.aerodynamics import CoefficientTable
from parachute_sim.physics.batch import _Cases
from parachute_sim.physics.model import OUTPUT_NAMES, STATE_NAMES, Model, ParachuteModel
from parachute_sim.physics.parameters import Parameters
from parachute_sim.physics.wind import NO_GUSTS

CASES = [{}, {"porosity": 0.0, "line_length": 5.0}, {"atmosphere": "isa", "altitude": 8000.0}]


def random_states(n=50, seed=3):
    """States around a swinging descent: v_x 3-12 m/s, v_y +-3 m/s, omega +-1 rad/s, gamma +-1.2
    rad, x' 0-2000 m."""
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(3, 12, n), rng.uniform(-3, 3, n), rng.uniform(-1, 1, n),
                            rng.uniform(-1.2, 1.2, n), rng.uniform(0, 2000, n),
                            rng.uniform(-50, 50, n)])


@pytest.mark.parametrize("kw", CASES)
def test_float_and_array_derivatives_agree(kw):
    params = Parameters.create(**kw)
    model = ParachuteModel(params)
    states = random_states()
    floats = np.array([model.rhs(tuple(y)) for y in states])
    cases = _Cases([params] * len(states), [model.table] * len(states))
    arrays = cases.rhs(states.T.copy()).T
    # the same arithmetic; the array path evaluates the spline through scipy and the ISA density
    # through numpy, which differ from the scalar forms by rounding only
    np.testing.assert_allclose(arrays, floats, rtol=1e-12, atol=1e-12)
    assert np.ptp(floats[:, 2]) > 0.1                          # the states do differ


@pytest.mark.skipif(not compiled.available(), reason="numba is not installed")
@pytest.mark.parametrize("kw", CASES)
def test_float_and_numba_derivatives_agree(kw):
    model = ParachuteModel(Parameters.create(**kw))
    backend = compiled.CompiledModel(model)
    args = (backend._consts, backend._knots, backend._poly, backend._steady, NO_GUSTS,
            (0.0, 1.0, 0.0, 0.0, 0.0, 0.0))
    for y in random_states():
        y = tuple(float(v) for v in y)
        assert compiled._rhs(y, args, 0.0) == pytest.approx(model.rhs(y), rel=1e-14, abs=1e-14)


def test_output_row_on_floats_equals_outputs_on_arrays():
    model = ParachuteModel(Parameters.create())
    states = random_states()
    t = np.arange(len(states)) * 0.1
    table = model.outputs(t, states)
    rows = np.array([model.output_row(float(ti), tuple(y)) for ti, y in zip(t, states)])
    # the same operations; numpy's arctan2 may differ from math.atan2 in the last bit
    np.testing.assert_allclose(table, rows, rtol=1e-15, atol=1e-15)


def test_accelerations_are_the_first_three_derivatives():
    model = ParachuteModel(Parameters.create())
    for y in random_states(5):
        v_x, v_y, omega, gamma, x, _ = y
        v_cy, v_c, alpha_c, sin_g, cos_g = equations.canopy_kinematics(v_x, v_y, omega, gamma, model.s)
        C_D, C_L, C_M_C = model.table(alpha_c)
        rho = model.density(x)
        a = equations.accelerations(v_x, v_y, omega, sin_g, cos_g, v_cy, v_c, C_D, C_L, C_M_C, rho,
                                    model.m_l, model.apparent_mass(rho), model.s, model.S,
                                    model.two_R, model.i2, model.g)
        assert a == model.rhs(tuple(y))[:3]


def test_named_columns():
    assert [equations.V_X, equations.V_Y, equations.OMEGA, equations.GAMMA, equations.X,
            equations.Y] == [STATE_NAMES.index(n) for n in ("v_x", "v_y", "omega", "gamma", "x", "y")]
    assert equations.COL == {n: OUTPUT_NAMES.index(n) for n in OUTPUT_NAMES}
    assert (equations.COL_T, equations.COL_ALPHA_C, equations.COL_Y_C) == (0, 12, 15)
    assert equations.OUTPUT_NAMES is OUTPUT_NAMES and len(equations.OUTPUT_UNITS) == 18


def test_limits_check():
    inside = (8.0, 1.0, 0.5, 0.3, 10.0, 1.0)
    assert equations.within_limits(*inside, 1e4, 1e3)
    for k, bad in [(0, 0.0), (0, 2e4), (1, -2e4), (2, 2e3), (3, 0.5 * math.pi), (4, math.nan),
                   (5, math.inf)]:
        y = list(inside)
        y[k] = bad
        assert not equations.within_limits(*y, 1e4, 1e3), (k, bad)


def test_model_interface():
    model = ParachuteModel(Parameters.create())
    assert isinstance(model, Model)
    assert model.state_names == STATE_NAMES and model.output_names == OUTPUT_NAMES
    assert model.altitude0 - model.initial_state()[model.depth_index] == model.altitude0
    assert isinstance(model.table, CoefficientTable)
