"""Linearised equations at steady descent against the non-linear ones: ``parachute-sim linearize``.

The 4-state system (v_x, v_y, omega, gamma) of (A.11)-(A.14) is linearised about the steady vertical
descent (v_x = v0, v_y = omega = gamma = 0, an exact equilibrium). Its Jacobian is computed in two
independent ways, which the tests check against each other:

* :func:`numerical_jacobian`: central differences on :meth:`ParachuteModel.rhs`;
* :func:`analytic_jacobian`: the derivatives written out by hand, with the coefficient slopes
  dC_L/dalpha_c, dC_M_C/dalpha_c at alpha_c = 0 from the table (dC_D/dalpha_c = 0, C_D is even).

At steady descent every derivative that couples v_x with (v_y, omega, gamma) vanishes (they contain
omega, v_y, sin gamma, C_L(0) or dC_D/dalpha(0), all zero), so the velocity disturbance splits off and
obeys d(dv_x)/dt = -(rho S C_D0 v0 / (m_l + m_c)) dv_x: a monotone decay, as the report says
(Section 1 (b)), not an oscillation at twice the frequency of the swing. The lateral 3x3 block gives an
oscillatory pair (period T = 2 pi / Im(lambda), damping k = -Re(lambda), the report's
k = ln(gamma_n / gamma_n+1) / T) and a real mode.

The non-linear runs (from the report's initial state, gamma0 = 0.05 ... 0.5 rad) show what the linear
model misses: T and k depend on the amplitude, and v oscillates at twice the frequency of gamma
(:func:`parachute_sim.analysis.oscillations.frequency_ratio`: the mean spacing of the maxima of
gamma over that of the maxima of v).

With ``atmosphere = 'isa'`` the density is frozen at the initial altitude for the linearisation.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import asdict, dataclass

import numpy as np

from parachute_sim.analysis.oscillations import frequency_ratio, oscillations
from parachute_sim.physics.model import ParachuteModel
from parachute_sim.physics.parameters import Parameters, parse_assignments

#: Order of the linearised state.
LINEAR_STATES = ("v_x", "v_y", "omega", "gamma")
#: Default initial deflections (rad) of the non-linear comparison.
DEFAULT_AMPLITUDES = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5)


def _rhs4(model: ParachuteModel, z) -> np.ndarray:
    """Derivative of (v_x, v_y, omega, gamma) with the load at its initial altitude (x' = 0)."""
    v_x, v_y, omega, gamma = z
    return np.array(model.rhs((v_x, v_y, omega, gamma, 0.0, 0.0))[:4])


def numerical_jacobian(model: ParachuteModel, state=None, eps: float = 1e-6) -> np.ndarray:
    """Jacobian (4, 4) of (dv_x/dt, dv_y/dt, domega/dt, dgamma/dt) with respect to
    (v_x, v_y, omega, gamma) by central differences on :meth:`ParachuteModel.rhs`.

    ``state``: the 4 values (m/s, m/s, rad/s, rad) to linearise about (default: steady descent);
    ``eps``: relative step (scaled by the descent speed for the velocities).
    """
    z0 = np.array(model.steady_state()[:4] if state is None else state, float)
    v0 = model.steady_descent_velocity()
    steps = eps * np.array([v0, v0, 1.0, 1.0])
    J = np.empty((4, 4))
    for j in range(4):
        dz = np.zeros(4)
        dz[j] = steps[j]
        J[:, j] = (_rhs4(model, z0 + dz) - _rhs4(model, z0 - dz)) / (2.0 * steps[j])
    return J


def coefficient_slopes(table, h: float = 1e-7) -> tuple[float, float, float]:
    """(dC_D/dalpha, dC_L/dalpha, dC_M_C/dalpha) at alpha_c = 0 (1/rad) of a coefficient table.

    The spline is mirrored (C_D even, C_L and C_M_C odd), so a symmetric difference of width 2h
    is exact to O(h^2) and dC_D/dalpha = 0.
    """
    plus, minus = table(h), table(-h)
    return tuple((a - b) / (2.0 * h) for a, b in zip(plus, minus))


def analytic_jacobian(model: ParachuteModel) -> np.ndarray:
    """Jacobian (4, 4) at steady descent, written out from (A.11)-(A.14).

    With K = rho/2 S v0, m = m_l + m_c, j = m_c (i_c^2 + s^2), det = m j - (m_c s)^2 and the
    normal-force slope C_N' = C_D0 - dC_L/dalpha (C_N = C_D sin alpha - C_L cos alpha):
    F_y and M_L depend on v_cy = v_y - s omega only, dF_y/dv_cy = -K C_N',
    dM_L/dv_cy = K (2R dC_M_C/dalpha + s C_N'); dF_x/dv_x = -2 K C_D0; gravity gives
    d(-m_l g sin gamma)/dgamma = -m_l g.
    """
    rho = model.density(0.0)
    m_l, m_c = model.m_l, model.apparent_mass(rho)
    s, S, two_R, i2, g = model.s, model.S, model.two_R, model.i2, model.g
    v0 = model.steady_descent_velocity()
    C_D0 = model.table.C_D0
    _, dC_L, dC_M = coefficient_slopes(model.table)
    K = 0.5 * rho * S * v0
    C_N1 = C_D0 - dC_L
    m = m_l + m_c
    j = m_c * (i2 + s * s)
    det = m * j - (m_c * s) ** 2
    dFy = -K * C_N1                          # dF_y / dv_cy
    dML = K * (two_R * dC_M + s * C_N1)      # dM_L / dv_cy
    # b1 = -m_l g sin gamma + F_y and M_L as functions of (v_y, omega, gamma)
    db1 = np.array([dFy, -s * dFy, -m_l * g])
    dM = np.array([dML, -s * dML, 0.0])
    a_y = (j * db1 + m_c * s * dM) / det            # d(dv_y/dt + omega v_x)
    a_w = (m * dM + m_c * s * db1) / det            # d(domega/dt)
    J = np.zeros((4, 4))
    J[0, 0] = -2.0 * K * C_D0 / m                   # (A.11): only v_x
    J[1, 1:] = a_y - np.array([0.0, v0, 0.0])       # - omega v_x
    J[2, 1:] = a_w
    J[3, 2] = 1.0                                   # (A.14)
    return J


@dataclass(frozen=True)
class Mode:
    """One mode of the linearised system.

    ``kind``: 'oscillatory' (a complex pair; ``period`` T = 2 pi / Im in s) or 'monotone' (real).
    ``damping``: k = -Re(lambda) in 1/s (positive: decays). ``time_constant``: 1 / |Re| in s.
    ``eigenvalue``: (Re, Im) in 1/s. ``shares``: |eigenvector| share of each of v_x, v_y, omega,
    gamma (scaled to 1 in sum; the velocities divided by v0, so that they compare with angles).
    ``name``: 'velocity (v_x)' for the split-off velocity mode, 'swing' for the oscillation,
    'lateral' otherwise.
    """

    kind: str
    name: str
    eigenvalue: tuple[float, float]
    period: float | None
    damping: float
    time_constant: float
    shares: dict


def modes(J: np.ndarray, v0: float) -> list[Mode]:
    """The modes of the Jacobian ``J`` (complex pairs counted once), sorted by kind."""
    lam, vec = np.linalg.eig(J)
    out = []
    scale = np.array([1.0 / v0, 1.0 / v0, 1.0, 1.0])
    for k, eig in enumerate(lam):
        if eig.imag < -1e-12:
            continue
        w = np.abs(vec[:, k]) * scale
        w = w / w.sum()
        shares = {n: float(x) for n, x in zip(LINEAR_STATES, w)}
        osc = eig.imag > 1e-12
        if osc:
            name = "swing"
        elif shares["v_x"] > 0.999:
            name = "velocity (v_x)"
        else:
            name = "lateral"
        re = float(eig.real)
        out.append(Mode("oscillatory" if osc else "monotone", name, (re, float(eig.imag) if osc else 0.0),
                        2.0 * math.pi / eig.imag if osc else None, -re,
                        1.0 / abs(re) if re != 0.0 else math.inf, shares))
    out.sort(key=lambda m: (m.kind != "oscillatory", m.name))
    return out


def coupling(J: np.ndarray) -> float:
    """Largest |entry| coupling v_x with (v_y, omega, gamma), relative to the largest |entry| of J."""
    return float(max(np.max(np.abs(J[0, 1:])), np.max(np.abs(J[1:, 0]))) / np.max(np.abs(J)))


def formula_period(params: Parameters, table=None) -> float:
    """The report's empirical period T = C_D0 2 pi sqrt(s / g) in s."""
    model = ParachuteModel(params, table)
    return model.table.C_D0 * 2.0 * math.pi * math.sqrt(params.line_length / params.gravity)


@dataclass(frozen=True)
class NonlinearCase:
    """Period and damping of a non-linear run from gamma0 (rad).

    ``first_*``: the first full oscillation (between the first two maxima of gamma after t = 0);
    ``last_*``: the last one within the run; T in s, k in 1/s, amplitude in rad.
    ``frequency_ratio``: v frequency / gamma frequency. ``v_peak_to_peak``: of v after the first
    maximum of gamma (m/s). NaN when the run has fewer than two maxima.
    """

    gamma0: float
    oscillations: int
    first_period: float
    first_damping: float
    first_amplitude: float
    last_period: float
    last_damping: float
    last_amplitude: float
    frequency_ratio: float
    v_peak_to_peak: float


def nonlinear_cases(params: Parameters, amplitudes=DEFAULT_AMPLITUDES, duration: float = 60.0,
                    output_dt: float = 0.02) -> list[NonlinearCase]:
    """Non-linear runs (batch) from each gamma0 in ``amplitudes`` (rad); figures per run."""
    from parachute_sim.physics.batch import simulate_batch
    batch = simulate_batch([params.replace(gamma0=float(a)) for a in amplitudes], duration, output_dt)
    out = []
    for a, r in zip(amplitudes, batch.results()):
        t, g, v = r["t"], r["gamma"], r["v"]
        osc = oscillations(t, g)
        nan = math.nan
        first = (osc.period[0], osc.damping[0], osc.amplitude[0]) if len(osc) else (nan,) * 3
        last = (osc.period[-1], osc.damping[-1], osc.amplitude[-1]) if len(osc) else (nan,) * 3
        after = t >= (osc.peak_times[0] if len(osc.peak_times) else 0.0)
        ptp = float(np.ptp(v[after])) if after.any() else nan
        out.append(NonlinearCase(float(a), len(osc), *map(float, first), *map(float, last),
                                 frequency_ratio(t, v, g), ptp))
    return out


def analyse(params: Parameters, amplitudes=DEFAULT_AMPLITUDES, duration: float = 60.0) -> dict:
    """Everything ``parachute-sim linearize`` reports, as one JSON-ready dictionary."""
    model = ParachuteModel(params)
    v0 = model.steady_descent_velocity()
    J = analytic_jacobian(model)
    Jn = numerical_jacobian(model)
    ms = modes(J, v0)
    swing = next((m for m in ms if m.name == "swing"), None)
    velocity = next((m for m in ms if m.name == "velocity (v_x)"), None)
    cases = nonlinear_cases(params, amplitudes, duration)
    finite = [c for c in cases if c.oscillations]
    periods = [c.first_period for c in finite]
    dampings = [c.first_damping for c in finite]
    summary = {
        "velocity_mode": None if velocity is None else {
            "eigenvalue": velocity.eigenvalue[0], "time_constant": velocity.time_constant,
            "kind": velocity.kind, "coupling": coupling(J)},
        "linear_period": swing.period if swing else None,
        "linear_damping": swing.damping if swing else None,
        "formula_period": formula_period(params, model.table),
        "nonlinear_period_range": [min(periods), max(periods)] if periods else None,
        "nonlinear_damping_range": [min(dampings), max(dampings)] if dampings else None,
        "period_spread": (max(periods) - min(periods)) / min(periods) if periods else None,
        "damping_spread": (max(dampings) - min(dampings)) / max(dampings) if dampings else None,
        "frequency_ratio_v_gamma": [c.frequency_ratio for c in cases],
    }
    return {
        "parameters": params.as_dict(),
        "steady_descent": {"v0": v0, "state": dict(zip(LINEAR_STATES, model.steady_state()[:4]))},
        "states": list(LINEAR_STATES),
        "jacobian": J.tolist(),
        "jacobian_numerical": Jn.tolist(),
        "jacobian_difference": float(np.max(np.abs(J - Jn)) / np.max(np.abs(J))),
        "eigenvalues": [[float(e.real), float(e.imag)] for e in np.linalg.eigvals(J)],
        "modes": [asdict(m) for m in ms],
        "nonlinear": [asdict(c) for c in cases],
        "summary": summary,
    }


# -- command line ---------------------------------------------------------------------------------

def add_arguments(parser) -> None:
    """Options of ``parachute-sim linearize``."""
    parser.add_argument("-p", "--param", action="append", metavar="NAME=VALUE", default=[],
                        help="set a model parameter (repeatable), as for 'simulate'")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    parser.add_argument("--amplitudes", default=",".join(f"{a:g}" for a in DEFAULT_AMPLITUDES),
                        help="initial deflections gamma0 in rad of the non-linear runs, comma-"
                        "separated (default %(default)s)")
    parser.add_argument("--duration", type=float, default=60.0,
                        help="length of each non-linear run in s (default 60)")


def _amplitudes(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise ValueError(f"--amplitudes: {text!r} is not a comma-separated list of numbers") from None
    if not values or not all(0.0 < abs(v) < 1.5 for v in values):
        raise ValueError(f"--amplitudes: expected values with 0 < |gamma0| < 1.5 rad, got {text!r}")
    return values


def _fmt(x, spec):
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def render(result: dict) -> str:
    """The human-readable report of :func:`analyse`."""
    lines = []
    p = result["parameters"]
    s = result["summary"]
    lines.append(f"Linearised equations at steady descent (load {p['load_mass']:g} kg, apparent mass "
                 f"{p['apparent_mass']:g} kg, s = {p['line_length']:g} m, porosity {p['porosity']:g})")
    lines.append(f"steady descent v0 = {result['steady_descent']['v0']:.4f} m/s; state "
                 "(v_x [m/s], v_y [m/s], omega [rad/s], gamma [rad])")
    lines.append("Jacobian (analytic; numerical central differences agree to "
                 f"{result['jacobian_difference']:.1e} relative):")
    for name, row in zip(result["states"], result["jacobian"]):
        lines.append(f"  d{name:<5}/dt  " + " ".join(f"{v:11.5f}" for v in row))
    lines.append("")
    lines.append("modes:                 eigenvalue [1/s]        T [s]   k [1/s]  tau [s]  "
                 "shares v_x/v_y/omega/gamma")
    for m in result["modes"]:
        re, im = m["eigenvalue"]
        sh = "/".join(f"{m['shares'][n]:.2f}" for n in result["states"])
        lines.append(f"  {m['name']:<16} {re:9.4f} {'+' if im >= 0 else '-'} {abs(im):7.4f}i  "
                     f"{_fmt(m['period'], '8.3f')}  {m['damping']:8.4f} {m['time_constant']:8.3f}  {sh}")
    vm = s["velocity_mode"]
    if vm:
        lines.append(f"velocity disturbance: splits off (coupling to the lateral states "
                     f"{vm['coupling']:.1e} of the largest entry), a {vm['kind']} decay with time "
                     f"constant {vm['time_constant']:.3f} s: no oscillation")
    lines.append(f"report's formula T = C_D0 2 pi sqrt(s/g) = {s['formula_period']:.3f} s; "
                 f"linear period {_fmt(s['linear_period'], '.3f')} s")
    lines.append("")
    lines.append("non-linear runs (first full oscillation, and the last one within the run):")
    lines.append("  gamma0    T_1 [s]  k_1 [1/s]  ampl_1   T_last  k_last  ampl_last  "
                 "f_v/f_gamma  v p-p [m/s]")
    for c in result["nonlinear"]:
        lines.append(f"  {c['gamma0']:6.3f}  {_fmt(c['first_period'], '8.3f')}  "
                     f"{_fmt(c['first_damping'], '9.4f')}  {_fmt(c['first_amplitude'], '6.3f')}  "
                     f"{_fmt(c['last_period'], '7.3f')}  {_fmt(c['last_damping'], '7.4f')}  "
                     f"{_fmt(c['last_amplitude'], '8.4f')}  {_fmt(c['frequency_ratio'], '10.3f')}  "
                     f"{_fmt(c['v_peak_to_peak'], '9.3f')}")
    lines.append("  linear   " + f"{_fmt(s['linear_period'], '8.3f')}  "
                 f"{_fmt(s['linear_damping'], '9.4f')}  (any)   (same at every amplitude)  "
                 "   v: no oscillation")
    lines.append("")
    lines.append("where the linear model fails:")
    if s["nonlinear_period_range"]:
        lo, hi = s["nonlinear_period_range"]
        klo, khi = s["nonlinear_damping_range"]
        lines.append(f"  - T depends on the amplitude: {lo:.3f} to {hi:.3f} s over gamma0 "
                     f"(spread {100 * s['period_spread']:.1f} %); the linear T is one number")
        lines.append(f"  - k depends on the amplitude: {klo:.4f} to {khi:.4f} 1/s "
                     f"(spread {100 * s['damping_spread']:.0f} % of the largest)")
    ratios = [r for r in s["frequency_ratio_v_gamma"] if not math.isnan(r)]
    if ratios:
        lines.append(f"  - v oscillates at {min(ratios):.3f} to {max(ratios):.3f} times the frequency of "
                     "gamma; the linear model has it decay monotonically")
    return "\n".join(lines)


def run(args) -> int:
    """``parachute-sim linearize``: print the tables (or one JSON object); exit status."""
    params = Parameters.create(parse_assignments(args.param))
    amplitudes = _amplitudes(args.amplitudes)
    if not (0.0 < args.duration <= 3600.0 and math.isfinite(args.duration)):
        raise ValueError(f"--duration: expected a number of seconds in (0, 3600], got {args.duration}")
    t0 = time.perf_counter()
    result = analyse(params, amplitudes, args.duration)
    elapsed = time.perf_counter() - t0
    if args.json:
        result["elapsed_s"] = elapsed
        sys.stdout.write(json.dumps(_json_clean(result), allow_nan=False) + "\n")
    else:
        print(render(result))
        print(f"({len(amplitudes)} non-linear runs of {args.duration:g} s in {elapsed:.2f} s)")
    return 0


def _json_clean(obj):
    """``obj`` with NaN and infinities replaced by None (strict JSON) and tuples as lists."""
    if isinstance(obj, dict):
        return {k: _json_clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_clean(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
