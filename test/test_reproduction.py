"""One test per row of REPRODUCTION.md: a statement of the report's Sections 4 and 5, the figure
measured from the studies (``parachute-sim study ...``, ``parachute-sim linearize``) and the threshold
stated in the table. The thresholds come from the report's words and were fixed before measuring.

Statements that do not hold with the shipped (reconstructed) coefficient tables are marked
``xfail(strict=True)``: they are reported, not hidden, and a table revision that makes one hold turns
its test into an unexpected pass (a failure) so that the table gets updated.

Each ``measure_*`` function returns (figure, holds); ``python test/test_reproduction.py`` prints
them all (the "measured" column of REPRODUCTION.md).
"""

import sys

import numpy as np
import pytest

from parachute_sim.analysis.linearize import analytic_jacobian, coupling, formula_period, modes
from parachute_sim.analysis.studies import LINE_LENGTHS, POROSITIES, REPORT_STUDIES, compute
from parachute_sim.physics.model import ParachuteModel
from parachute_sim.physics.parameters import Parameters

# thresholds (REPRODUCTION.md)
RATIO_2_TO_1 = (1.9, 2.1)           # R1: f_v / f_gamma
CANOPY_SWING_MAX = 0.3              # R2: max|beta_c| / max|beta|  ("small ... compared to the load")
T_AMPLITUDE_SPREAD = (0.05, 0.15)   # R5: "approximately 10 per cent"
K_AMPLITUDE_SPREAD = (0.35, 0.65)   # R6: "up to about 50 per cent"
HARDLY = 0.05                       # R7, R15: "hardly depends", "practically independent": < 5 %
PROPORTIONAL = 0.05                 # R11: T^2 / s within +-5 % of its mean
QUITE_WELL = 0.10                   # R12, R26: formula within 10 %
SCARCELY = 0.25                     # R13: k varies by at most 25 % of its mean over s = 5-15 m
USUAL_S = (7.0, 12.0)               # R14: "a flat maximum ... for the usual length" (9.1 m)
VERY_SMALL = 0.10                   # R18: load amplitude grows by at most 10 % over mu_c 0.5-2
DRIFT_MIN = 1.0                     # R23: drift velocity (m/s) from gamma0 = 0.10
NO_DRIFT_MAX = 0.2                  # R24: drift velocity (m/s) from gamma0 = 0.40
INDIFFERENT_K = 0.01                # R24: |k| (1/s) of an "almost indifferent" oscillation

TABLES_NOTE = ("does not hold with the shipped reconstructed tables (config/coefficients/README.md); "
               "see REPRODUCTION.md")


@pytest.fixture(scope="module")
def studies():
    return compute(REPORT_STUDIES)


def _increasing(values):
    return bool(np.all(np.diff(values) > 0))


def _decreasing(values):
    return bool(np.all(np.diff(values) < 0))


def _col(rows, key):
    return np.array([r[key] for r in rows], float)


def _spread(values):
    """(max - min) / mean: how much a quantity changes across a study."""
    return float((values.max() - values.min()) / values.mean())


# -- measurements ---------------------------------------------------------------------------------

def measure_R1(d):
    ratios = [r["f_v_to_f_gamma"] for r in d["time-histories"].tables["summary"]
              + d["phase-plane"].tables["summary"]]
    lo, hi = min(ratios), max(ratios)
    return (lo, hi), RATIO_2_TO_1[0] <= lo and hi <= RATIO_2_TO_1[1]


def measure_R2(d):
    x = d["time-histories"].tables["summary"][0]["beta_c_to_beta"]
    return x, x <= CANOPY_SWING_MAX


def _phase_runs(d):
    from parachute_sim.analysis.oscillations import oscillations
    return [oscillations(r["t"], r["gamma"]) for r in d["phase-plane"].runs]


def measure_R3(d):
    oscs = _phase_runs(d)
    steps = min(float(np.min(np.diff(o.period))) for o in oscs)
    std = d["phase-plane"].summary(gamma0_rad=0.25)[0]
    return (std["T1_s"], std["Tlast_s"], steps), steps > 0


def measure_R4(d):
    oscs = _phase_runs(d)
    steps = max(float(np.max(np.diff(o.damping))) for o in oscs)
    std = d["phase-plane"].summary(gamma0_rad=0.25)[0]
    return (std["k1_per_s"], std["klast_per_s"], steps), steps < 0


def measure_R5(d):
    x = float(np.max(_col(d["load"].tables["summary"], "T_spread")))
    return x, T_AMPLITUDE_SPREAD[0] <= x <= T_AMPLITUDE_SPREAD[1]


def measure_R6(d):
    x = float(np.max(_col(d["load"].tables["summary"], "k_spread")))
    return x, K_AMPLITUDE_SPREAD[0] <= x <= K_AMPLITUDE_SPREAD[1]


