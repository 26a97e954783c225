"""A flight's drop: the schedule of :mod:`~parachute_sim.physics.inflation` built from its
parameters, with the deploy triggers and the transitions the stepper takes at its events.

:func:`drop_of` is the :class:`~parachute_sim.physics.inflation.Drop` of a parameter set (``start:
release`` released at a time; ``start: steady`` open from the start). :class:`DropFlight` holds a
flight's drop: :meth:`DropFlight.at_boundary` takes the transitions due at a step boundary (the
deploy trigger, line stretch, the end of a fill, a disreef), :meth:`DropFlight.next_inside` names
the next one inside a step (where the stepper splits it: the drag area has a kink there) and
:meth:`DropFlight.deploy` is the manual deploy. Each transition is a :class:`DropEvent`.
Equations and sources: docs/drop.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from parachute_sim.physics.errors import ParachuteSimError
from parachute_sim.physics.inflation import (
    APPARENT_MASS_EXPONENT,
    CanopyInflation,
    Drop,
    DropSettings,
    apparent_mass_scale,
)

#: The parameters of the drop (a flight with ``start: steady`` does not depend on them, except
#: the canopy's open drag area, which is the model's).
DROP_PARAMETERS = ("start", "release_speed", "release_heading", "release_flight_path",
                   "load_drag_area", "deploy_trigger", "deploy_delay", "deploy_altitude",
                   "deployment_time", "pilot_drag_area", "drogue", "main_trigger", "main_delay",
                   "main_altitude", "nominal_diameter", "fill_constant", "inflation_exponent",
                   "overinflation", "overinflation_time")
#: The events of a drop: ``deploy`` (a trigger, a scenario's or the node's ~/deploy), the drogue's
#: release before the main's deploy, then those the schedule sets itself.
DROP_EVENT_KINDS = ("deploy", "drogue_release", "line_stretch", "full_open", "disreef")
#: Tolerance (s) of a transition's time against a step boundary, and (m) of the load's altitude
#: against deploy_altitude (an adaptive flight's located crossing).
TIME_TOLERANCE = 1e-9
ALTITUDE_TOLERANCE = 1e-6


def canopy_inflation(params, drag_coefficient: float) -> CanopyInflation:
    """The opening's inputs of ``params``: (C_D S)_open = ``drag_coefficient`` C_D0 times the
    reference area pi R^2 (m^2), the nominal diameter, fill constant, exponent and over-inflation,
    and the reefing stages of its parachute file (``canopy``; none without one)."""
    reefing = ()
    if params.canopy:
        from parachute_sim.physics.canopy import canopy_of
        reefing = canopy_of(params.canopy).reefing
    return CanopyInflation(drag_coefficient * params.reference_area, params.nominal_diameter,
                           params.fill_constant, params.inflation_exponent, params.overinflation,
                           params.overinflation_time, reefing)


def drogue_of(params):
    """The drogue's :class:`~parachute_sim.physics.canopy.Canopy` of ``params``, or None."""
    if not (params.drogue and params.start == "release"):
        return None
    from parachute_sim.physics.canopy import canopy_of
    return canopy_of(params.drogue)


def drop_settings(params) -> DropSettings:
    """The drop's inputs before line stretch of ``params``."""
    return DropSettings(params.load_drag_area, params.pilot_drag_area, params.deployment_time)


def canopies_of(params, drag_coefficient: float) -> tuple[CanopyInflation, ...]:
    """The canopies of a release in the order they deploy: the drogue's (when ``drogue`` names
    one), then the main (:func:`canopy_inflation`)."""
    drogue = drogue_of(params)
    canopy = canopy_inflation(params, drag_coefficient)
    return (canopy,) if drogue is None else (drogue.inflation(), canopy)


def apparent_masses_of(params) -> tuple[float, ...]:
    """The apparent mass at sea level (kg) of each canopy of :func:`canopies_of`."""
    drogue = drogue_of(params)
    return ((params.apparent_mass,) if drogue is None
            else (drogue.apparent_mass, params.apparent_mass))


def drop_of(params, drag_coefficient: float) -> Drop:
    """The drop of ``params`` at its start: released (``start: release``: free fall; a drogue's
    canopy first when ``drogue`` names one) or open (``start: steady``); ``drag_coefficient``
    C_D0 of the canopy's table."""
    if params.start == "release":
        return Drop(drop_settings(params), canopies_of(params, drag_coefficient))
    return Drop.open_at_start(drop_settings(params), canopy_inflation(params, drag_coefficient))


@dataclass(frozen=True)
class DropEvent:
    """A transition of the drop as the flight took it: at ``t`` (s), its ``kind`` (one of
    :data:`DROP_EVENT_KINDS`) and ``values`` (the airspeed at line stretch or a disreef, the fill
    time, the drag area reached)."""

    t: float
    kind: str
    values: dict = field(default_factory=dict)


