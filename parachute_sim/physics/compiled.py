"""Optional compiled fixed-step RK4 (numba): the same equations, about 10x faster per step.

At maximum speed the node runs over 20,000 publish ticks a second, one RK4 step each; in pure
Python a step costs ~20 µs, about half of what a whole tick may cost. When numba is installed,
:func:`make_compiled` returns a :class:`CompiledModel` built from the *same* functions:
:func:`parachute_sim.physics.model.accelerations` (the one place of (A.11)-(A.13)) and
:func:`parachute_sim.physics.atmosphere.isa_density_scalar` are compiled as they are; only the few lines
that assemble the derivative (A.14)-(A.20) and the spline evaluation of the coefficient table are
restated here (and, for :meth:`CompiledModel.run_ahead`, the output row), and
``test/test_compiled.py`` checks the results against the Python path.
Without numba everything runs in Python (``make_compiled`` returns None).
"""

from __future__ import annotations

import math

import numpy as np

from parachute_sim.physics.atmosphere import isa_density_scalar
from parachute_sim.physics.model import RHO0, accelerations

try:
    import numba
except ImportError:                     # optional: the Python path is used instead
    numba = None


def available() -> bool:
    """True when the compiled integrator can be used."""
    return numba is not None


if numba is not None:
    _jit = numba.njit(cache=True, nogil=True)
    _accelerations = _jit(accelerations)
    _isa = _jit(isa_density_scalar)

    @_jit
    def _coefficients(alpha_c, knots, poly):
        """(C_D, C_L, C_M_C) as CoefficientTable.__call__ (end values held beyond the table)."""
        a = -alpha_c if alpha_c < 0.0 else alpha_c
        n = knots.shape[0]
        if not (a == a):
            return math.nan, math.nan, math.nan
        if a >= knots[n - 1]:
            i = n - 2
            d = knots[n - 1] - knots[i]
        else:
            i = np.searchsorted(knots, a, side="right") - 1
            d = a - knots[i]
        cd = ((poly[i, 0, 0] * d + poly[i, 0, 1]) * d + poly[i, 0, 2]) * d + poly[i, 0, 3]
        cl = ((poly[i, 1, 0] * d + poly[i, 1, 1]) * d + poly[i, 1, 2]) * d + poly[i, 1, 3]
        cm = ((poly[i, 2, 0] * d + poly[i, 2, 1]) * d + poly[i, 2, 2]) * d + poly[i, 2, 3]
        if alpha_c < 0.0:
            return cd, -cl, -cm
        return cd, cl, cm

    @_jit
    def _rhs(v_x, v_y, omega, gamma, x, c, knots, poly):
        # c = (s, S, two_R, i2, g, m_l, m_c_per_rho, rho_const, altitude0, isa)
        s = c[0]
        rho = _isa(c[8] - x) if c[9] != 0.0 else c[7]
        v_cy = v_y - s * omega                                   # (A.17)
        v_c = math.sqrt(v_x * v_x + v_cy * v_cy)                 # (A.18)
        C_D, C_L, C_M_C = _coefficients(math.atan2(-v_cy, v_x), knots, poly)   # (A.20)
        sin_g, cos_g = math.sin(gamma), math.cos(gamma)
        dv_x, dv_y, domega = _accelerations(v_x, v_y, omega, sin_g, cos_g, v_cy, v_c, C_D, C_L,
                                            C_M_C, rho, c[5], c[6] * rho, s, c[1], c[2], c[3], c[4])
        return (dv_x, dv_y, domega, omega,
                v_x * cos_g - v_y * sin_g, -v_x * sin_g - v_y * cos_g)   # (A.14)-(A.16)

    @_jit
    def _advance(y0, y1, y2, y3, y4, y5, h, n, c, knots, poly):
        """Up to n RK4 steps of size h; stops after the step that reaches the ground (altitude
        c[8] - x <= 0 from above). Returns (state, steps taken, previous state)."""
        altitude0 = c[8]
        h2 = 0.5 * h
        h6 = h / 6.0
        p0, p1, p2, p3, p4, p5 = y0, y1, y2, y3, y4, y5
        for k in range(n):
            p0, p1, p2, p3, p4, p5 = y0, y1, y2, y3, y4, y5
            a0, a1, a2, a3, a4, a5 = _rhs(y0, y1, y2, y3, y4, c, knots, poly)
            b0, b1, b2, b3, b4, b5 = _rhs(y0 + h2 * a0, y1 + h2 * a1, y2 + h2 * a2, y3 + h2 * a3,
                                          y4 + h2 * a4, c, knots, poly)
            c0, c1, c2, c3, c4, c5 = _rhs(y0 + h2 * b0, y1 + h2 * b1, y2 + h2 * b2, y3 + h2 * b3,
                                          y4 + h2 * b4, c, knots, poly)
            d0, d1, d2, d3, d4, d5 = _rhs(y0 + h * c0, y1 + h * c1, y2 + h * c2, y3 + h * c3,
                                          y4 + h * c4, c, knots, poly)
            y0 = y0 + h6 * (a0 + 2.0 * (b0 + c0) + d0)
            y1 = y1 + h6 * (a1 + 2.0 * (b1 + c1) + d1)
            y2 = y2 + h6 * (a2 + 2.0 * (b2 + c2) + d2)
            y3 = y3 + h6 * (a3 + 2.0 * (b3 + c3) + d3)
            y4 = y4 + h6 * (a4 + 2.0 * (b4 + c4) + d4)
            y5 = y5 + h6 * (a5 + 2.0 * (b5 + c5) + d5)
            if altitude0 - y4 <= 0.0 < altitude0 - p4:
                return (y0, y1, y2, y3, y4, y5), k + 1, (p0, p1, p2, p3, p4, p5)
        return (y0, y1, y2, y3, y4, y5), n, (p0, p1, p2, p3, p4, p5)


    @_jit
    def _run_ahead(y0, y1, y2, y3, y4, y5, t, h, n, max_speed, max_omega, c, knots, poly,
                   times, states, rows):
        """Periods of n RK4 steps of size h from (t, y), as many as ``times`` holds: after each,
        the time, the state and the output row (ParachuteModel.output_row, row[0] = t). Stops
        before a period that reaches the ground or ends outside the limits (|v| <= max_speed,
        |omega| <= max_omega, v_x > 0, |gamma| < pi/2, everything finite). Returns the number
        of periods computed."""
        altitude0 = c[8]
        s = c[0]
        half_pi = 0.5 * math.pi
        for j in range(times.shape[0]):
            (z0, z1, z2, z3, z4, z5), _, _ = _advance(y0, y1, y2, y3, y4, y5, h, n, c, knots,
                                                      poly)
            if altitude0 - z4 <= 0.0:
                return j
            if not (0.0 < z0 <= max_speed and -max_speed <= z1 <= max_speed
                    and -max_omega <= z2 <= max_omega and -half_pi < z3 < half_pi
                    and math.isfinite(z4) and math.isfinite(z5)):
                return j
            for _ in range(n):                   # the same additions as Simulator.step
                t += h
            v_cy = z1 - s * z2
            alpha = math.atan2(-z1, z0)
            alpha_c = math.atan2(-v_cy, z0)
            times[j] = t
            states[j, 0], states[j, 1], states[j, 2] = z0, z1, z2
            states[j, 3], states[j, 4], states[j, 5] = z3, z4, z5
            r = rows[j]
            r[0], r[1], r[2], r[3], r[4], r[5] = t, math.sqrt(z0 * z0 + z1 * z1), z0, z1, z3, z2
            r[6], r[7], r[8], r[9] = z3 - alpha, alpha, z4, z5
            r[10], r[11], r[12] = math.sqrt(z0 * z0 + v_cy * v_cy), v_cy, alpha_c
            r[13] = z3 - alpha_c
            r[14], r[15] = z4 - s * math.cos(z3), z5 + s * math.sin(z3)
            y0, y1, y2, y3, y4, y5 = z0, z1, z2, z3, z4, z5
        return times.shape[0]


