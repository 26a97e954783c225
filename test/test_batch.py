"""The batch integrator against the scalar simulate(): every case of a mixed batch, every method."""

import math

import numpy as np
import pytest

from parachute_sim.physics.aerodynamics import CoefficientTable
from parachute_sim.physics.batch import METHODS, _compiled_enabled, simulate_batch
from parachute_sim.physics.errors import InputError
from parachute_sim.physics.model import OUTPUT_NAMES
from parachute_sim.physics.parameters import Parameters
from parachute_sim.physics.simulator import simulate

#: A mixed batch: the three porosities (interleaved), loads, line lengths, gamma0 of both signs,
#: omega0, a light apparent mass, the ISA atmosphere, and runs that reach the ground.
MIXED = [
    {},
    {"porosity": 0.0, "gamma0": 0.5},
    {"line_length": 5.0, "load_mass": 140.0, "gamma0": 0.5},
    {"porosity": 0.042, "line_length": 15.0, "load_mass": 60.0, "gamma0": 0.05},
    {"porosity": 0.096, "apparent_mass": 25.0, "gamma0": 0.4},
    {"atmosphere": "isa", "altitude": 8000.0, "line_length": 5.0, "gamma0": 0.4, "porosity": 0.0},
    {"altitude": 200.0},                                                    # ground at ~24 s
    {"atmosphere": "isa", "altitude": 300.0, "porosity": 0.042},            # ground at ~37 s
    {"altitude": 100.0, "gamma0": -0.3, "omega0": 0.1, "porosity": 0.0},    # ground at ~12 s
]
DURATION, OUTPUT_DT = 60.0, 0.1


@pytest.fixture(scope="module")
def params():
    return [Parameters.create(c) for c in MIXED]


@pytest.fixture(scope="module")
def references(params):
    return [simulate(p, DURATION, OUTPUT_DT) for p in params]


@pytest.fixture(scope="module", params=METHODS)
def batch(request, params):
    return simulate_batch(params, DURATION, OUTPUT_DT, method=request.param)


