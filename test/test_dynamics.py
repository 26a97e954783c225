"""The equations of motion against an independent earth-frame formulation and physical limits."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.special import ellipk

from parachute_sim.physics.aerodynamics import CoefficientTable
from parachute_sim.physics.errors import InputError
from parachute_sim.physics.model import ParachuteModel, kick
from parachute_sim.physics.parameters import RHO0, Parameters
from parachute_sim.physics.simulator import Simulator, rk4_step, simulate


def earth_frame_rhs(params: Parameters, table: CoefficientTable):
    """Newton-Euler written in the earth frame with (x', y', gamma) as coordinates, in still air
    (:func:`test_wind_dynamics.earth_frame_rhs_with_wind`).

    Shares nothing with the body-frame derivation but the report's definitions: canopy position
    (A.24, A.25), the angle of attack alpha_c = gamma - beta_c with beta_c the angle of the canopy
    velocity from the vertical, drag against the velocity, lift normal to it (turned from the drag
    by +90 deg in the sense of increasing gamma, as in (A.8)), and C_M positive restoring.
    """
    from test_wind_dynamics import Air, earth_frame_rhs_with_wind
    return earth_frame_rhs_with_wind(params, table, Air())


def body_to_earth(state):
    v_x, v_y, omega, gamma, x, y = state
    return [x, y, gamma, v_x * math.cos(gamma) - v_y * math.sin(gamma),
            -v_x * math.sin(gamma) - v_y * math.cos(gamma), omega]


@pytest.mark.parametrize("porosity", [0.0, 0.042, 0.096])
def test_body_frame_equals_earth_frame_newton_euler(porosity):
    params = Parameters.create(porosity=porosity, gamma0=0.4, omega0=0.1)
    model = ParachuteModel(params)
    t_eval = np.linspace(0.0, 30.0, 301)
    body = solve_ivp(model.derivatives, (0, 30), np.array(model.initial_state()), method="DOP853",
                     rtol=1e-13, atol=1e-13, t_eval=t_eval)
    earth = solve_ivp(earth_frame_rhs(params, model.table), (0, 30),
                      np.array(body_to_earth(model.initial_state())), method="DOP853",
                      rtol=1e-13, atol=1e-13, t_eval=t_eval)
    mapped = np.array([body_to_earth(s) for s in body.y.T])
    # The two formulations are the same physics, so they differ only by integration error: at
    # rtol = atol = 1e-13 over 30 s that is ~1e-9 rad in gamma, ~1e-8 m/s in velocity, ~3e-8 m in
    # position (it shrinks with the tolerance); the bounds below are a few times that.
    assert np.max(np.abs(mapped[:, 2] - earth.y[2])) < 1e-8          # gamma, rad
    assert np.max(np.abs(mapped[:, 5] - earth.y[5])) < 1e-8          # omega, rad/s
    assert np.max(np.abs(mapped[:, 0:2] - earth.y[0:2].T)) < 1e-6     # position, m
    assert np.max(np.abs(mapped[:, 3:5] - earth.y[3:5].T)) < 5e-8     # velocity, m/s
    assert np.ptp(earth.y[2]) > 0.1                                    # it did oscillate


@pytest.mark.parametrize("porosity", [0.0, 0.042, 0.096])
def test_steady_descent_is_an_exact_equilibrium(porosity):
    model = ParachuteModel(Parameters.create(porosity=porosity))
    y0 = model.steady_state()
    d = model.rhs(y0)
    assert d[0:4] == pytest.approx([0, 0, 0, 0], abs=1e-12)
    assert d[4] == pytest.approx(model.steady_descent_velocity(), rel=1e-15)
    v0 = math.sqrt(2 * 100.0 * 9.81 / (1.225 * math.pi * 9.0 * model.table.C_D0))
    assert model.steady_descent_velocity() == pytest.approx(v0, rel=1e-12)


def no_air(m_c: float, **kw):
    """Parameters with (almost) no air but apparent mass ``m_c`` (kg), bypassing range checks on
    purpose (the apparent mass scales with density, so it is given at rho0 accordingly)."""
    rho = 1e-14
    return dataclasses.replace(Parameters.create(**kw), air_density=rho, apparent_mass=m_c * RHO0 / rho)


@pytest.mark.parametrize("theta0", [0.05, 0.5, 1.0])
def test_pendulum_limit_point_canopy_without_air(theta0):
    """No aerodynamic force, point-mass canopy: the load is an exact pendulum of length s about the
    centre of mass (T = 4 K(sin(theta0/2)) sqrt(s/g) for any m_c)."""
    params = no_air(100.0, inertia_radius_sq=0.0)
    model = ParachuteModel(params)
    state = (0.0, 0.0, 0.0, theta0, 0.0, 0.0)
    t_end = 40.0
    sol = solve_ivp(model.derivatives, (0, t_end), np.array(state), method="DOP853",
                    rtol=1e-12, atol=1e-12, dense_output=True)
    t = np.linspace(0, t_end, 400001)
    gamma = sol.sol(t)[3]
    up = np.where((gamma[:-1] < 0) & (gamma[1:] >= 0))[0]
    crossings = t[up] - gamma[up] * (t[up + 1] - t[up]) / (gamma[up + 1] - gamma[up])
    period = np.mean(np.diff(crossings))
    exact = 4 * ellipk(math.sin(theta0 / 2) ** 2) * math.sqrt(params.line_length / params.gravity)
    assert period == pytest.approx(exact, rel=1e-6)


def test_energy_is_conserved_without_air():
    params = no_air(150.0, inertia_radius_sq=0.344)
    model = ParachuteModel(params)
    m_l, m_c, s, g = 100.0, 150.0, params.line_length, params.gravity

    def energy(st):
        v_x, v_y, omega, gamma, x, _ = st
        v_cy = v_y - s * omega
        return (0.5 * m_l * (v_x ** 2 + v_y ** 2) + 0.5 * m_c * (v_x ** 2 + v_cy ** 2)
                + 0.5 * m_c * 0.344 * omega ** 2 - m_l * g * x)
    state = (3.0, 1.0, 0.5, 0.3, 0.0, 0.0)
    e0 = energy(state)
    for _ in range(2000):
        state = rk4_step(model.rhs, state, 0.005)
    assert energy(state) == pytest.approx(e0, abs=1e-6 * (abs(e0) + m_l * g * abs(state[4])))
    assert abs(state[4]) > 10.0            # it fell


def test_kick_rotates_about_the_load_point_keeping_earth_velocity():
    model = ParachuteModel(Parameters.create())
    state = model.initial_state()
    for _ in range(137):
        state = rk4_step(model.rhs, state, 0.01)
    kicked = kick(state, 0.2, 0.05)
    before, after = body_to_earth(state), body_to_earth(kicked)
    assert after[0:2] == pytest.approx(before[0:2], abs=1e-15)          # load position
    assert after[3:5] == pytest.approx(before[3:5], abs=1e-12)          # earth velocity
    assert after[2] == pytest.approx(before[2] + 0.2, abs=1e-15)        # gamma
    assert after[5] == pytest.approx(before[5] + 0.05, abs=1e-15)       # omega


def test_initial_state_is_the_reports():
    model = ParachuteModel(Parameters.create(gamma0=0.25))
    v0 = model.steady_descent_velocity()
    out = model.outputs(0.0, [model.initial_state()])[0]
    t, v, v_x, v_y, gamma, omega, beta, alpha = out[:8]
    assert (v, gamma, omega) == pytest.approx((v0, 0.25, 0.0), abs=1e-14)
    assert beta == pytest.approx(0.0, abs=1e-14) and alpha == pytest.approx(0.25, abs=1e-14)
    assert (v_x, v_y) == pytest.approx((v0 * math.cos(0.25), -v0 * math.sin(0.25)), abs=1e-12)


def test_outputs_follow_the_algebraic_relations():
    res = simulate(Parameters.create(), duration=20.0, output_dt=0.5)
    o = {n: res[n] for n in ("v", "v_x", "v_y", "gamma", "omega", "beta", "alpha", "x", "y",
                             "v_c", "v_cy", "alpha_c", "beta_c", "x_c", "y_c")}
    s = 9.1
    assert np.allclose(o["v_cy"], o["v_y"] - s * o["omega"])
    assert np.allclose(o["v_c"], np.hypot(o["v_x"], o["v_cy"]))
    assert np.allclose(np.tan(o["alpha_c"]), -o["v_cy"] / o["v_x"])
    assert np.allclose(np.tan(o["alpha"]), -o["v_y"] / o["v_x"])
    assert np.allclose(o["beta"] + o["alpha"], o["gamma"])
    assert np.allclose(o["beta_c"] + o["alpha_c"], o["gamma"])
    assert np.allclose(o["x_c"], o["x"] - s * np.cos(o["gamma"]))
    assert np.allclose(o["y_c"], o["y"] + s * np.sin(o["gamma"]))
    # (A.15), (A.16): the trajectory integrates v cos(beta), -v sin(beta)
    dx = np.gradient(o["x"], 0.5, edge_order=2)
    assert np.allclose(dx[2:-2], (o["v"] * np.cos(o["beta"]))[2:-2], atol=0.05)
    assert res["x"][0] == 0.0 and res["y"][0] == 0.0


def test_rk4_converges_at_fourth_order_to_the_adaptive_solution():
    params = Parameters.create()
    ref = simulate(params, 20.0, 0.08, method="adaptive", rtol=1e-12, atol=1e-12)
    errors = []
    for h in (0.08, 0.04, 0.02):        # above the reference's own error (~1e-9)
        res = simulate(params, 20.0, 0.08, method="rk4", integration_step=h)
        errors.append(np.max(np.abs(res["gamma"] - ref["gamma"])))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(12.0 < r < 20.0 for r in ratios), (errors, ratios)


def test_default_fixed_step_agrees_with_adaptive_within_1e6_rad():
    params = Parameters.create()
    ref = simulate(params, 60.0, 0.1, method="adaptive")
    res = simulate(params, 60.0, 0.1, method="rk4")
    assert np.max(np.abs(res["gamma"] - ref["gamma"])) < 1e-6


def test_ground_contact_is_an_event():
    params = Parameters.create(altitude=100.0)
    adaptive = simulate(params, 60.0, 0.1)
    fixed = simulate(params, 60.0, 0.1, method="rk4")
    assert adaptive.ground_contact is not None
    assert 10.0 < adaptive.ground_contact < 14.0                    # 100 m at about 8.4 m/s
    assert fixed.ground_contact == pytest.approx(adaptive.ground_contact, abs=1e-6)
    for res in (adaptive, fixed):
        assert res["x"][-1] == pytest.approx(100.0, abs=1e-6)
        assert res["t"][-1] == pytest.approx(res.ground_contact)
        assert np.all(np.diff(res["t"]) > 0)


@pytest.mark.parametrize("model", ["planar", "spatial", "point_mass"])
@pytest.mark.parametrize("method", ["adaptive", "rk4"])
def test_a_start_on_the_ground_is_a_contact_at_its_start(model, method):
    res = simulate(Parameters.create(altitude=0.0, model=model), 5.0, 0.1, method=method)
    assert res.ground_contact == 0.0
    assert len(res.table) == 1 and res["t"][0] == 0.0        # one row: nothing flown below it


def test_ground_contact_with_varying_density_lands_at_zero_altitude():
    params = Parameters.create(altitude=300.0, atmosphere="isa", porosity=0.042)
    adaptive = simulate(params, 60.0, 0.1)
    fixed = simulate(params, 60.0, 0.1, method="rk4")
    assert fixed.ground_contact == pytest.approx(adaptive.ground_contact, abs=1e-6)
    assert fixed["x"][-1] == pytest.approx(300.0, abs=1e-6)


def test_simulator_gust_refuses_to_reach_pi_over_2():
    sim = Simulator(Parameters.create())
    before = sim.state
    with pytest.raises(ValueError, match="pi/2"):
        sim.apply_gust(1.4)
    assert sim.state == before
    sim.apply_gust(-0.5)
    assert sim.state[3] == pytest.approx(before[3] - 0.5)


def test_isa_atmosphere_scales_density_and_apparent_mass():
    params = Parameters.create(atmosphere="isa", altitude=10000.0)
    model = ParachuteModel(params)
    assert model.density(0.0) == pytest.approx(0.41351, rel=1e-4)
    assert model.density(1000.0) == pytest.approx(0.46706, rel=1e-4)     # 9 km (ICAO table)
    assert model.apparent_mass(model.density(0.0)) == pytest.approx(100 * 0.41351 / 1.225, rel=1e-4)
    res = simulate(params, 30.0, 1.0)
    v0_sea = ParachuteModel(Parameters.create()).steady_descent_velocity()
    assert res["v"][0] == pytest.approx(v0_sea * math.sqrt(1.225 / 0.41351), rel=1e-4)
    # the descent slows as the density grows
    assert res["v"][-1] < res["v"][0]


@pytest.mark.parametrize("kwargs, message", [({"duration": 0.0}, "duration"),
                                             ({"output_dt": math.inf}, "output_dt"),
                                             ({"method": "euler"}, "method"),
                                             ({"method": "rk4", "output_dt": 0.03}, "multiple")])
def test_bad_options_are_input_errors(kwargs, message):
    with pytest.raises(InputError, match=message):
        simulate(Parameters.create(), **{"duration": 1.0, **kwargs})
    with pytest.raises(InputError, match="integration_step"):
        Simulator(Parameters.create(), 0.0)
