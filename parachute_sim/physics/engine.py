"""The flight engine: the one owner of a flight's rules, under every front end.

:class:`FlightEngine` flies one flight in publish periods (:attr:`FlightSetup.publish_period_ns`),
each split into equal integration steps no longer than ``integration_step``; events
(:class:`~parachute_sim.physics.scenario.ScenarioEvent` of the kinds :data:`EVENT_KINDS`), from its
timeline or applied now, take effect at step boundaries through one dispatcher; ground contact ends
the flight or, with ``auto_reset``, restarts it; the turbulence grid and the compiled look-ahead are
private. :func:`flight_setup` turns parameter values by name into a :class:`FlightSetup`.
The node's run core, ``rerun``, ``simulate``, ``scenario``, the batch path and Monte Carlo fly
through it (docs/architecture.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from parachute_sim.physics import registry
from parachute_sim.physics.errors import ParachuteSimError
from parachute_sim.physics.model import MAX_OMEGA, MAX_SPEED, Model
from parachute_sim.physics.parameters import ParameterError, Parameters, parameter_specs
from parachute_sim.physics.scenario import ScenarioEvent
from parachute_sim.physics.stepper import GammaLimitError, Simulator, model_of

#: The event kinds, each with one name in code, on ``~/events`` and in scenario files.
EVENT_KINDS = ("kick", "wind_gust", "wind_input", "set", "reset", "deploy")
#: Tolerance (s) of an event's time against a step boundary.
EVENT_TIME_TOLERANCE = 1e-9
#: Publish periods computed ahead in one call of the compiled integrator, and the most RK4 steps
#: one call may take (about 3 ms), so that a request never waits long for the flight.
LOOKAHEAD_PERIODS = 200
LOOKAHEAD_STEPS = 2_000
#: The rules of a flight that are parameters beside the physics.
RULE_NAMES = ("integration_step", "publish_rate", "duration", "auto_reset")


@dataclass(frozen=True)
class FlightSetup:
    """What a flight flies by: ``physics`` and its loaded ``model``, ``integration_step`` (s, the
    longest RK4 step), ``publish_period_ns`` (the period of the samples, ns), ``duration_ns`` (0 for
    none), ``auto_reset`` (restart at ground contact). The node's Settings has the same fields."""

    physics: Parameters
    model: Model = field(compare=False, repr=False)
    integration_step: float
    publish_period_ns: int
    duration_ns: int = 0
    auto_reset: bool = False


def flight_setup(values: dict) -> FlightSetup:
    """A :class:`FlightSetup` of parameter ``values`` by name (the physics among them and the
    rules :data:`RULE_NAMES`; missing ones take their defaults); raises ParameterError."""
    specs = parameter_specs()
    rules = {n: specs[n].coerce(values.get(n, specs[n].default)) for n in RULE_NAMES}
    physics = Parameters.create({n: v for n, v in values.items()
                                 if n in specs and specs[n].group == "physics"})
    return FlightSetup(physics=physics, model=model_of(physics),
                       integration_step=rules["integration_step"],
                       publish_period_ns=max(1, int(round(1e9 / rules["publish_rate"]))),
                       duration_ns=int(round(rules["duration"] * 1e9)), auto_reset=rules["auto_reset"])


@dataclass(frozen=True)
class Occurrence:
    """An event as the flight took it: at ``t_ns`` (the step boundary), from ``source`` ('scenario',
    'auto_reset' or the caller's name), ``applied`` or refused (``message`` says why), and the
    ``values`` it left (a kick: ``gamma`` after it; a wind gust: its start ``t0``)."""

    t_ns: int
    event: ScenarioEvent
    source: str
    applied: bool
    message: str = ""
    values: dict = field(default_factory=dict)
    #: the refusal's exception (None when applied)
    error: Exception | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Upcoming:
    """The rows computed ahead: ``table`` (n, columns) of output rows one publish period of
    ``period_ns`` apart, ``index`` the row of the current state."""

    table: Any
    index: int
    period_ns: int


class _Lookahead:
    __slots__ = ("after", "period_ns", "times", "states", "rows", "table", "index")

    def __init__(self, after, period_ns: int, computed):
        self.after, self.period_ns = after, period_ns
        self.times, self.states, self.rows, self.table = computed
        self.index = 0


