"""The fixed-step stepper of one flight: :class:`Simulator` (RK4 at ``integration_step``, kicks and
parameter changes at step boundaries, ground contact located within a step) and :func:`model_of`.

Only the flight engine (:mod:`parachute_sim.physics.engine`) drives it; its look-ahead
(``run_ahead``, ``take``, ``settle``) is the engine's private detail.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from parachute_sim.physics import registry
from parachute_sim.physics.air import AirState
from parachute_sim.physics.drop import DropFlight
from parachute_sim.physics.equations import HALF_PI
from parachute_sim.physics.errors import InputError, ParachuteSimError
from parachute_sim.physics.integrators import locate_contact
from parachute_sim.physics.model import ParachuteModel
from parachute_sim.physics.parameters import Parameters
from parachute_sim.physics.wind import Gust

#: Default fixed integration step in s (see BENCHMARKS.md for the accuracy against the reference).
DEFAULT_STEP = 0.02
#: Default tolerances of the adaptive method.
DEFAULT_RTOL = 1e-10
DEFAULT_ATOL = 1e-10


class GammaLimitError(ParachuteSimError, ValueError):
    """A gamma kick that would take |gamma| to pi/2 or beyond."""


def model_of(params: Parameters) -> ParachuteModel:
    """The model ``params.model`` names for ``params`` (:func:`~parachute_sim.physics.registry.model_of`)."""
    return registry.model_of(params)


@dataclass
class Simulator:
    """Fixed-step stepper: ``t`` (s), ``state`` (tuple, the model's ``state_names``: the planar
    :data:`~parachute_sim.physics.model.STATE_NAMES` or the spatial
    :data:`~parachute_sim.physics.spatial.STATE_NAMES`, by ``params.model``).

    ``step(duration)`` advances by whole integration steps; ``ground_contact`` holds the contact
    time once the load has reached the ground (the state is then at contact and stepping stops).

    The air (:class:`~parachute_sim.physics.air.AirState`, ``air``) is part of the run's state: the
    parameters' steady wind or a wind input (:meth:`set_wind_input`), the 1-cosine gusts
    (:meth:`add_wind_gust`) and the turbulence samples; the model reads it for its output rows
    (``model.air``; a spatial run's is a :class:`~parachute_sim.physics.spatial.SpatialAirState`).
    The planar state's velocities are relative to the air, the spatial state's earth-frame.
    """

    params: Parameters
    integration_step: float = DEFAULT_STEP
    #: The model of ``params``, or None to build it (pass one already loaded and compiled, as the
    #: node does, to build a simulator without loading the coefficient table again).
    model: ParachuteModel | None = None
    t: float = field(init=False, default=0.0)
    _state: tuple = field(init=False, repr=False)
    ground_contact: float | None = field(init=False, default=None)
    #: The flight's drop (its phases, drag area and apparent mass at a time; start 'steady': open).
    drop: DropFlight = field(init=False, repr=False, compare=False)
    air: AirState = field(init=False, repr=False, compare=False)
    _rk4: tuple = field(init=False, default=(None, None), repr=False, compare=False)
    _ahead: list | None = field(init=False, default=None, repr=False, compare=False)
    _unsettled: bool = field(init=False, default=False, repr=False, compare=False)

    def __post_init__(self):
        if not (self.integration_step > 0.0 and math.isfinite(self.integration_step)):
            raise InputError(f"integration_step must be a positive number of seconds, "
                             f"got {self.integration_step}")
        if self.model is None:
            self.model = model_of(self.params)
        self.air = self.model.make_air(self.integration_step)
        self.model.air = self.air
        self._new_drop(0.0)
        self._state = self.model.initial_state()
        self._contact_at_start()

    @property
    def state(self) -> tuple:
        """The state: planar (v_x, v_y, omega, gamma, x, y), velocities relative to the air (m/s,
        rad/s), gamma (rad), the load's earth-fixed position (m); spatial the 13 values of
        :data:`~parachute_sim.physics.spatial.STATE_NAMES`."""
        return self._state

    @state.setter
    def state(self, value) -> None:
        self._state = value

    def _follow_ahead(self) -> None:
        """When (t, state) is a period of the last :meth:`run_ahead`, bring the air (the
        turbulence's samples) to the end of that period."""
        ahead = self._ahead
        if ahead is not None:
            times, states, runs, cursor = ahead
            state = list(self._state)
            for k in range(cursor, len(times)):
                if times[k] == self.t and states[k] == state:
                    self.air.restore(runs[k])
                    ahead[3] = k + 1
                    return

    def reset(self, t: float = 0.0) -> None:
        """Restart from the initial state (steady descent deflected by gamma0, relative to the air)
        at time ``t``. The air is the air: the gusts still active at ``t`` and the turbulence
        stream are kept (going back in time restarts the turbulence from its seed); a wind input
        stays in force."""
        self.t = t
        self._ahead = None
        self._new_drop(t)
        self.state = self.model.initial_state()
        self.ground_contact = None
        self.air.forget_gusts_before(t)
        self.air.restart_turbulence_if_before(t, self.model.altitude0 - self.model.s)
        self._contact_at_start()

    def _new_drop(self, t: float) -> None:
        """The drop of a flight that starts (is released) at ``t`` (s)."""
        self.drop = DropFlight(self.params, self.model.table.C_D0, release_t=t)
        self.model.drop = self.drop

    def _contact_at_start(self) -> None:
        """A start at or below the ground (``altitude`` 0) is a ground contact at its time."""
        if self.altitude <= 0.0:
            self._land(self.t)

    def _land(self, t: float) -> None:
        """Ground contact at ``t`` (s)."""
        self.ground_contact = t
        self.drop.landed(t)

    def set_params(self, params: Parameters, model: ParachuteModel | None = None) -> None:
        """Change the parameters, keeping the current state (applies from the next step); the
        steady wind and turbulence follow the new values. ``model``: the model of ``params``
        when it is already loaded (else it is built). ``params.model`` cannot change (the state
        is the model's): InputError."""
        if params.model != self.params.model:
            raise InputError(f"parameter 'model' cannot change during a run (it is "
                             f"{self.params.model!r}); it is set at the start only")
        self.model = model_of(params) if model is None else model
        self.params = params
        self.air.set_params(params, self.t, self.model.altitude0, self.model.s)
        self.model.air = self.air
        self.drop.set_params(params, self.model.table.C_D0)
        self.model.drop = self.drop
        self._ahead = None
        if self.ground_contact is None and self.altitude <= 0.0:
            # a new altitude that puts the ground at or above the load: contact now
            self._land(self.t)

    def set_integration_step(self, integration_step: float) -> None:
        """The longest RK4 step from now on (s, > 0)."""
        if not (integration_step > 0.0 and math.isfinite(integration_step)):
            raise InputError(f"integration_step must be a positive number of seconds, "
                             f"got {integration_step}")
        self.integration_step = integration_step
        self._ahead = None

    def take(self, t: float, state, settle: bool = True) -> None:
        """Take a period that :meth:`run_ahead` computed: time ``t`` (s) and ``state`` (its
        values); the turbulence follows that period. ``settle=False`` defers bringing the air to
        that period (a few us) until :meth:`settle`: the node takes a period every tick and settles
        only before anything else uses the simulator."""
        self.t, self._state = t, state
        if settle:
            self._follow_ahead()
        else:
            self._unsettled = True

    def settle(self) -> None:
        """Bring the air (the turbulence's samples) to the period last taken with
        ``take(settle=False)``; nothing when there is none."""
        if self._unsettled:
            self._unsettled = False
            self._follow_ahead()

    def snapshot(self) -> tuple:
        """(t, state, ground_contact, the drop's): what :meth:`restore` puts back (e.g. the last
        good state after a step that left the model's domain)."""
        return self.t, self.state, self.ground_contact, self.drop.snapshot()

    def restore(self, snapshot: tuple) -> None:
        """Put back a :meth:`snapshot` (time, state, ground contact, the drop's schedule; the air's
        gusts are kept)."""
        self.t, self._state, self.ground_contact, drop = snapshot
        self.drop.restore(drop)
        self._ahead = None

    def apply_gust(self, delta_gamma: float, delta_omega: float = 0.0, azimuth: float = 0.0) -> None:
        """A gamma kick about the load point (the model's ``kicked``): the load's earth velocity is
        kept and w is unchanged. Planar (:func:`~parachute_sim.physics.model.kick`): in its plane,
        the relative velocity turns, ``azimuth`` is ignored; spatial
        (:meth:`~parachute_sim.physics.spatial.SpatialModel.kicked`): around the horizontal axis
        perpendicular to ``azimuth`` (rad, counter-clockwise from east), tilting the axis toward it.

        Raises :class:`GammaLimitError` and changes nothing when |gamma| after it >= pi/2.
        """
        state, new_gamma = self.model.kicked(self.state, delta_gamma, delta_omega, azimuth)
        if not (abs(new_gamma) < HALF_PI):
            raise GammaLimitError(
                f"kick of {delta_gamma:g} rad would take gamma to {new_gamma:g} rad; "
                f"|gamma| must stay below pi/2 = {0.5 * math.pi:.6f} rad")
        self.state = state

    def add_wind_gust(self, amplitude: float, duration: float, direction: str = "horizontal") -> float:
        """Start a 1-cosine gust now (at ``t``, the next step boundary): signed ``amplitude`` (m/s),
        ``duration`` (s, > 0), ``direction`` 'horizontal' (along y'; spatial: toward
        ``wind_direction``) or 'vertical' (up); overlapping
        gusts add. Returns its start time (s). Bad values raise InputError."""
        self.air.add_gust(Gust(self.t, float(duration), float(amplitude), direction))
        return self.t

    def set_wind_input(self, w_y: float | None, w_up: float = 0.0) -> None:
        """Replace the steady wind by a uniform air velocity (``w_y`` along y' (spatial: toward
        ``wind_direction``), ``w_up`` up, m/s)
        until called again (a step: no inertial term); ``w_y`` None restores the parameters'
        steady wind."""
        self.air.set_wind_input(w_y, w_up)

    @property
    def wind(self) -> tuple:
        """The air velocity at the canopy centre now, m/s: planar (w_y, w_up), spatial (w_east,
        w_north, w_up)."""
        return self.model.wind(self.t, self.state)[:self.model.air_components]

    @property
    def altitude(self) -> float:
        """Altitude of the load above the ground in m."""
        return self.model.altitude0 - self.state[self.model.depth_index]

    def step(self, duration: float | None = None) -> int:
        """Advance by ``duration`` s (default one integration step) and return the steps taken.

        ``duration`` is split into n = ceil(duration / integration_step) equal steps, so time
        advances by exactly ``duration`` with steps no longer than ``integration_step``. Stops
        early at ground contact (the state is then the state at contact).
        """
        h, n = self._substeps(duration)
        if self.ground_contact is not None:
            return 0
        model, air = self.model, self.air
        altitude0, depth = model.altitude0, model.depth_index
        compiled = model.compiled
        if compiled is not None:                 # compiled RK4: the same steps, in one call
            y, k, previous, interval = compiled.advance(self.t, self.state, h, n, air)
            t = self.t
            for _ in range(k - 1):
                t += h
            if altitude0 - y[depth] <= 0.0 < altitude0 - previous[depth]:
                args = (air.steady, air.gust_table, interval)
                self.t, self.state = self._locate_contact(previous, t, h, args)
                self._land(self.t)
            else:
                self.t = t + h
                self.state = y
            return k
        rk4_model, rk4_step_ = self._rk4
        if rk4_model is not model:               # the RK4 step of this model, made once
            rk4_step_ = model.fixed_step()
            self._rk4 = model, rk4_step_
        if self.drop.active:
            return self._step_drop(rk4_step_, h, n)
        y, t = self.state, self.t
        for i in range(n):
            args = (air.steady, air.gust_table, air.prepare_step(t, h, y))
            y_new = rk4_step_(y, h, args, t)
            if altitude0 - y_new[depth] <= 0.0 < altitude0 - y[depth]:
                self.t, self.state = self._locate_contact(y, t, h, args)
                self._land(self.t)
                return i + 1
            y, t = y_new, t + h
            self.t = t
            self.state = y
        return n

    def _step_drop(self, rk4_step_, h: float, n: int) -> int:
        """:meth:`step`'s n steps of ``h`` s of a drop: at each step boundary the transitions due
        (:meth:`~parachute_sim.physics.drop.DropFlight.at_boundary`), and a step that holds one of
        the schedule's events taken in two, to it and from it (the drag area has a kink there);
        the step grid is kept."""
        model, air, drop = self.model, self.air, self.drop
        altitude0, depth = model.altitude0, model.depth_index
        y, t = self.state, self.t
        for i in range(n):
            t_end = t + h
            args = (air.steady, air.gust_table, air.prepare_step(t, h, y))
            while True:
                drop.at_boundary(t, altitude0 - y[depth], lambda t=t, y=y: model.airspeed(t, y))
                inside = drop.next_inside(t, t_end)
                t_next = t_end if inside is None else inside
                y_new = rk4_step_(y, t_next - t, args, t)
                if altitude0 - y_new[depth] <= 0.0 < altitude0 - y[depth]:
                    self.t, self.state = self._locate_contact(y, t, t_next - t, args)
                    self._land(self.t)
                    return i + 1
                y, t = y_new, t_next
                if inside is None:
                    break
            # what falls due at the step's end is taken there: its row shows it
            drop.at_boundary(t, altitude0 - y[depth], lambda t=t, y=y: model.airspeed(t, y))
            self.t = t
            self.state = y
        return n

    def drop_boundary(self) -> None:
        """Take the drop's transitions due now (a flight stepped from outside: the adaptive one)."""
        t, y = self.t, self.state
        self.drop.at_boundary(t, self.altitude, lambda: self.model.airspeed(t, y))

    def _substeps(self, duration: float | None) -> tuple[float, int]:
        """(h, n): ``duration`` as n equal steps no longer than ``integration_step``."""
        if duration is None:
            return self.integration_step, 1
        n = max(1, math.ceil(duration / self.integration_step - 1e-9))
        return duration / n, n

    def run_ahead(self, duration: float, count: int, max_speed: float, max_omega: float,
                  max_steps: int | None = None, table: bool = False):
        """The next ``count`` periods of ``duration`` s (fewer, at least one, when ``max_steps``
        RK4 steps would not cover them), computed in one call without changing the
        simulator: lists (times, states, rows), each row the model's output row (the 18 values of
        :data:`~parachute_sim.physics.model.OUTPUT_NAMES`, or the spatial model's 24). Each period
        is what :meth:`step` would take (the same steps, the same results, the same turbulence
        samples); the lists stop before a period that reaches the ground or ends outside the
        look-ahead's limits (speeds in m/s, omega in rad/s; planar v_x > 0, |gamma| < pi/2; spatial
        gamma and alpha_c < pi/2, which may be inside the model's own domain; finite), which
        :meth:`step` must then take. Setting ``t`` and then
        ``state`` to a period's values takes that period (the turbulence's samples follow). None
        without the compiled integrator (no numba, or ``PARACHUTE_SIM_COMPILED=0``). With
        ``table``, the rows also as one array (n, columns), a fourth value.
        """
        compiled = self.model.compiled
        if compiled is None or self.ground_contact is not None:
            return None
        h, n = self._substeps(duration)
        if max_steps is not None:
            count = max(1, min(count, max_steps // n))
        times, states, rows, runs = compiled.run_ahead(self.t, self.state, h, n, count, max_speed,
                                                        max_omega, self.air)
        self._ahead = [times, states, runs, 0] if self.air.turbulence is not None else None
        return (times, states, rows.tolist()) + ((rows,) if table else ())

    def _locate_contact(self, y0, t0: float, h: float, args):
        """(time, state) of ground contact within the RK4 step of ``h`` s from (t0, y0)."""
        step, altitude0, depth = self.model.fixed_step(), self.model.altitude0, self.model.depth_index

        def height(dt):
            return altitude0 - step(y0, dt, args, t0)[depth]
        dt = locate_contact(height, h, altitude0 - y0[depth])
        return t0 + dt, step(y0, dt, args, t0)
