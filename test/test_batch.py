"""The batch integrator against the scalar simulate(): every case of a mixed batch, every method."""

import math

import numpy as np
import pytest

from parachute_sim.physics.aerodynamics import CoefficientTable
from parachute_sim.physics.batch import METHODS, simulate_batch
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