def _substeps(period: float, step: float) -> tuple[float, int]:
    """(h, n): a period of ``period`` s as n equal steps no longer than ``step`` s."""
    n = max(1, math.ceil(period / step - 1e-9))
    return period / n, n


class FlightEngine:
    """One flight (see the module docstring).

    ``values``: the parameter values by name; ``events``: the timeline, in time order; ``on_event``
    is called with each :class:`Occurrence` right after the event (the state is then the one it
    left, :attr:`t_ns` its step boundary); ``resolve`` turns the merged values of a ``set`` into a
    setup (default :func:`flight_setup`; raise ParameterError to refuse it); ``setup``: the setup
    of ``values`` when already resolved; ``period_s``: the publish period in s when it must be
    exactly that float (else publish_period_ns * 1e-9); ``stepper_time``: the rows' time and a
    reset's are the stepper's own float sum of its steps (a table's flight, equal bit for bit to
    stepping by hand) instead of :attr:`t_ns` (the node's stamps).
    """

    def __init__(self, values: dict, events=(), on_event: Callable | None = None,
                 resolve: Callable = flight_setup, setup=None, period_s: float | None = None,
                 stepper_time: bool = False):
        self.values = dict(values)
        self._resolve = resolve
        self.setup = setup if setup is not None else resolve(self.values)
        s = self.setup
        self._sim = Simulator(s.physics, s.integration_step, model=s.model)
        self._period_s = period_s
        self._stepper_time = stepper_time
        self._timeline = list(events)
        self.on_event = on_event
        self.t_ns = 0
        #: the last period ended at ground contact
        self.contact = False
        #: the time (s) of the first ground contact, or None
        self.first_contact: float | None = None
        #: why the flight has ended ('duration', 'ground_contact'), or None
        self.ended: str | None = None
        #: why the last period failed (the state is the last good one), or None
        self.failure: str | None = None
        self._ahead: _Lookahead | None = None
        self._reset_due = False
        #: the drop's transitions so far (:class:`~parachute_sim.physics.drop.DropEvent`)
        self.drop_log: list = []
        self._names = tuple(s.model.output_names)
        self._t_col = self._names.index("t")
        #: the flight starts on the ground: the first advance reports the contact
        self._landed_at_start = self._sim.ground_contact is not None
        if self._landed_at_start:
            self._landed()

    # -- what the flight is now ----------------------------------------------------------------

    @property
    def model(self) -> Model:
        """The model flown (its ``output_names`` are the rows' columns)."""
        return self._sim.model

    @property
    def params(self) -> Parameters:
        return self._sim.params

    @property
    def t(self) -> float:
        """The simulation time of the state, s (the step grid's own float)."""
        return self._sim.t

    @property
    def state(self) -> tuple:
        self._sim.settle()
        return self._sim.state

    @property
    def altitude(self) -> float:
        """The load's altitude above the ground, m."""
        return self._sim.altitude

    @property
    def landed(self) -> bool:
        """The load is on the ground (no auto_reset yet)."""
        return self._sim.ground_contact is not None

    def row(self) -> list:
        """The output row of the current state at :attr:`t_ns`."""
        self._catch_up()
        self._sim.settle()
        return list(self._sim.model.output_row(self._now(), self._sim.state))

    def _now(self) -> float:
        """The time (s) of the rows and of a reset."""
        return self._sim.t if self._stepper_time else self.t_ns * 1e-9

    def value(self, row, name: str, default=None):
        """The column ``name`` of an output ``row``, or ``default`` when the model has none."""
        return row[self._names.index(name)] if name in self._names else default

    def upcoming(self) -> Upcoming | None:
        """The rows computed ahead, when the current state is one of them; else None."""
        ahead = self._ahead
        if ahead is None or ahead.index == 0 or ahead.after is not self._sim.state:
            return None
        return Upcoming(ahead.table, ahead.index - 1, ahead.period_ns)

    # -- events --------------------------------------------------------------------------------

    def schedule(self, events) -> None:
        """Add ``events`` to the timeline (kept in time order)."""
        self._timeline = sorted(self._timeline + list(events), key=lambda e: e.t)

    def apply(self, event: ScenarioEvent, source: str) -> Occurrence:
        """Apply ``event`` now, at the current step boundary (its ``t`` is not read)."""
        self._catch_up()
        return self._dispatch(event, source)

    def start_at(self, t: float, state) -> None:
        """Start the flight at ``t`` (s) in ``state`` (the model's state) instead of the initial
        state at 0, the timeline's events before ``t`` dropped: a flight that starts where a
        measured one does."""
        self._sim.take(float(t), tuple(state))
        self.t_ns = int(round(t * 1e9))
        self._ahead = None
        self._timeline = [e for e in self._timeline if e.t >= t - EVENT_TIME_TOLERANCE]

    def reconfigure(self, setup, changes: dict) -> None:
        """Put an already resolved ``setup`` of the values ``changes`` (by name) in force,
        keeping the state (a live parameter change)."""
        self._catch_up()
        self.values.update(changes)
        self._use(setup)

    def _dispatch(self, event: ScenarioEvent, source: str) -> Occurrence:
        kind, v = event.kind, event.values
        self._sim.settle()                 # the air at the state's period, before any change
        try:
            values = getattr(self, "_do_" + kind)(v, source)
        except (ParachuteSimError, ParameterError) as exc:
            occ = Occurrence(self.t_ns, event, source, False, str(exc), error=exc)
        else:
            occ = Occurrence(self.t_ns, event, source, True, "", values)
        if self.on_event is not None:
            self.on_event(occ)
        return occ

    def _do_kick(self, v: dict, source: str) -> dict:
        dg, dw, azimuth = v["delta_gamma"], v["delta_omega"], v.get("azimuth", 0.0)
        if not (math.isfinite(dg) and math.isfinite(dw)):
            raise ParachuteSimError(f"delta_gamma = {dg} and delta_omega = {dw}: the kick must be "
                                    "finite, with |gamma + delta_gamma| < pi/2")
        refusal = registry.kick_refusal(registry.kind(self.params.model), azimuth)
        if refusal is not None:
            raise ParachuteSimError(f"the kick's azimuth {azimuth:g} rad {refusal.reason}"
                                    if refusal.of_azimuth else refusal.reason)
        self._sim.apply_gust(dg, dw, azimuth)
        self._ahead = None
        return self._gamma()

    def _gamma(self) -> dict:
        """``{"gamma": rad}`` of the state now, empty for a model without a swing angle."""
        return {"gamma": self.value(self.row(), "gamma")} if "gamma" in self._names else {}

    def _do_wind_gust(self, v: dict, source: str) -> dict:
        amplitude, duration = v["amplitude"], v["duration"]
        if not (math.isfinite(amplitude) and math.isfinite(duration) and duration > 0):
            raise ParachuteSimError(f"amplitude = {amplitude} m/s and duration = {duration} s: a "
                                    "wind gust needs a finite amplitude and a finite duration > 0")
        try:
            t0 = self._sim.add_wind_gust(amplitude, duration, v["direction"])
        except ParachuteSimError as exc:
            raise ParachuteSimError(f"wind gust: {exc}") from None
        self._ahead = None
        return {"t0": t0}

    def _do_wind_input(self, v: dict, source: str) -> dict:
        w_y, w_up = v["w_y"], v["w_up"]
        if not (math.isfinite(w_y) and math.isfinite(w_up)):
            raise ParachuteSimError(f"w_y = {w_y} and w_up = {w_up}: the wind input must be finite "
                                    "(m/s)")
        self._sim.set_wind_input(w_y, w_up)
        self._ahead = None
        return {}

    def _do_set(self, v: dict, source: str) -> dict:
        merged = {**self.values, **v}
        setup = self._resolve(merged)
        self.values = merged
        self._use(setup)
        return dict(v)

    def _do_deploy(self, v: dict, source: str) -> dict:
        self._sim.drop.deploy(self._sim.t)
        self._ahead = None
        self._report_drop()                 # a drogue's release, before the main's deploy
        return {}

    def _report_drop(self) -> None:
        """Report the drop's transitions the last steps took (deploy by its trigger, line stretch,
        the end of a fill, a disreef) to ``on_event``, each at its own time."""
        for taken in self._sim.drop.taken():
            self.drop_log.append(taken)
            if self.on_event is not None:
                self.on_event(Occurrence(int(round(taken.t * 1e9)),
                                         ScenarioEvent(taken.t, taken.kind, {}), "drop", True, "",
                                         dict(taken.values)))

    def _do_reset(self, v: dict, source: str) -> dict:
        self._sim.reset(t=self._now())
        self._ahead = None
        self._reset_due = False
        self.ended = self.ended if self.ended == "duration" else None
        self.failure = None
        return self._gamma()

    def _use(self, setup) -> None:
        sim = self._sim
        sim.settle()
        if setup.physics != sim.params:
            sim.set_params(setup.physics, setup.model)
        if setup.integration_step != sim.integration_step:
            sim.set_integration_step(setup.integration_step)
        self.setup = setup
        self._ahead = None
        if sim.ground_contact is not None and self.ended is None:
            self._landed()                  # a new altitude put the ground at the load

    def apply_at_step(self, event: ScenarioEvent) -> Occurrence:
        """Apply ``event`` now in a table's flight, whose stepper's time (s) need not lie on the
        ns grid (the adaptive and batch methods)."""
        self.t_ns = int(round(self._sim.t * 1e9))
        return self._dispatch(event, "scenario")

    def _play_due(self) -> None:
        timeline = self._timeline
        while timeline and timeline[0].t <= self._sim.t + EVENT_TIME_TOLERANCE:
            self._dispatch(timeline.pop(0), "scenario")

    def _catch_up(self) -> None:
        """The auto_reset due after a ground contact."""
        if self._reset_due:
            self._reset_due = False
            self._dispatch(ScenarioEvent(self.t_ns * 1e-9, "reset", {}), "auto_reset")

    # -- the step grid -------------------------------------------------------------------------

    def advance(self, want_row: bool = True) -> list | None:
        """Fly one publish period (shorter at the end of ``duration``; it stops at ground contact)
        and return the output row at its end (t = :attr:`t_ns` s); None when nothing was flown:
        the flight has ended (:attr:`ended`) or the period failed (:attr:`failure`; the state is
        the last good one, a reset recovers). ``want_row`` False: a period stepped without its
        row (an empty list) unless it reached the ground (a table's flight between its rows)."""
        self._catch_up()
        self.contact, self.failure = self._landed_at_start, None
        self._landed_at_start = False
        if self.ended is not None:
            return None
        if self._timeline:
            self._play_due()
        s = self.setup
        period_ns = s.publish_period_ns
        if s.duration_ns > 0:
            period_ns = min(period_ns, s.duration_ns - self.t_ns)
            if period_ns <= 0:
                self.ended = "duration"
                return None
        whole = self._periods_before_event(period_ns)
        row = self._from_lookahead(period_ns, whole) if whole else None
        if row is not None:                    # the usual case: a period computed ahead
            self.t_ns += period_ns
            if not self._stepper_time:
                row[self._t_col] = self.t_ns * 1e-9
        else:
            row = self._step(period_ns, whole, want_row)
            if row is None:
                return None
        if s.duration_ns > 0 and self.t_ns >= s.duration_ns and self.ended is None:
            self.ended = "duration"
        return row

    def _step(self, period_ns: int, whole: int, want_row: bool = True) -> list | None:
        """The period taken by the stepper (and checked here)."""
        sim = self._sim
        sim.settle()
        before = sim.snapshot()
        try:
            if whole:
                sim.step(self._period(period_ns))
            else:
                self._step_through_events(period_ns)
            problem = sim.model.domain_problem(sim.state)
        except Exception as exc:           # noqa: BLE001 - e.g. a NaN in the table lookup
            problem = f"the integration failed ({exc!r})"
        if problem is not None:
            sim.restore(before)
            self._ahead = None
            self.failure = f"{problem} in the step after t = {self.t_ns * 1e-9:.6f} s"
            return None
        self._report_drop()
        if sim.ground_contact is not None:
            contact_ns = self.t_ns + int(round((sim.t - before[0]) * 1e9))
            self.t_ns = max(contact_ns, self.t_ns + 1)
            self._landed()
        else:
            self.t_ns += period_ns
        if not (want_row or self.contact):
            return []
        return list(sim.model.output_row(self._now(), sim.state))

    def _landed(self) -> None:
        self.contact = True
        if self.first_contact is None:
            self.first_contact = self._sim.ground_contact
        if self.setup.auto_reset and self._sim.model.altitude0 > 0.0:
            self._reset_due = True          # (a restart from the ground would land at once)
        else:
            self.ended = "ground_contact"

    def _period(self, period_ns: int) -> float:
        if self._period_s is not None and period_ns == self.setup.publish_period_ns:
            return self._period_s
        return period_ns * 1e-9

    def _periods_before_event(self, period_ns: int) -> int:
        """How many whole periods (at most LOOKAHEAD_PERIODS) can be taken before the next timeline
        event falls due inside one: 0 when this period's inside holds its step boundary."""
        if not self._timeline:
            return LOOKAHEAD_PERIODS
        period = self._period(period_ns)
        h, n = _substeps(period, self._sim.integration_step)
        x = (self._timeline[0].t - self._sim.t - (n - 1) * h - EVENT_TIME_TOLERANCE) / period
        return max(0, min(LOOKAHEAD_PERIODS, math.ceil(x)))

    def _step_through_events(self, period_ns: int) -> None:
        """The period one integration step at a time, playing the timeline's events due at each
        step boundary inside it (at that boundary's time); stops at ground contact."""
        sim, start_ns = self._sim, self.t_ns
        h, n = _substeps(self._period(period_ns), sim.integration_step)
        try:
            for j in range(n):
                if j:
                    self.t_ns = start_ns + int(round(j * h * 1e9))
                    self._play_due()
                sim.step(h)
                if sim.ground_contact is not None:
                    break
        finally:
            self.t_ns = start_ns

    def _from_lookahead(self, period_ns: int, count: int) -> list | None:
        """The next period computed ahead (at most ``count`` computed when none is valid), its
        output row (time not set); None when the stepper must take it."""
        sim, ahead = self._sim, self._ahead
        if (ahead is None or ahead.index >= len(ahead.rows) or ahead.after is not sim.state
                or ahead.period_ns != period_ns):
            sim.settle()
            if period_ns != self.setup.publish_period_ns:
                return None
            computed = sim.run_ahead(self._period(period_ns), count, MAX_SPEED, MAX_OMEGA,
                                     LOOKAHEAD_STEPS, table=True)
            if not computed or not computed[0]:
                self._ahead = None
                return None
            ahead = self._ahead = _Lookahead(None, period_ns, computed)
        i = ahead.index
        ahead.index = i + 1
        sim.take(ahead.times[i], tuple(ahead.states[i]), settle=False)
        ahead.after = sim.state
        return ahead.rows[i]




