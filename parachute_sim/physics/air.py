"""The air a run flies through: steady wind, a wind input, 1-cosine gusts and Dryden turbulence.

:class:`AirState` is part of a run's state (the :class:`~parachute_sim.physics.simulator.Simulator`
holds one; its model reads it for the output rows): the steady wind of the parameters (or a wind
input replacing it), the gusts started so far and the turbulence's samples.

Turbulence sampling (:mod:`~parachute_sim.physics.turbulence`): on the fixed grid t_k = k dt,
dt = the integration step. An integration step from t to t + h (h <= dt) uses the grid interval
[t_j, t_j+1] that holds its midpoint t + h/2: before the step, the samples up to j + 1 are generated,
each new one from the state at the step's start (V = the canopy's airspeed v_c, h = the canopy's
height); with steps of dt on the grid that is "sample k+1 generated at t_k from the state there".
Inside the step the turbulence is linear between the samples j and j+1 and its Dw/Dt is that line's
slope, so the stages of RK4 see a continuous w(t). The adaptive method integrates one grid interval
at a time and generates the next sample at each grid point the same way.
"""

from __future__ import annotations

import math

import numpy as np

from parachute_sim.physics.equations import canopy_height, canopy_kinematics
from parachute_sim.physics.turbulence import DrydenTurbulence, advance_to_kernel
from parachute_sim.physics.wind import NO_GUSTS, Gust, air_velocity_scalar