def measure_R7(d):
    T = _col(d["load"].tables["summary"], "T1_s")
    x = _spread(T)
    return x, x < HARDLY


def measure_R8(d):
    k = _col(d["load"].tables["summary"], "k1_per_s")
    return tuple(k), _increasing(k)


def _porosity_rows(d):
    return [d["trajectories"].summary(porosity=e, line_length_m=9.1)[0] for e in POROSITIES]


def measure_R9(d):
    rows = _porosity_rows(d)
    k, T = _col(rows, "k1_per_s"), _col(rows, "T1_s")
    return (tuple(k), tuple(T)), _increasing(k) and _decreasing(T)


def measure_R10(d):
    ok, spans = True, []
    for e in POROSITIES:
        T = _col(d["line-length"].summary(porosity=e), "T1_s")
        ok &= _increasing(T)
        spans.append((T[0], T[-1]))
    return tuple(spans), ok


def measure_R11(d):
    worst = 0.0
    for e in POROSITIES:
        q = _col(d["line-length"].summary(porosity=e), "T1_sq_per_s")
        worst = max(worst, float(np.max(np.abs(q / q.mean() - 1))))
    return worst, worst <= PROPORTIONAL


def measure_R12(d):
    r = _col(d["line-length"].tables["summary"], "T1_to_formula")
    x = float(np.max(np.abs(r - 1)))
    return (float(r.min()), float(r.max())), x <= QUITE_WELL


def measure_R13(d):
    k = _col(d["line-length"].summary(porosity=0.096), "k1_per_s")
    x = _spread(k)
    return x, x <= SCARCELY


def measure_R14(d):
    k = _col(d["line-length"].summary(porosity=0.096), "k1_per_s")
    i = int(np.argmax(k))
    s = LINE_LENGTHS[i]
    return s, 0 < i < len(k) - 1 and USUAL_S[0] <= s <= USUAL_S[1]


def measure_R15(d):
    T = _col(d["apparent-mass"].tables["summary"], "T1_s")
    x = _spread(T)
    return x, x < HARDLY


def measure_R16(d):
    k = _col(d["apparent-mass"].tables["summary"], "k1_per_s")
    return (float(k[0]), float(k[-1])), _increasing(k)


def measure_R17(d):
    b = _col(d["apparent-mass"].tables["summary"], "max_beta_c_rad")
    return (float(b[0]), float(b[-1])), _decreasing(b)


def measure_R18(d):
    b = _col(d["apparent-mass"].tables["summary"], "max_beta_rad")
    grow = float(b[-1] / b[0] - 1)
    return grow, _increasing(b) and grow <= VERY_SMALL


def _altitude(d, key):
    return _col(d["altitude"].summary(where="altitude"), key)


def measure_R19(d):
    b = _altitude(d, "max_beta_c_rad")
    return (float(b[0]), float(b[-1])), _increasing(b)


def measure_R20(d):
    k = _altitude(d, "k1_per_s")
    return (float(k[0]), float(k[-1])), _increasing(k)


def measure_R21(d):
    T = _altitude(d, "T1_s")
    return (float(T[0]), float(T[-1])), _decreasing(T)


def measure_R22(d):
    up = _altitude(d, "max_beta_c_rad")[1:]
    ground = _col(d["altitude"].summary(where="ground"), "max_beta_c_rad")[1:]
    return (float(up[-1]), float(ground[-1])), bool(np.all(up > ground))


def measure_R23(d):
    x = d["initial-conditions"].summary(gamma0_rad=0.10)[0]["drift_mps"]
    return x, abs(x) >= DRIFT_MIN


def measure_R24(d):
    from parachute_sim.analysis.oscillations import oscillations
    row = d["initial-conditions"].summary(gamma0_rad=0.40)[0]
    r = d["initial-conditions"].run("eta = 0, gamma0 = 0.40")
    k = float(np.max(np.abs(oscillations(r["t"], r["gamma"]).damping)))
    return (row["drift_mps"], k), abs(row["drift_mps"]) <= NO_DRIFT_MAX and k <= INDIFFERENT_K


def measure_R25(d=None):
    worst, lam = 0.0, []
    for e in POROSITIES:
        model = ParachuteModel(Parameters.create(porosity=e))
        J = analytic_jacobian(model)
        worst = max(worst, coupling(J))
        vel = next(m for m in modes(J, model.steady_descent_velocity()) if m.name == "velocity (v_x)")
        lam.append(vel.eigenvalue[0])
    return (worst, tuple(lam)), worst <= 1e-9 and all(x < 0 for x in lam)


def measure_R26(d=None):
    p = Parameters.create()
    model = ParachuteModel(p)
    swing = next(m for m in modes(analytic_jacobian(model), model.steady_descent_velocity())
                 if m.name == "swing")
    T_f = formula_period(p)
    return (swing.period, T_f), abs(swing.period / T_f - 1) <= QUITE_WELL