# -- flights as tables (simulate) ------------------------------------------------------------------

def table_engine(params: Parameters, model: Model, integration_step: float, events) -> FlightEngine:
    """An engine of ``params`` whose publish period is one integration step (exactly that float);
    a refused event raises its error, as bad input to a table's flight."""
    setup = FlightSetup(params, model, integration_step, max(1, int(round(integration_step * 1e9))))

    def resolve(values: dict) -> FlightSetup:
        return replace(flight_setup(values), publish_period_ns=setup.publish_period_ns)

    def strict(occ: Occurrence) -> None:
        if not occ.applied:
            if isinstance(occ.error, GammaLimitError):
                raise occ.error
            raise ParachuteSimError(occ.message) from occ.error
    values = {**params.as_dict(), "integration_step": integration_step}
    return FlightEngine(values, events, on_event=strict, resolve=resolve, setup=setup,
                        period_s=integration_step, stepper_time=True)


def fly_rk4(params: Parameters, model: Model, outputs: int, per_output: int,
            integration_step: float, events) -> tuple[np.ndarray, float | None, list]:
    """(table, contact time or None, the drop's transitions): ``outputs`` rows after the first,
    each ``per_output`` integration steps apart, flown by the engine (a last row at ground
    contact)."""
    engine = table_engine(params, model, integration_step, events)
    rows = [engine.row()]
    for _ in range(outputs):
        row = None
        for k in range(per_output):
            row = engine.advance(want_row=k == per_output - 1)
            if row is None or engine.contact:
                break
        if row is None:
            break
        rows.append(row)
        if engine.contact:
            break
    if engine.failure is not None:
        raise ParachuteSimError(engine.failure)
    return np.array(rows), engine.first_contact, engine.drop_log