class CompiledModel:
    """The compiled integrator of one :class:`~parachute_sim.physics.model.ParachuteModel`."""

    def __init__(self, model):
        p = model.params
        self._consts = np.array([model.s, model.S, model.two_R, model.i2, model.g, model.m_l,
                                 p.apparent_mass / RHO0, p.air_density, model.altitude0,
                                 1.0 if model.isa else 0.0])
        self._knots, self._poly = model.table.compiled_arrays()

    def advance(self, state, h: float, n: int):
        """Up to ``n`` RK4 steps of ``h`` s from ``state``; stops after the step that reaches the
        ground. Returns (state, steps taken, state before the last step)."""
        y0, y1, y2, y3, y4, y5 = state
        return _advance(y0, y1, y2, y3, y4, y5, h, n, self._consts, self._knots, self._poly)

    def run_ahead(self, t: float, state, h: float, n: int, count: int, max_speed: float,
                  max_omega: float):
        """``count`` periods of ``n`` RK4 steps of ``h`` s from (t, state) in one call, for as
        long as the motion stays inside the limits and above the ground (see ``_run_ahead``).
        Returns (times, states, rows): lists of the periods computed (possibly none)."""
        times, states, rows = np.empty(count), np.empty((count, 6)), np.empty((count, 16))
        y0, y1, y2, y3, y4, y5 = state
        k = _run_ahead(y0, y1, y2, y3, y4, y5, t, h, n, max_speed, max_omega, self._consts,
                       self._knots, self._poly, times, states, rows)
        return times[:k].tolist(), states[:k].tolist(), rows[:k].tolist()


def make_compiled(model) -> CompiledModel | None:
    """The compiled integrator for ``model``, or None without numba."""
    return CompiledModel(model) if numba is not None else None