def measure_R27(d):
    rows = d["apparent-mass"].tables["summary"]
    T, k = _col(rows, "T1_s"), _col(rows, "k1_per_s")
    dT, dk = _spread(T), _spread(k)
    return (dk, dT), dk > dT


def measure_R28(d=None):
    c = [ParachuteModel(Parameters.create(porosity=e)).table.C_D0 for e in POROSITIES]
    return tuple(c), _decreasing(c)


# -- the tests ------------------------------------------------------------------------------------

def _check(name, studies):
    figure, holds = globals()[f"measure_{name}"](studies)
    assert holds, f"{name}: measured {figure}"


def xfail(reason):
    return pytest.mark.xfail(strict=True, reason=reason)


def test_R1_velocity_oscillates_at_twice_the_angle_frequency(studies):
    _check("R1", studies)


def test_R2_canopy_swings_little_compared_to_the_load(studies):
    _check("R2", studies)


def test_R3_period_grows_as_the_amplitude_falls(studies):
    _check("R3", studies)


def test_R4_damping_falls_with_the_amplitude(studies):
    _check("R4", studies)


def test_R5_period_varies_about_ten_percent_with_amplitude(studies):
    _check("R5", studies)


def test_R6_damping_varies_up_to_about_fifty_percent_with_amplitude(studies):
    _check("R6", studies)


@xfail("T varies by 7 % over 60-140 kg: " + TABLES_NOTE)
def test_R7_period_hardly_depends_on_the_load(studies):
    _check("R7", studies)


def test_R8_bigger_load_stronger_damping(studies):
    _check("R8", studies)


def test_R9_more_porosity_more_damping_shorter_period(studies):
    _check("R9", studies)


def test_R10_period_grows_with_line_length(studies):
    _check("R10", studies)


def test_R11_period_squared_proportional_to_line_length(studies):
    _check("R11", studies)


def test_R12_formula_agrees_quite_well(studies):
    _check("R12", studies)


def test_R13_damping_scarcely_affected_by_line_length(studies):
    _check("R13", studies)


def test_R14_flat_damping_maximum_at_the_usual_line_length(studies):
    _check("R14", studies)


@xfail("T varies by 9.5 % over mu_c = 0.5-2: " + TABLES_NOTE)
def test_R15_period_practically_independent_of_apparent_mass(studies):
    _check("R15", studies)


@xfail("k falls with mu_c (0.12 to 0.023 1/s over mu_c = 0.5-2): " + TABLES_NOTE)
def test_R16_damping_grows_with_apparent_mass(studies):
    _check("R16", studies)


def test_R17_canopy_more_deflected_at_smaller_apparent_mass(studies):
    _check("R17", studies)


@xfail("max|beta| grows by 17 % over mu_c = 0.5-2 (not 'a very small degree'): " + TABLES_NOTE)
def test_R18_load_amplitude_grows_very_little_with_apparent_mass(studies):
    _check("R18", studies)


def test_R19_more_canopy_deflection_at_altitude(studies):
    _check("R19", studies)


def test_R20_more_damping_at_altitude(studies):
    _check("R20", studies)


def test_R21_shorter_period_at_altitude(studies):
    _check("R21", studies)


@xfail("at altitude max|beta_c| is smaller than on the ground with the same mu_c (the steady "
       "dynamic pressure is the same at every altitude in this model)")
def test_R22_deflection_larger_than_for_the_same_mu_c_on_the_ground(studies):
    _check("R22", studies)


def test_R23_drift_from_a_small_initial_deflection(studies):
    _check("R23", studies)


def test_R24_no_drift_from_a_large_initial_deflection(studies):
    _check("R24", studies)


def test_R25_linear_velocity_disturbance_splits_off_monotone():
    _check("R25", None)


def test_R26_formula_from_the_linearised_equations():
    _check("R26", None)


def test_R27_apparent_mass_principally_affects_damping(studies):
    _check("R27", studies)


def test_R28_drag_coefficient_falls_with_porosity():
    _check("R28", None)


def test_every_row_of_reproduction_md_has_a_test():
    from pathlib import Path
    text = (Path(__file__).resolve().parents[1] / "REPRODUCTION.md").read_text(encoding="utf-8")
    rows = {line.split("|")[1].strip() for line in text.splitlines()
            if line.startswith("| R") and line.split("|")[1].strip()[1:].isdigit()}
    tests = {n.split("_")[1] for n in globals() if n.startswith("test_R")}
    assert rows == tests


def _fmt(x):
    if isinstance(x, tuple):
        return "(" + ", ".join(_fmt(v) for v in x) + ")"
    return f"{x:.4g}" if isinstance(x, float) else str(x)


if __name__ == "__main__":          # print the measured figures
    data = compute()
    for i in range(1, 29):
        figure, holds = globals()[f"measure_R{i}"](data)
        print(f"R{i}: {_fmt(figure)} -> {'holds' if holds else 'does not hold'}")
    sys.exit(0)