def _left_domain(model: Model, sol, t: float, stop: float) -> str:
    """Why the adaptive flight ``sol`` stopped at ``t`` (s): the model's domain problem just
    after the located crossing."""
    after = min(stop, t + 1e-9)
    problem = (model.domain_problem(tuple(float(v) for v in sol.sol(after)))
               or model.domain_problem(tuple(float(v) for v in sol.sol(t)))
               or "the state left the model's domain")
    return f"{problem} at t = {t:.6f} s"


def _adaptive_segment(model: Model, sim, stop: float, args, rtol: float, atol: float,
                      deploy_altitude: float | None):
    """scipy's DOP853 from the stepper's state to ``stop`` (s), stopping at ground contact, at
    leaving the model's domain and (``deploy_altitude`` m, or None) at the deploy altitude."""
    from scipy.integrate import solve_ivp

    def ground(t, y, args=None):
        return model.altitude0 - y[model.depth_index]

    def in_domain(t, y, args=None):                # +1 inside, -1 outside (model.domain_problem)
        return 1.0 if model.domain_problem(tuple(y)) is None else -1.0

    def deploy(t, y, args=None):
        return model.altitude0 - y[model.depth_index] - deploy_altitude
    for watched in (ground, in_domain, deploy):
        watched.terminal, watched.direction = True, -1
    watch = (ground, in_domain) + ((deploy,) if deploy_altitude is not None else ())
    sol = solve_ivp(model.derivatives, (sim.t, stop), np.array(sim.state), method="DOP853",
                    rtol=rtol, atol=atol, dense_output=True, events=watch, args=(args,))
    if sol.status == -1:
        raise RuntimeError(f"integration failed: {sol.message}")
    return sol


