"""Optional compiled backend (numba) of the spatial model: its RK4 steps, from the same source.

The spatial model's derivative is :func:`~parachute_sim.physics.spatial.canopy_air` and
:func:`~parachute_sim.physics.spatial.motion`, its output row
:func:`~parachute_sim.physics.spatial.output_row`: plain arithmetic on floats, compiled here as they
are (their calls bound to the compiled versions, :func:`~parachute_sim.physics.equations.bind`), with
the coefficient table's spline as the planar backend evaluates it
(:mod:`~parachute_sim.physics.compiled`). The RK4 step is
:func:`~parachute_sim.physics.spatial.rk4`'s formula written out for the 13 state values, then the
quaternion renormalised as :func:`~parachute_sim.physics.spatial.normalised` does: the same
operations in the same order, so the same numbers as the Python step (``test/test_spatial_compiled.py``).

:class:`CompiledSpatial` (``advance``, ``run_ahead``) serves the spatial runs without turbulence
(steady wind, wind input, gusts): :attr:`~parachute_sim.physics.spatial.SpatialModel.compiled` is
None with turbulence, whose samples (the lateral stream) are generated in Python.
"""

from __future__ import annotations

import math

import numpy as np

from parachute_sim.physics import compiled, spatial
from parachute_sim.physics.equations import HALF_PI, bind

numba = compiled.numba

if numba is not None:
    _inline = numba.njit(cache=True, nogil=True, inline="always")
    _jit = numba.njit(cache=True, nogil=True)
    _body_axis = _inline(spatial.body_axis)
    _to_body = _inline(spatial.to_body)
    _to_world = _inline(bind(spatial.to_world, to_body=_to_body))
    _kinematics = _inline(bind(spatial.kinematics, body_axis=_body_axis))
    _attack = _inline(spatial.angle_of_attack)
    _air_at = _inline(spatial.air_at)
    _canopy_air = _inline(bind(spatial.canopy_air, kinematics=_kinematics, air_at=_air_at,
                               isa_density_scalar=compiled._isa, angle_of_attack=_attack))
    _motion = _inline(bind(spatial.motion, to_body=_to_body, to_world=_to_world))
    _output_row = _inline(bind(spatial.output_row, kinematics=_kinematics, angle_of_attack=_attack))
    _coefficients = compiled._coefficients

    @_inline
    def _rhs(y, args, t):
        """SpatialModel.rhs at time t; args = (constants (spatial.CONSTANT_NAMES), knots, poly,
        steady wind (5), gust table (4, n), heading, lateral)."""
        c, knots, poly, steady, gusts, heading, lateral = args
        air = _canopy_air(y, t, c, steady, gusts, spatial.NO_TURBULENCE, heading, lateral)
        return _motion(y, air, _coefficients(air[0], knots, poly), c)

    @_inline
    def _axpy(y, h, a):
        """y + h a for the 13 state values."""
        return (y[0] + h * a[0], y[1] + h * a[1], y[2] + h * a[2], y[3] + h * a[3], y[4] + h * a[4],
                y[5] + h * a[5], y[6] + h * a[6], y[7] + h * a[7], y[8] + h * a[8], y[9] + h * a[9],
                y[10] + h * a[10], y[11] + h * a[11], y[12] + h * a[12])

    @_inline
    def _rk4(y, h, args, t):
        """spatial.rk4's step, then the quaternion renormalised (spatial.normalised)."""
        h2 = 0.5 * h
        a = _rhs(y, args, t)
        b = _rhs(_axpy(y, h2, a), args, t + h2)
        c = _rhs(_axpy(y, h2, b), args, t + h2)
        d = _rhs(_axpy(y, h, c), args, t + h)
        h6 = h / 6.0
        y = (y[0] + h6 * (a[0] + 2.0 * (b[0] + c[0]) + d[0]),
             y[1] + h6 * (a[1] + 2.0 * (b[1] + c[1]) + d[1]),
             y[2] + h6 * (a[2] + 2.0 * (b[2] + c[2]) + d[2]),
             y[3] + h6 * (a[3] + 2.0 * (b[3] + c[3]) + d[3]),
             y[4] + h6 * (a[4] + 2.0 * (b[4] + c[4]) + d[4]),
             y[5] + h6 * (a[5] + 2.0 * (b[5] + c[5]) + d[5]),
             y[6] + h6 * (a[6] + 2.0 * (b[6] + c[6]) + d[6]),
             y[7] + h6 * (a[7] + 2.0 * (b[7] + c[7]) + d[7]),
             y[8] + h6 * (a[8] + 2.0 * (b[8] + c[8]) + d[8]),
             y[9] + h6 * (a[9] + 2.0 * (b[9] + c[9]) + d[9]),
             y[10] + h6 * (a[10] + 2.0 * (b[10] + c[10]) + d[10]),
             y[11] + h6 * (a[11] + 2.0 * (b[11] + c[11]) + d[11]),
             y[12] + h6 * (a[12] + 2.0 * (b[12] + c[12]) + d[12]))
        n = 1.0 / math.sqrt(y[6] * y[6] + y[7] * y[7] + y[8] * y[8] + y[9] * y[9])
        return (y[0], y[1], y[2], y[3], y[4], y[5], y[6] * n, y[7] * n, y[8] * n, y[9] * n, y[10],
                y[11], y[12])

    @_inline
    def _steps(t, y, h, n, args):
        """Up to n steps of h from time t; stops after the step that reaches the ground. Returns
        (state, steps taken, previous state)."""
        altitude0 = args[0][9]
        previous = y
        for k in range(n):
            previous = y
            y = _rk4(y, h, args, t)
            t += h
            if altitude0 - y[2] <= 0.0 < altitude0 - previous[2]:
                return y, k + 1, previous
        return y, n, previous

    @_jit
    def _advance(t, y, h, n, c, knots, poly, steady, gusts, heading, lateral):
        """_steps from (t, y), y the 13 state values."""
        return _steps(float(t), y, h, n, (c, knots, poly, steady, gusts, heading, lateral))

    @_inline
    def _within_limits(y, row, max_speed, max_omega):
        """True when the state is finite, its speeds (m/s) and |omega| (rad/s) within the limits,
        gamma < pi/2 and alpha_c < pi/2 (the relative wind not from behind the canopy)."""
        for i in range(13):
            if not -math.inf < y[i] < math.inf:
                return False
        omega2 = y[10] * y[10] + y[11] * y[11] + y[12] * y[12]
        return (abs(y[3]) <= max_speed and abs(y[4]) <= max_speed and abs(y[5]) <= max_speed
                and omega2 <= max_omega * max_omega and row[14] < HALF_PI and row[16] < HALF_PI)

    @_jit
    def _run_ahead(y, t, h, n, max_speed, max_omega, c, knots, poly, steady, gusts, heading,
                   lateral, times, states, rows):
        """Periods of n steps of h from (t, y), as many as ``times`` holds: after each, the time,
        the state and the output row (the air velocity at the end of the period). Stops before a
        period that reaches the ground or ends outside the limits. Returns the periods computed."""
        args = (c, knots, poly, steady, gusts, heading, lateral)
        altitude0, s = c[9], c[0]
        for j in range(times.shape[0]):
            z, _, _ = _steps(t, y, h, n, args)
            if altitude0 - z[2] <= 0.0:
                return j
            t_end = t
            for _ in range(n):                   # the same additions as Simulator.step
                t_end += h
            r = _kinematics(z, s)[2]
            w = _air_at(t_end, altitude0 - z[2] + r[2], steady, gusts, spatial.NO_TURBULENCE,
                        heading, lateral)
            row = _output_row(t_end, z, (w[0], w[1], w[2]), s)
            if not _within_limits(z, row, max_speed, max_omega):
                return j
            t = t_end
            times[j] = t
            for i in range(13):
                states[j, i] = z[i]
            for i in range(24):
                rows[j, i] = row[i]
            y = z
        return times.shape[0]


