"""Optional compiled fixed-step RK4 (numba): the same equations, about 10x faster per step.

The node advances one RK4 step per publish tick at up to 10,000 ticks per second; in pure Python a
step costs ~20 µs, a third of the time left for publishing and recording. When numba is installed,
:func:`make_advance` returns a compiled ``advance(state, h, n)`` built from the *same* functions:
:func:`parachute_sim.dynamics.accelerations` (the one place of (A.11)-(A.13)) and
:func:`parachute_sim.atmosphere.isa_density_scalar` are compiled as they are; only the few lines
that assemble the derivative (A.14)-(A.20) and the spline evaluation of the coefficient table are
restated here, and ``test/test_compiled.py`` checks the result against the Python path.
Without numba everything runs in Python (``make_advance`` returns None).
"""

from __future__ import annotations

import math

import numpy as np

from .atmosphere import isa_density_scalar
from .dynamics import RHO0, accelerations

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


def make_advance(model):
    """A compiled ``advance(state, h, n) -> (state, steps, previous state)`` for ``model`` (a
    :class:`~parachute_sim.dynamics.ParachuteModel`), or None without numba."""
    if numba is None:
        return None
    p = model.params
    consts = np.array([model.s, model.S, model.two_R, model.i2, model.g, model.m_l,
                       p.apparent_mass / RHO0, p.air_density, model.altitude0,
                       1.0 if model.isa else 0.0])
    knots, poly = model.table.compiled_arrays()

    def advance(state, h, n):
        y0, y1, y2, y3, y4, y5 = state
        return _advance(y0, y1, y2, y3, y4, y5, h, n, consts, knots, poly)
    return advance