def fly_adaptive(params: Parameters, model: Model, times: np.ndarray, integration_step: float,
                 rtol: float, atol: float, events) -> tuple[np.ndarray, float | None, list]:
    """(table at ``times``, contact time or None, the drop's transitions): scipy's DOP853 between
    event times (the timeline's, the drop's and the turbulence grid's points), the events through
    the engine's dispatcher."""
    engine = table_engine(params, model, integration_step, ())
    sim, timeline = engine._sim, list(events)
    end = float(times[-1])
    rows, next_out, contact = [engine.row()], 1, None
    if sim.ground_contact is not None:             # it starts on the ground
        return np.array(rows), sim.ground_contact, engine.drop_log
    while sim.t < end - 1e-12:
        while timeline and timeline[0].t <= sim.t + 1e-12:
            engine.apply_at_step(timeline.pop(0))
        if sim.ground_contact is not None:         # an event moved the ground to the load
            contact = sim.ground_contact
            rows.append(sim.model.output_row(contact, sim.state))
            break
        drop = sim.drop
        if drop.released:
            sim.drop_boundary()
            engine._report_drop()
        model, air = sim.model, sim.air
        stop = min(end, timeline[0].t) if timeline else end
        drop_stop = drop.next_stop(sim.t)
        stop = min(stop, drop_stop)
        if air.turbulence is not None:             # to the next grid point
            stop = min(stop, (math.floor(sim.t / integration_step + 1e-9) + 1) * integration_step)
        args = (air.steady, air.gust_table, air.prepare_step(sim.t, stop - sim.t, sim.state))
        sol = _adaptive_segment(model, sim, stop, args, rtol, atol, drop.awaited_altitude)
        if len(sol.t_events[1]) and not (len(sol.t_events[0])
                                         and sol.t_events[0][0] <= sol.t_events[1][0]):
            raise ParachuteSimError(_left_domain(model, sol, float(sol.t_events[1][0]), stop))
        if len(sol.t_events[0]):
            contact = stop = float(sol.t_events[0][0])
        elif len(sol.t_events) > 2 and len(sol.t_events[2]):
            stop = drop_stop = float(sol.t_events[2][0])   # the deploy altitude: deploy there
        # a row at a drop's transition shows it (it is written after the transition)
        last = stop - 1e-12 if stop == drop_stop else stop + 1e-12
        while next_out < len(times) and times[next_out] <= last and (
                contact is None or times[next_out] < contact):
            t_out = float(times[next_out])
            rows.append(model.output_row(t_out, tuple(float(v) for v in sol.sol(t_out))))
            next_out += 1
        sim.t, sim.state = stop, tuple(float(v) for v in sol.sol(stop))
        if contact is not None:
            drop.landed(contact)
            rows.append(model.output_row(contact, sim.state))
            break
    return np.array(rows), contact, engine.drop_log