def test_every_case_matches_simulate(batch, references):
    """gamma within 1e-6 rad of the adaptive reference (DOP853, rtol 1e-10) over 60 s, and every
    output quantity close; same rows, same times, same ground contact."""
    assert len(batch) == len(references)
    for i, (ref, res) in enumerate(zip(references, batch.results())):
        assert res.table.shape == ref.table.shape, MIXED[i]
        assert np.max(np.abs(res["gamma"] - ref["gamma"])) < 1e-6, MIXED[i]
        np.testing.assert_allclose(res.table[:-1, 0], ref.table[:-1, 0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(res.table, ref.table, rtol=0, atol=1e-4, err_msg=str(MIXED[i]))
        if ref.ground_contact is None:
            assert res.ground_contact is None
        else:
            assert res.ground_contact == pytest.approx(ref.ground_contact, abs=1e-6)
            assert res["t"][-1] == res.ground_contact
            # the last row is at the ground: altitude - x' = 0
            assert res.params.altitude - res["x"][-1] == pytest.approx(0.0, abs=1e-6)


def test_ground_contact_cases_leave_the_batch(batch):
    contact = batch.ground_contact
    assert np.isnan(contact[:6]).all() and np.isfinite(contact[6:]).all()
    g = batch.column("gamma")
    assert g.shape == (len(MIXED), len(batch.t))
    for i in range(6, len(MIXED)):
        after = batch.t >= contact[i]
        assert np.isnan(g[i, after]).all() and np.isfinite(g[i, ~after]).all()
    arr = batch.array()
    assert arr.shape == (len(MIXED), len(batch.t), len(OUTPUT_NAMES))
    assert np.isfinite(arr[0]).all()


@pytest.mark.parametrize("model, method", [("planar", m) for m in METHODS]
                         + [("spatial", "rk4"), ("point_mass", "rk4")])
def test_a_case_that_starts_on_the_ground_lands_at_its_start(model, method):
    cases = [Parameters.create(altitude=0.0, model=model), Parameters.create(altitude=10.0, model=model)]
    b = simulate_batch(cases, 5.0, 0.1, method=method)
    alone = simulate(cases[0], 5.0, 0.1, method="rk4")
    assert b.ground_contact[0] == 0.0 == alone.ground_contact and b.ground_contact[1] > 1.0
    np.testing.assert_array_equal(b.result(0).table, alone.table)    # one row, at t = 0
    assert np.isnan(b.states[0, 1:]).all()


def test_rk4_equals_the_node_stepper(params):
    """The batch RK4 does the node's arithmetic: same steps, same results to rounding."""
    subset = [p for p in params if p.altitude > 1000.0 or p.atmosphere == "constant"][:4]
    b = simulate_batch(subset, 20.0, 0.1, method="rk4", integration_step=0.02)
    for p, res in zip(subset, b.results()):
        ref = simulate(p, 20.0, 0.1, method="rk4", integration_step=0.02)
        np.testing.assert_allclose(res.table, ref.table, rtol=0, atol=1e-10)


def test_table_override_and_user_file(tmp_path):
    """A table built in memory (tables=) gives the run of the same table loaded from a file."""
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
    from reconstruct_coefficients import ALPHA_DEG, coefficients
    alpha = np.radians(ALPHA_DEG)
    C_D, C_L, C_M_C = coefficients(0.8, 0.5, 1.5, 0.6, alpha)
    C_L[0] = 0.0
    table = CoefficientTable(alpha=alpha, C_D=C_D, C_L=C_L, C_M_C=C_M_C, source="memory")
    path = tmp_path / "table.csv"
    path.write_text("alpha,C_D,C_L,C_M_C\n" + "".join(
        f"{float(a)!r},{float(d)!r},{float(lift)!r},{float(m)!r}\n"
        for a, d, lift, m in zip(alpha, C_D, C_L, C_M_C)))
    shipped = Parameters.create()
    user = Parameters.create(coefficients_file=str(path))
    b = simulate_batch([shipped, shipped, user], 30.0, 0.1, tables=[None, table, None])
    ref_shipped, ref_user = simulate(shipped, 30.0, 0.1), simulate(user, 30.0, 0.1)
    assert np.max(np.abs(b[0]["gamma"] - ref_shipped["gamma"])) < 1e-6
    assert np.max(np.abs(b[1]["gamma"] - ref_user["gamma"])) < 1e-6
    assert np.max(np.abs(b[2]["gamma"] - ref_user["gamma"])) < 1e-6
    assert np.max(np.abs(b[1]["gamma"] - b[0]["gamma"])) > 1e-2      # the override took effect


def test_progress_is_reported():
    seen = []
    simulate_batch([Parameters.create()], 1.0, 0.1, progress=seen.append)
    assert seen == sorted(seen) and seen[-1] == pytest.approx(1.0) and len(seen) == 10


@pytest.mark.parametrize("kwargs, message", [
    ({"params_list": []}, "at least one"),
    ({"params_list": [{"load_mass": 100}]}, "list of Parameters"),
    ({"method": "euler"}, "method"),
    ({"duration": -1.0}, "duration"),
    ({"output_dt": 0.0}, "output_dt"),
    ({"integration_step": math.nan}, "integration_step"),
    ({"tables": [None, None]}, "one entry per case"),
])
def test_bad_input(kwargs, message):
    args = {"params_list": [Parameters.create()], "duration": 1.0, **kwargs}
    with pytest.raises(InputError, match=message):
        simulate_batch(**args)


# -- 'rk4' as simulate(method='rk4') flies it: the same bits, with wind and scenarios ----------------

WINDY = [
    {"turbulence": "moderate", "turbulence_seed": 3, "wind_speed": 4.0},
    {"wind_speed": 6.0, "wind_profile": "power_law", "wind_vertical": -0.5, "gamma0": 0.3},
    {"turbulence": "severe", "turbulence_seed": 7, "altitude": 120.0, "porosity": 0.042},  # ground
    {"atmosphere": "isa", "altitude": 200.0, "wind_speed": 3.0, "wind_profile": "power_law"},
]


def _scenario(*events):
    from parachute_sim.physics.scenario import Scenario, ScenarioEvent
    return Scenario(events=tuple(ScenarioEvent(t, kind, values) for t, kind, values in events))


GUSTS = _scenario((1.0, "wind_gust", {"amplitude": 3.0, "duration": 4.0, "direction": "horizontal"}),
                  (2.51, "wind_gust", {"amplitude": -2.0, "duration": 3.0, "direction": "vertical"}))
TIMELINE = _scenario((2.0, "kick", {"delta_gamma": 0.2, "delta_omega": 0.05}),
                     (5.005, "wind_gust", {"amplitude": 3.0, "duration": 4.0, "direction": "horizontal"}),
                     (9.0, "set", {"load_mass": 120.0, "turbulence": "light"}),
                     (12.0, "reset", {}))


def _assert_same_as_simulate(batch, params, scenarios, duration, output_dt=0.1, step=0.02):
    for i, (p, res) in enumerate(zip(params, batch.results())):
        ref = simulate(p, duration, output_dt, method="rk4", integration_step=step,
                       scenario=scenarios[i])
        assert res.table.shape == ref.table.shape, i
        assert (res.table == ref.table).all(), i                       # bit for bit
        assert res.ground_contact == ref.ground_contact, i


@pytest.mark.parametrize("scenario", [None, GUSTS, TIMELINE])
def test_rk4_is_simulate_rk4_bit_for_bit(scenario):
    """Turbulence, a power-law wind, gusts and a scenario (one for all): every case == simulate."""
    if scenario is None and not _compiled_enabled():
        pytest.skip("without the compiled kernel 'rk4' without events is the numpy path")
    params = [Parameters.create(c) for c in WINDY]
    batch = simulate_batch(params, 30.0, 0.1, method="rk4", scenarios=scenario)
    _assert_same_as_simulate(batch, params, [scenario] * len(params), 30.0)
    assert np.isfinite(batch.ground_contact[2]) and np.isnan(batch.ground_contact[:2]).all()


def test_rk4_scenario_per_case_and_uneven_output_step():
    """A list of scenarios, one per case (None: no events); output every 0.05 s on steps of 0.01 s."""
    params = [Parameters.create(c) for c in WINDY[:3]] + [Parameters.create()]
    scenarios = [TIMELINE, None, GUSTS, _scenario((0.0, "kick", {"delta_gamma": 0.3,
                                                                  "delta_omega": 0.0}))]
    batch = simulate_batch(params, 15.0, 0.05, method="rk4", integration_step=0.01,
                           scenarios=scenarios)
    _assert_same_as_simulate(batch, params, scenarios, 15.0, 0.05, 0.01)
    g = batch.column("gamma")
    assert abs(g[3, 1] - g[3, 0]) > 0.1                   # the kick at t = 0 took effect
    without = simulate_batch(params, 15.0, 0.05, method="rk4", integration_step=0.01)
    assert np.max(np.abs(without.column("gamma")[0] - g[0])) > 0.01     # the timeline did


def test_rk4_compiled_and_numpy_contract():
    """The compiled 'rk4' keeps the output contract: t, states, NaN after contact, contact rows."""
    params = [Parameters.create(c) for c in MIXED]
    batch = simulate_batch(params, 30.0, 0.1, method="rk4")
    assert batch.states.shape == (len(MIXED), len(batch.t), 6)
    for i, res in enumerate(batch.results()):
        n = len(res.table) - (res.ground_contact is not None)
        np.testing.assert_array_equal(batch.states[i, :n], res.table[:n][:, [2, 3, 5, 4, 8, 9]])
        assert np.isnan(batch.states[i, n:]).all()
        if res.ground_contact is not None:
            assert batch.ground_contact[i] == res.ground_contact == res["t"][-1]
            np.testing.assert_array_equal(batch.contact_states[i], res.table[-1][[2, 3, 5, 4, 8, 9]])


@pytest.mark.parametrize("scenarios, method, message", [
    ([None, None], "rk4", "one entry per case"),
    ("file.yaml", "rk4", "a Scenario or a list"),
    ([1.0], "rk4", "Scenario objects"),
    (TIMELINE, "abm6", "need method 'rk4'"),
    (TIMELINE, "dopri5", "need method 'rk4'"),
])
def test_bad_scenarios(scenarios, method, message):
    with pytest.raises(InputError, match=message):
        simulate_batch([Parameters.create()], 1.0, method=method, scenarios=scenarios)


def test_scenario_events_need_whole_steps_per_output():
    with pytest.raises(InputError, match="multiple of integration_step"):
        simulate_batch([Parameters.create()], 1.0, 0.03, method="rk4", integration_step=0.02,
                       scenarios=GUSTS)


# -- 'abm6' on the compiled kernel: the numpy path's numbers ------------------------------------------

#: Steady winds (uniform and a power law with an updraft) next to the mixed batch.
STEADY_WINDS = [{"wind_speed": 6.0, "wind_profile": "power_law", "wind_vertical": -0.5, "gamma0": 0.3},
                {"wind_speed": 3.0, "altitude": 150.0, "porosity": 0.096}]              # ground


def _numpy_batch(monkeypatch, *args, **kwargs):
    with monkeypatch.context() as m:
        m.setenv("PARACHUTE_SIM_COMPILED", "0")
        assert not _compiled_enabled()
        return simulate_batch(*args, **kwargs)


def _kernel_calls(monkeypatch) -> list:
    """The calls of the compiled 'abm6' kernel from now on (it still runs)."""
    from parachute_sim.physics import compiled
    calls, abm6 = [], compiled.CompiledBatch.abm6

    def counted(self, *args):
        calls.append(args[1:3])
        return abm6(self, *args)
    monkeypatch.setattr(compiled.CompiledBatch, "abm6", counted)
    return calls


def test_abm6_compiled_equals_the_numpy_path(monkeypatch):
    """Same steps, start-up and formulas per case: states, winds and ground contact as the numpy
    ABM6 to rounding (1e-12), on the mixed batch, steady winds and an output step of uneven steps."""
    if not _compiled_enabled():
        pytest.skip("needs the compiled kernel (numba)")
    params = [Parameters.create(c) for c in MIXED + STEADY_WINDS]
    calls = _kernel_calls(monkeypatch)
    for output_dt, step in ((0.1, 0.02), (0.25, 0.03)):
        b = simulate_batch(params, DURATION, output_dt, integration_step=step)
        assert len(calls) == 1 and calls.pop() == (1, len(b.t))         # one call, the whole run
        ref = _numpy_batch(monkeypatch, params, DURATION, output_dt, integration_step=step)
        assert b.method == ref.method == "abm6" and b.steps == ref.steps
        np.testing.assert_array_equal(np.isnan(b.states), np.isnan(ref.states))
        np.testing.assert_allclose(b.states, ref.states, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(b.winds, ref.winds, rtol=1e-12, atol=1e-12)
        contact = np.isfinite(ref.ground_contact)
        assert contact.sum() == 4
        np.testing.assert_array_equal(np.isfinite(b.ground_contact), contact)
        np.testing.assert_allclose(b.ground_contact[contact], ref.ground_contact[contact], rtol=0,
                                   atol=1e-9)
        np.testing.assert_allclose(b.contact_states[contact], ref.contact_states[contact],
                                   rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(b.contact_winds, ref.contact_winds, rtol=1e-12, atol=1e-12)
        for res, r in zip(b.results(), ref.results()):
            assert res.table.shape == r.table.shape
            np.testing.assert_allclose(res.table, r.table, rtol=1e-9, atol=1e-9)


def test_abm6_with_turbulence_is_the_numpy_path(monkeypatch):
    """Turbulence (its samples drawn from each case's state) stays on the numpy ABM6: the same bits."""
    params = [Parameters.create(c) for c in WINDY] + [Parameters.create()]
    calls = _kernel_calls(monkeypatch)
    b = simulate_batch(params, 20.0, 0.1)
    assert not calls
    ref = _numpy_batch(monkeypatch, params, 20.0, 0.1)
    np.testing.assert_array_equal(b.states, ref.states)
    np.testing.assert_array_equal(b.ground_contact, ref.ground_contact)
    assert b.evaluations == ref.evaluations


def test_abm6_progress_in_pieces(monkeypatch):
    """The compiled 'abm6' reports each output instant (in pieces of the run) and ends at 1."""
    if not _compiled_enabled():
        pytest.skip("needs the compiled kernel (numba)")
    calls = _kernel_calls(monkeypatch)
    seen = []
    b = simulate_batch([Parameters.create(), Parameters.create(gamma0=0.3)], 30.0, 0.1,
                       progress=seen.append)
    assert len(seen) == 300 and seen == sorted(seen) and seen[-1] == pytest.approx(1.0)
    assert len(calls) == 100 and calls[0][0] == 1 and calls[-1][1] == 301
    assert all(a[1] == b[0] for a, b in zip(calls, calls[1:]))        # pieces in a row
    np.testing.assert_array_equal(b.states, simulate_batch(b.params, 30.0, 0.1).states)
