"""The integration formulas, once: classic RK4, the ground-contact search, Dormand-Prince 5(4) and
the Adams-Bashforth-Moulton weights.

:func:`rk4` is written per state component, so the same step function steps a 6-tuple of floats
(:class:`~parachute_sim.physics.simulator.Simulator`), the rows of a (6, n) array of cases
(:mod:`~parachute_sim.physics.batch`) and, compiled by numba, the compiled backend
(:mod:`~parachute_sim.physics.compiled`). :func:`locate_contact` is the Illinois search the
Simulator and the batch both use for the instant within a step at which the load reaches the ground.
"""

from __future__ import annotations

import numpy as np


def rk4(rhs):
    """The classic Runge-Kutta step for ``dy/dt = rhs(y, args, t)`` on a 6-state:
    ``step(y, h, args=None, t=0.0)`` -> the state after ``h`` s from time ``t`` (s), a 6-tuple
    (``args``: constants passed through to ``rhs``, e.g. the compiled backend's arrays or the air;
    the stages are evaluated at t, t + h/2, t + h/2 and t + h).

    ``y`` is any 6-sequence (floats, or arrays of cases with ``h`` a float or an array per case);
    ``rhs`` returns 6 values. ``rhs`` is a closure variable rather than an argument so that numba,
    compiling the step for a compiled ``rhs``, calls it directly and can cache the result.
    """
    def step(y, h, args=None, t=0.0):
        y0, y1, y2, y3, y4, y5 = y
        h2 = 0.5 * h
        t_mid = t + h2
        a0, a1, a2, a3, a4, a5 = rhs(y, args, t)
        b0, b1, b2, b3, b4, b5 = rhs((y0 + h2 * a0, y1 + h2 * a1, y2 + h2 * a2, y3 + h2 * a3,
                                      y4 + h2 * a4, y5 + h2 * a5), args, t_mid)
        c0, c1, c2, c3, c4, c5 = rhs((y0 + h2 * b0, y1 + h2 * b1, y2 + h2 * b2, y3 + h2 * b3,
                                      y4 + h2 * b4, y5 + h2 * b5), args, t_mid)
        d0, d1, d2, d3, d4, d5 = rhs((y0 + h * c0, y1 + h * c1, y2 + h * c2, y3 + h * c3,
                                      y4 + h * c4, y5 + h * c5), args, t + h)
        h6 = h / 6.0
        return (y0 + h6 * (a0 + 2.0 * (b0 + c0) + d0), y1 + h6 * (a1 + 2.0 * (b1 + c1) + d1),
                y2 + h6 * (a2 + 2.0 * (b2 + c2) + d2), y3 + h6 * (a3 + 2.0 * (b3 + c3) + d3),
                y4 + h6 * (a4 + 2.0 * (b4 + c4) + d4), y5 + h6 * (a5 + 2.0 * (b5 + c5) + d5))
    return step


def rk4_step(rhs, y, h, args=None, t=0.0):
    """One RK4 step of ``h`` s from ``y`` at ``t`` for ``dy/dt = rhs(y, args, t)``:
    ``rk4(rhs)(y, h, args, t)``."""
    return rk4(rhs)(y, h, args, t)


def locate_contact(height, h: float, height0: float, tolerance: float = 1e-12) -> float:
    """The step length in (0, ``h``] (s) at which the load reaches the ground within one step.

    ``height(dt)`` is the load's altitude (m) after a step of ``dt`` s from the step's start, with
    ``height0`` = height(0) > 0 >= height(h). Illinois (modified regula falsi) search on the step
    length, so that neither end of the bracket goes stale; stops when the bracket is shorter than
    ``tolerance`` s or the altitude is exactly 0. Returns the bracket's lower-altitude end (at or
    just below the ground).
    """
    lo, hi = 0.0, h
    f_lo, f_hi = height0, height(h)
    side = 0
    for _ in range(100):
        mid = hi - f_hi * (hi - lo) / (f_hi - f_lo)
        if not (lo < mid < hi):
            mid = 0.5 * (lo + hi)
        f_mid = height(mid)
        if f_mid > 0.0:
            lo, f_lo = mid, f_mid
            if side == -1:
                f_hi *= 0.5
            side = -1
        else:
            hi, f_hi = mid, f_mid
            if side == 1:
                f_lo *= 0.5
            side = 1
        if hi - lo < tolerance or f_mid == 0.0:
            break
    return hi


# Dormand-Prince 5(4) (Dormand & Prince 1980), as in scipy's RK45
DP_A = ((),
        (1 / 5,),
        (3 / 40, 9 / 40),
        (44 / 45, -56 / 15, 32 / 9),
        (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
        (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656))
DP_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0)
DP_B = (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)
DP_E = (-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40)


def dopri_step(rhs, Y: np.ndarray, h, f0: np.ndarray | None = None, t: float = 0.0):
    """One Dormand-Prince 5(4) step of ``h`` s from time ``t`` (s) for states ``Y`` (6, n) with
    ``rhs(Y, None, t)`` -> (6, n): (Y_new, rhs(Y_new), error estimate (6, n)). ``f0`` is rhs(Y)
    when known."""
    K = [rhs(Y, None, t) if f0 is None else f0]
    for i in range(1, 6):
        dY = sum(a * k for a, k in zip(DP_A[i], K))
        K.append(rhs(Y + h * dY, None, t + DP_C[i] * h))
    Y_new = Y + h * sum(b * k for b, k in zip(DP_B, K))
    f_new = rhs(Y_new, None, t + h)
    K.append(f_new)
    err = h * sum(e * k for e, k in zip(DP_E, K))
    return Y_new, f_new, err


#: Adams-Bashforth (order 6, explicit) and Adams-Moulton (order 6, implicit) weights, /1440
AB6 = np.array([4277.0, -7923.0, 9982.0, -7298.0, 2877.0, -475.0]) / 1440.0
AM6 = np.array([475.0, 1427.0, -798.0, 482.0, -173.0, 27.0]) / 1440.0
