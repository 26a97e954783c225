"""The command line as users and acceptance checks run it: contract columns, exit status 2 on bad input."""

import csv
import io
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from parachute_sim.physics.aerodynamics import CoefficientTable
from parachute_sim.physics.model import ParachuteModel
from parachute_sim.physics.parameters import Parameters

HEADER = "t,v,v_x,v_y,gamma,omega,beta,alpha,x,y,v_c,v_cy,alpha_c,beta_c,x_c,y_c"


def read_csv(text):
    rows = list(csv.reader(io.StringIO(text)))
    return rows[0], np.array(rows[1:], float)


def test_simulate_writes_the_contract_csv(cli, tmp_path):
    out = tmp_path / "run.csv"
    r = cli("simulate", "--duration", 60, "--output-dt", 0.1, "--csv", out)
    assert r.returncode == 0, r.stderr
    header, data = read_csv(out.read_text())
    assert ",".join(header) == HEADER
    assert data.shape == (601, 16)
    assert np.allclose(data[:, 0], np.arange(601) * 0.1)
    assert data[0, 8] == 0.0 and data[0, 9] == 0.0          # x, y start at 0
    assert data[0, 4] == 0.25                               # gamma0


def test_simulate_matches_an_independent_integration(cli, tmp_path):
    out = tmp_path / "run.csv"
    r = cli("simulate", "--duration", 60, "--output-dt", 0.1, "--csv", out,
            "-p", "porosity=0.042", "-p", "load_mass=120")
    assert r.returncode == 0, r.stderr
    _, data = read_csv(out.read_text())
    model = ParachuteModel(Parameters.create(porosity=0.042, load_mass=120))
    ref = solve_ivp(model.derivatives, (0, 60), np.array(model.initial_state()), method="RK45",
                    rtol=1e-12, atol=1e-12, t_eval=data[:, 0])
    assert np.max(np.abs(ref.y[3] - data[:, 4])) < 1e-6


def test_simulate_to_stdout_with_rk4(cli):
    r = cli("simulate", "--duration", 1, "--output-dt", 0.5, "--method", "rk4")
    assert r.returncode == 0, r.stderr
    header, data = read_csv(r.stdout)
    assert ",".join(header) == HEADER and data.shape == (3, 16)


def test_coefficients_csv(cli, tmp_path):
    out = tmp_path / "c.csv"
    r = cli("coefficients", "--alpha-step", 0.01, "--csv", out, "-p", "line_length=5")
    assert r.returncode == 0, r.stderr
    header, data = read_csv(out.read_text())
    assert header == ["alpha", "C_D", "C_L", "C_M"]
    alpha = data[:, 0]
    assert alpha[0] == pytest.approx(-1.57) and alpha[-1] == pytest.approx(1.57)
    assert np.allclose(np.diff(alpha), 0.01)
    mid = len(alpha) // 2
    assert alpha[mid] == 0.0
    assert np.allclose(data[:, 1], data[::-1, 1])       # C_D even
    assert np.allclose(data[:, 2], -data[::-1, 2])      # C_L odd
    assert np.allclose(data[:, 3], -data[::-1, 3])      # C_M odd
    # C_M about the load point for s = 5 m: C_M_C + s/2R (C_D sin a - C_L cos a)
    a, C_D, C_L, C_M = data[mid + 20]
    C_M_C = float(CoefficientTable.shipped(0.096).evaluate(a)[2])
    assert C_M == pytest.approx(C_M_C + 5 / 6 * (C_D * math.sin(a) - C_L * math.cos(a)), abs=1e-9)


@pytest.mark.parametrize("args, names", [
    (["simulate", "-p", "bogus=1"], "'bogus'"),
    (["simulate", "-p", "load_mass=abc"], "'load_mass'"),
    (["simulate", "-p", "load_mass=-5"], "'load_mass'"),
    (["simulate", "-p", "line_length=nan"], "'line_length'"),
    (["simulate", "-p", "line_length=inf"], "'line_length'"),
    (["simulate", "-p", "porosity=0.05"], "'porosity'"),
    (["simulate", "-p", "atmosphere=mars"], "'atmosphere'"),
    (["simulate", "-p", "gamma0=2"], "'gamma0'"),
    (["simulate", "-p", "coefficients_file=/no/such/file.csv"], "'coefficients_file'"),
    (["simulate", "-p", "load_mass"], "load_mass"),
    (["simulate", "--duration", "-1"], "--duration"),
    (["simulate", "--duration", "nan"], "--duration"),
    (["simulate", "--output-dt", "x"], "--output-dt"),
    (["simulate", "--method", "euler"], "--method"),
    (["simulate", "--csv", "/no/such/dir/run.csv"], "--csv"),
    (["coefficients", "--alpha-step", "0"], "--alpha-step"),
    (["fly"], "command"),
    ([], "command"),
])
def test_bad_input_exit_2_with_one_line(cli, args, names):
    r = cli(*args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert names in lines[0] and "Traceback" not in r.stderr
    assert r.stdout == ""


def test_malformed_user_table_names_file_and_line(cli, tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("alpha_deg,C_D,C_L,C_M_C\n0,0.8,0,0\n10,0.79,0.05,0\n5,0.7,0.1,0\n30,0.7,0.1,0\n")
    r = cli("simulate", "-p", f"coefficients_file={p}")
    assert r.returncode == 2
    assert f"{p}:4" in r.stderr and "not sorted" in r.stderr