#: The still-air turbulence arguments: no turbulence (t0, dt, u0, u1, w0, w1).
NO_TURBULENCE = (0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
_EMPTY = np.zeros(0)
_EMPTY3 = np.zeros(3)
_EMPTY11 = np.zeros(11)
_EMPTY_NOISE = np.zeros((1, 3))


class AirState:
    """The air of one run. ``steady`` is (wind_speed m/s, reference height m, exponent, power_law
    1.0/0.0, wind_vertical m/s) of the parameters, or (w_y, w_up) of :meth:`set_wind_input`
    (uniform, no inertial term); ``gusts`` the 1-cosine gusts (:class:`~parachute_sim.physics.wind.Gust`);
    ``turbulence`` a :class:`~parachute_sim.physics.turbulence.DrydenTurbulence` or None."""

    def __init__(self, params, dt: float, altitude0: float, s: float):
        self.dt = float(dt)
        self.gusts: list[Gust] = []
        self.gust_table = NO_GUSTS
        self.wind_input: tuple[float, float] | None = None
        self.turbulence = None
        self._level_seed = None
        self.set_params(params, 0.0, altitude0, s)

    # -- configuration ----------------------------------------------------------------------------

    def set_params(self, params, t: float, altitude0: float, s: float) -> None:
        """Take the steady wind and turbulence of ``params`` (at time ``t`` s); a new turbulence level
        or seed starts a new turbulence stream at the grid point at or before ``t``."""
        self._params_steady = (params.wind_speed, params.wind_reference_height, params.wind_exponent,
                               1.0 if params.wind_profile == "power_law" else 0.0, params.wind_vertical)
        self._update_steady()
        self.altitude0, self.s = altitude0, s
        level_seed = (params.turbulence, params.turbulence_seed)
        if level_seed != self._level_seed:
            self._level_seed = level_seed
            self._start_turbulence(t, altitude0 - s)

    def _start_turbulence(self, t: float, h: float) -> None:
        level, seed = self._level_seed
        if level == "none":
            self.turbulence = None
            self.run, self.k0 = np.zeros(6), 0
            return
        turb = DrydenTurbulence(level, seed, self.dt, h)
        self.turbulence = turb
        self.k0 = max(0, math.floor(t / self.dt + 1e-9))        # grid index of sample 0
        u, w = turb.sample
        self.run = np.array([0.0, 0.0, u, w, u, w])

    def _update_steady(self) -> None:
        if self.wind_input is None:
            self.steady = self._params_steady
        else:
            self.steady = (self.wind_input[0], 1.0, 0.0, 0.0, self.wind_input[1])

    def set_wind_input(self, w_y: float | None, w_up: float | None = None) -> None:
        """Replace the steady wind by a uniform (w_y, w_up) in m/s (a step, no inertial term);
        ``None`` restores the parameters' steady wind."""
        self.wind_input = None if w_y is None else (float(w_y), float(w_up or 0.0))
        self._update_steady()

    def add_gust(self, gust: Gust) -> None:
        """Add a 1-cosine gust (overlapping gusts add)."""
        self.gusts.append(gust)
        self._gust_table()

    def _gust_table(self) -> None:
        g = self.gusts
        self.gust_table = (np.array([[x.start for x in g], [x.duration for x in g],
                                     [x.amplitude for x in g],
                                     [float(x.direction == "vertical") for x in g]], float)
                           if g else NO_GUSTS)

    def forget_gusts_before(self, t: float) -> None:
        """Drop the gusts over by ``t`` (s)."""
        self.gusts = [g for g in self.gusts if g.start + g.duration >= t]
        self._gust_table()

    def restart_turbulence_if_before(self, t: float, h: float) -> None:
        """A run going back in time (``t`` before the newest sample's interval) restarts the
        turbulence stream from its seed at ``t``."""
        if self.turbulence is not None and t < (self.run[0] - 1.0 + self.k0) * self.dt - 1e-9:
            self._start_turbulence(t, h)

    @property
    def still(self) -> bool:
        """True when the air has no gusts and no turbulence (Dw/Dt = 0 throughout)."""
        return self.turbulence is None and not self.gusts

    # -- the turbulence samples -------------------------------------------------------------------

    def segment_index(self, t: float, h: float) -> int:
        """Sample index (of this stream) at the start of the grid interval holding t + h/2."""
        return math.floor((t + 0.5 * h) / self.dt) - self.k0

    def kernel_args(self, extra_samples: int):
        """The compiled backend's turbulence arguments (run, z, coef, noise, dt, w20, poe, table)
        with noise rows for ``extra_samples`` more samples."""
        turb = self.turbulence
        if turb is None:
            return (self.run, _EMPTY3, _EMPTY11, _EMPTY_NOISE, self.dt, 0.0, _EMPTY, _EMPTY)
        noise, row = turb.reserve(int(self.run[1]), max(extra_samples, 1))
        self.run[1] = row
        dt, w20, poe, table = turb.kernel_constants()
        return (self.run, turb._state, turb._coef, noise, dt, w20, poe, table)

    def prepare_step(self, t: float, h: float, state) -> tuple:
        """Generate the turbulence samples the step from ``t`` over ``h`` s needs (from ``state``)
        and return the turbulence arguments (t0, dt, u0, u1, w0, w1) of that step."""
        if self.turbulence is None:
            return NO_TURBULENCE
        j = self.segment_index(t, h)
        if j < 0:
            j = 0
        if self.run[0] < j + 1:
            run, z, coef, noise, dt, w20, poe, table = self.kernel_args(int(j + 1 - self.run[0]))
            v_x, v_y, omega, gamma, x, _ = state
            _, v_c, _, _, cos_g = canopy_kinematics(v_x, v_y, omega, gamma, self.s)
            advance_to_kernel(run, z, coef, noise, float(j + 1), v_c,
                              canopy_height(self.altitude0, x, self.s, cos_g), dt, w20, poe, table,
                              np.zeros((2, 1)))
        return self.segment()

    def segment(self) -> tuple:
        """(t0, dt, u0, u1, w0, w1): the newest interval of the turbulence (NO_TURBULENCE without)."""
        if self.turbulence is None:
            return NO_TURBULENCE
        run = self.run
        return ((run[0] - 1.0 + self.k0) * self.dt, self.dt, float(run[2]), float(run[4]),
                float(run[3]), float(run[5]))

    def restore(self, snapshot) -> None:
        """Set the turbulence's run array and filter state to ``snapshot`` (9 floats: run, then
        z), as recorded after a period of the compiled look-ahead."""
        if self.turbulence is not None:
            self.run[:] = snapshot[:6]
            self.turbulence._state[:] = snapshot[6:9]

    # -- the air velocity -------------------------------------------------------------------------

    def at(self, t: float, h: float, turbulence: tuple | None = None) -> tuple:
        """(w_y, w_up, dw_y/dt, dw_up/dt) in m/s and m/s^2 at time ``t`` (s), canopy height ``h`` (m),
        with the turbulence of the newest interval (or ``turbulence`` = (t0, dt, u0, u1, w0, w1))."""
        return air_velocity_scalar(t, h, *self.steady, self.gust_table,
                                   *(self.segment() if turbulence is None else turbulence))