class CompiledSpatial:
    """The compiled integrator of one :class:`~parachute_sim.physics.spatial.SpatialModel`
    without turbulence: :meth:`advance` and :meth:`run_ahead` as those of
    :class:`~parachute_sim.physics.compiled.CompiledModel` (``air``: the run's
    :class:`~parachute_sim.physics.spatial.SpatialAirState`, or None: the parameters' steady wind)."""

    def __init__(self, model):
        self._consts = tuple(float(v) for v in model.constants())
        self._knots, self._poly = model.table.compiled_arrays()
        self._steady = tuple(float(v) for v in model.steady_wind)
        self._axes = model.heading, model.lateral

    def _air(self, air):
        if air is None:
            return self._steady, spatial.NO_GUSTS
        if air.turbulence is not None:
            raise ValueError("the compiled spatial integrator has no turbulence")
        return tuple(float(v) for v in air.steady), air.gust_table

    def advance(self, t: float, state, h: float, n: int, air=None):
        """Up to ``n`` steps of ``h`` s from (``t``, ``state``); stops after the step that reaches
        the ground. Returns (state, steps taken, state before the last step, the turbulence
        interval of the last step: :data:`~parachute_sim.physics.spatial.NO_TURBULENCE`)."""
        steady, gusts = self._air(air)
        y, k, previous = _advance(t, tuple(state), h, n, self._consts, self._knots, self._poly,
                                  steady, gusts, *self._axes)
        return y, k, previous, spatial.NO_TURBULENCE

    def run_ahead(self, t: float, state, h: float, n: int, count: int, max_speed: float,
                  max_omega: float, air=None):
        """``count`` periods of ``n`` steps of ``h`` s from (t, state) in one call, for as long as
        the motion stays inside the limits and above the ground. Returns (times, states, rows,
        runs): lists of the periods computed (possibly none); ``runs`` is empty (no turbulence)."""
        times, states, rows = np.empty(count), np.empty((count, 13)), np.empty((count, 24))
        steady, gusts = self._air(air)
        k = _run_ahead(tuple(state), float(t), h, n, max_speed, max_omega, self._consts,
                       self._knots, self._poly, steady, gusts, *self._axes, times, states, rows)
        return times[:k].tolist(), states[:k].tolist(), rows[:k].tolist(), np.empty((k, 9))


def make_compiled(model) -> CompiledSpatial | None:
    """The compiled integrator of the spatial ``model``, or None without numba."""
    return CompiledSpatial(model) if numba is not None else None