class DropFlight:
    """The drop of one flight (see the module docstring): ``drop`` (the schedule now), the time of
    release ``release_t`` (s) and the deploy trigger of ``params``. :meth:`inputs` is what the
    derivative reads at a time, kept ready for each stretch between transitions."""

    def __init__(self, params, drag_coefficient: float, release_t: float = 0.0):
        self.params = params
        self.release_t = release_t
        self.released = params.start == "release"
        #: the transitions taken so far and not yet handed on (:meth:`taken`)
        self._taken: list[DropEvent] = []
        #: the schedule's events up to this time (s) are taken
        self._done = -math.inf
        #: the canopies' apparent mass at sea level (kg), in the order they deploy
        self._apparent_masses = apparent_masses_of(params)
        #: when the first canopy deployed (s), None before
        self._first_deploy: float | None = None
        self.drop = drop_of(params, drag_coefficient)

    @property
    def drop(self) -> Drop:
        """The schedule now."""
        return self._drop

    @drop.setter
    def drop(self, drop: Drop) -> None:
        self._drop = drop
        self._changed()

    def _changed(self) -> None:
        """Make ready what the stepper and the derivative read until the next transition: the
        schedule's next event and the inputs (constant from ``_steady_from`` on)."""
        drop = self._drop
        self._next = drop.next_event(self._done) if self.released else None
        self._fill, self._steady_from = None, -math.inf
        s = drop.settings
        self._mass = mass = self._apparent_masses[drop.canopy]
        if drop.ground_time is not None:
            now = drop.at(drop.ground_time)
            self._steady = (now.drag_area + now.body_drag_area, mass * now.apparent_mass_scale)
        elif drop.deploy_time is None:
            self._steady = (s.load_drag_area, 0.0)
        elif drop.opening is None:
            self._steady = (s.pilot_drag_area + s.load_drag_area, 0.0)
        else:
            fill, open_area = drop.opening.fills[-1], drop.opening.canopy.open_drag_area
            self._fill, self._open_area = fill, open_area
            self._steady = (fill.target_drag_area,
                            mass * apparent_mass_scale(fill.target_drag_area, open_area))
            self._steady_from = fill.settled_time
        if self._steady_from == -math.inf:
            now = drop.at(drop.ground_time if drop.ground_time is not None else math.inf)
        else:
            now = drop.at(self._steady_from)
        self._row_steady = (float(now.phase), now.drag_area)

    def row_values(self, t: float) -> tuple[float, float]:
        """(phase, drag area m^2 at the lines' far end) at ``t`` (s): an output row's."""
        if t >= self._steady_from:
            return self._row_steady
        now = self._drop.at(t)
        return float(now.phase), now.drag_area

    def inputs(self, t: float) -> tuple[float, float]:
        """(drag area m^2 of the canopy side and the body together, the canopy's apparent mass in
        kg at sea level) at ``t`` (s), not before the last transition: what
        :meth:`~parachute_sim.physics.inflation.Drop.at` gives, without building its record."""
        if t >= self._steady_from:
            return self._steady
        area = self._fill._drag_area_at(t)
        ratio = area / self._open_area
        return area, self._mass * (ratio if ratio > 0.0 else 0.0) ** APPARENT_MASS_EXPONENT

    def set_params(self, params, drag_coefficient: float) -> None:
        """New parameters during the flight: the schedule keeps its transitions; before line
        stretch the canopies (a drogue's and the main), their apparent masses and the drop's
        settings follow, and the triggers always do (``start`` cannot change)."""
        self.params = params
        if self.released and self._drop.opening is None:
            self._apparent_masses = apparent_masses_of(params)
            self.drop = replace(self._drop, settings=drop_settings(params),
                                canopies=canopies_of(params, drag_coefficient))

    @property
    def active(self) -> bool:
        """True while a transition may still come (the stepper then checks each step)."""
        return self.released and self._drop.ground_time is None and (
            self._next is not None or self._pending() is not None)

    def taken(self) -> list[DropEvent]:
        """The transitions taken since the last call, in time order."""
        out, self._taken = self._taken, []
        return out

    def deploy(self, t: float) -> None:
        """Deploy now at ``t`` (s), a deploy event's (the caller reports it): the first canopy,
        or with a drogue deployed the main (the drogue released: a ``drogue_release`` event);
        ParachuteSimError when every canopy is deployed already or the flight is not a release."""
        if not self.released:
            raise ParachuteSimError("deploy: the flight starts with the canopy open (start "
                                    "'steady'); a deploy needs start 'release'")
        if self._pending() is None:
            raise ParachuteSimError(f"deploy: the parachute is deployed already (at t = "
                                    f"{self.drop.deploy_time:.6f} s)")
        self._deploy(t)

    def _deploy(self, t: float) -> None:
        """The next canopy deploys at ``t`` (s)."""
        if self._drop.deploy_time is None:
            self._first_deploy = t
            self.drop = self._drop.deployed(t)
        else:
            self._take(t, "drogue_release", {})
            self._done = t
            self.drop = self._drop.handed_over(t)

    def _pending(self):
        """(trigger, time due s, altitude m) of the next deploy, or None: the first canopy's
        (deploy_trigger), then with a drogue the main's (main_trigger)."""
        p, drop = self.params, self._drop
        if not self.released or drop.ground_time is not None:
            return None
        if drop.deploy_time is None:
            return p.deploy_trigger, self.release_t + p.deploy_delay, p.deploy_altitude
        if drop.canopy + 1 < len(drop.canopies):
            return p.main_trigger, self._first_deploy + p.main_delay, p.main_altitude
        return None

    def _trigger_due(self, t: float, altitude: float) -> str | None:
        """The trigger that deploys a canopy at ``t`` (s) and ``altitude`` (m), or None."""
        pending = self._pending()
        if pending is None:
            return None
        trigger, due, height = pending
        if trigger == "time" and t >= due - TIME_TOLERANCE:
            return trigger
        if trigger == "altitude" and altitude <= height + ALTITUDE_TOLERANCE:
            return trigger
        return None

    def at_boundary(self, t: float, altitude: float, airspeed) -> None:
        """Take what is due at the step boundary ``t`` (s) with the load at ``altitude`` (m):
        a deploy trigger, then the schedule's events up to ``t``; ``airspeed()`` gives the
        load's airspeed (m/s) there."""
        trigger = self._trigger_due(t, altitude)
        if trigger is not None:
            self._deploy(t)
            self._take(t, "deploy", {"trigger": trigger})
        while self._next is not None and self._next[0] <= t + TIME_TOLERANCE:
            time, kind = self._next
            self._done = time
            self._event(time, kind, airspeed)
            self._changed()

    def next_inside(self, t: float, t_end: float) -> float | None:
        """The time (s) of the schedule's next event strictly inside the step (t, t_end), or None
        (the events up to ``t`` taken)."""
        nxt = self._next
        if nxt is None or nxt[0] >= t_end - TIME_TOLERANCE:
            return None
        return nxt[0]

    def next_stop(self, t: float) -> float:
        """The time (s) of the next transition after ``t`` that a time gives (a deploy trigger
        'time', the schedule's events); inf when none (an adaptive flight stops there)."""
        stops = [math.inf if self._next is None else self._next[0]]
        pending = self._pending()
        if pending is not None and pending[0] == "time" and pending[1] > t:
            stops.append(pending[1])
        return min(stops)

    @property
    def awaited_altitude(self) -> float | None:
        """The altitude (m) of the next deploy while its trigger is 'altitude', else None."""
        pending = self._pending()
        return pending[2] if pending is not None and pending[0] == "altitude" else None

    def _event(self, time: float, kind: str, airspeed) -> None:
        if kind in ("line_stretch", "disreef"):
            speed = airspeed()
            self._drop = (self._drop.stretched(time, speed) if kind == "line_stretch"
                          else self._drop.disreefed(time, speed))
            self._take(time, kind, {"airspeed": speed,
                                    "fill_time": self._drop.opening.fills[-1].fill_time})
        else:                                   # full_open: the schedule's curve goes on by itself
            self._take(time, kind, {"drag_area": self._drop.opening.drag_area(time)})

    def _take(self, t: float, kind: str, values: dict) -> None:
        self._taken.append(DropEvent(t, kind, values))

    def snapshot(self) -> tuple:
        """What :meth:`restore` puts back (a step that failed takes its transitions back)."""
        return self._drop, self._done, len(self._taken), self._first_deploy

    def restore(self, snapshot: tuple) -> None:
        drop, self._done, n, self._first_deploy = snapshot
        del self._taken[n:]
        self.drop = drop

    def landed(self, t: float) -> None:
        """Ground contact at ``t`` (s): the phase is ON_GROUND from then on."""
        self.drop = self.drop.landed(t)


def release_velocity(params) -> tuple[float, float, float]:
    """The load's velocity relative to the air at release (m/s, east, north, up): release_speed
    toward release_heading (clockwise from north) at release_flight_path (positive climbing)."""
    heading, path = math.radians(params.release_heading), math.radians(params.release_flight_path)
    v = params.release_speed
    return (v * math.cos(path) * math.sin(heading), v * math.cos(path) * math.cos(heading),
            v * math.sin(path))


def event_text(kind: str, values: dict, source: str = "") -> str:
    """The message of a drop event on ``~/events`` (``source``: who asked for a deploy)."""
    if kind == "deploy":
        trigger = values.get("trigger")
        return f"deploy ({'trigger ' + trigger if trigger else source or 'deploy event'})"
    if kind == "drogue_release":
        return "drogue released: the main deploys"
    if kind in ("line_stretch", "disreef"):
        what = "line stretch" if kind == "line_stretch" else "disreef"
        return (f"{what} at an airspeed of {values['airspeed']:.3f} m/s: fill time "
                f"{values['fill_time']:.3f} s")
    return f"canopy filled: drag area {values['drag_area']:.4g} m^2"

