"""Optional compiled backend (numba): the same equations and the same RK4, about 10x faster per step.

At maximum speed the node runs over 20,000 publish ticks a second, one RK4 step each; in pure
Python a step costs ~20 µs, about half of what a whole tick may cost. When numba is installed,
:func:`make_compiled` returns a :class:`CompiledModel` built from the *same* functions as the
Python path, compiled as they are: the equations of :mod:`~parachute_sim.physics.equations`
(kinematics, derivative, output row, limits), :func:`~parachute_sim.physics.integrators.rk4`
and :func:`~parachute_sim.physics.atmosphere.isa_density_scalar`. Only the spline evaluation of the
coefficient table (on arrays) and the loops are written here; ``test/test_compiled.py`` checks the
results against the Python path.
Without numba everything runs in Python (``make_compiled`` returns None).

This module does not import :mod:`~parachute_sim.physics.model` (the model imports it lazily).
"""

from __future__ import annotations

import math

import numpy as np

from parachute_sim.physics import equations
from parachute_sim.physics.atmosphere import isa_density_scalar
from parachute_sim.physics.equations import X
from parachute_sim.physics.integrators import rk4
from parachute_sim.physics.parameters import RHO0

try:
    import numba
except ImportError:                     # optional: the Python path is used instead
    numba = None


def available() -> bool:
    """True when the compiled integrator can be used."""
    return numba is not None


#: Positions in the constants array of :class:`CompiledModel`.
_S, _AREA, _TWO_R, _I2, _G, _M_L, _M_C_PER_RHO, _RHO, _ALTITUDE0, _ISA = range(10)

if numba is not None:
    _jit = numba.njit(cache=True, nogil=True)
    # the equations are inlined into their callers (numba IR inlining)
    _inline = numba.njit(cache=True, nogil=True, inline="always")
    _isa = _jit(isa_density_scalar)
    _kinematics = _inline(equations.canopy_kinematics)
    _derivative = _inline(equations.state_derivative)
    _output_row = _inline(equations.output_row)
    _within_limits = _inline(equations.within_limits)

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

    @_inline
    def _rhs(y, args):
        """ParachuteModel.rhs; args = (constants (see the _S, ... positions), knots, poly)."""
        c, knots, poly = args
        v_x, v_y, omega, gamma, x, _ = y
        s = c[_S]
        rho = _isa(c[_ALTITUDE0] - x) if c[_ISA] != 0.0 else c[_RHO]
        v_cy, v_c, alpha_c, sin_g, cos_g = _kinematics(v_x, v_y, omega, gamma, s)
        C_D, C_L, C_M_C = _coefficients(alpha_c, knots, poly)
        return _derivative(v_x, v_y, omega, sin_g, cos_g, v_cy, v_c, C_D, C_L, C_M_C, rho, c[_M_L],
                           c[_M_C_PER_RHO] * rho, s, c[_AREA], c[_TWO_R], c[_I2], c[_G])

    _rk4 = _inline(rk4(_rhs))

    @_inline
    def _steps(y, h, n, c, knots, poly):
        """Up to n RK4 steps of size h; stops after the step that reaches the ground (altitude
        c[_ALTITUDE0] - x <= 0 from above). Returns (state, steps taken, previous state)."""
        altitude0 = c[_ALTITUDE0]
        previous = y
        for k in range(n):
            previous = y
            y = _rk4(y, h, (c, knots, poly))
            if altitude0 - y[X] <= 0.0 < altitude0 - previous[X]:
                return y, k + 1, previous
        return y, n, previous

    @_jit
    def _advance(y0, y1, y2, y3, y4, y5, h, n, c, knots, poly):
        """_steps from the state given as six numbers (each typed on its own, as floats)."""
        return _steps((float(y0), float(y1), float(y2), float(y3), float(y4), float(y5)), h, n,
                      c, knots, poly)

    @_jit
    def _run_ahead(y0, y1, y2, y3, y4, y5, t, h, n, max_speed, max_omega, c, knots, poly,
                   times, states, rows):
        """Periods of n RK4 steps of size h from (t, y), as many as ``times`` holds: after each,
        the time, the state and the output row (equations.output_row, row[0] = t). Stops
        before a period that reaches the ground or ends outside the limits
        (equations.within_limits). Returns the number of periods computed."""
        altitude0 = c[_ALTITUDE0]
        s = c[_S]
        y = (float(y0), float(y1), float(y2), float(y3), float(y4), float(y5))
        for j in range(times.shape[0]):
            z, _, _ = _steps(y, h, n, c, knots, poly)
            v_x, v_y, omega, gamma, x, yy = z
            if altitude0 - x <= 0.0:
                return j
            if not _within_limits(v_x, v_y, omega, gamma, x, yy, max_speed, max_omega):
                return j
            for _ in range(n):                   # the same additions as Simulator.step
                t += h
            times[j] = t
            states[j, 0], states[j, 1], states[j, 2] = v_x, v_y, omega
            states[j, 3], states[j, 4], states[j, 5] = gamma, x, yy
            (rows[j, 0], rows[j, 1], rows[j, 2], rows[j, 3], rows[j, 4], rows[j, 5], rows[j, 6],
             rows[j, 7], rows[j, 8], rows[j, 9], rows[j, 10], rows[j, 11], rows[j, 12], rows[j, 13],
             rows[j, 14], rows[j, 15]) = _output_row(t, v_x, v_y, omega, gamma, x, yy, s)
            y = z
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
