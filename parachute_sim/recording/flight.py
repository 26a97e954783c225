"""A recorded run as what flies it again, and its re-flight through the flight engine (ROS-free).

:func:`recorded_flight` reads a recording: the ``start`` event's parameters (typed by
``config/parameters.yaml``) and the events that changed the flight (kick, wind_gust, wind_input,
set, reset; older builds' ``gust`` and ``parameter`` too), as :class:`RecordedFlight`.
:func:`resimulate` flies it again (:class:`~parachute_sim.physics.engine.FlightEngine`, or for a
``simulate --mcap`` recording :func:`~parachute_sim.physics.simulator.simulate` with its method and
tolerances) and :func:`compare` checks every recorded ``~/state`` sample against it, within
|a - b| <= 1e-9 + 1e-12 |a| in every column (docs/recording.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from parachute_sim.physics import registry
from parachute_sim.physics.drop import DROP_PARAMETERS
from parachute_sim.physics.engine import EVENT_TIME_TOLERANCE, FlightEngine  # noqa: F401
from parachute_sim.physics.errors import InputError
from parachute_sim.physics.model import OUTPUT_NAMES
from parachute_sim.physics.parameters import ParameterError, Parameters, parameter_specs
from parachute_sim.physics.place import PLACE_PARAMETERS
from parachute_sim.physics.scenario import SCENARIO_PARAMETER, Scenario, ScenarioEvent
from parachute_sim.physics.simulator import DEFAULT_ATOL, DEFAULT_RTOL, simulate
from parachute_sim.recording.runs import RecordedRun, read_run

#: Recorded event kinds that changed the flight -> the event kind of the flight (a scenario's, and
#: ``wind_input``, which a scenario cannot hold).
FLIGHT_EVENT_KINDS = {"kick": "kick", "wind_gust": "wind_gust", "wind_input": "wind_input",
                      "set": "set", "reset": "reset", "deploy": "deploy",
                      "gust": "kick", "parameter": "set"}          # as older builds named them
#: The fields each kept event carries (a set carries its changed parameters).
EVENT_VALUES = {"kick": ("delta_gamma", "delta_omega", "azimuth"),
                "wind_gust": ("amplitude", "duration", "direction"),
                "wind_input": ("w_y", "w_up"), "reset": (), "deploy": ()}
#: The fields of :data:`EVENT_VALUES` a recorded event may lack (recordings of the planar model and
#: of older builds): their values then.
OPTIONAL_VALUES = {"kick": {"azimuth": 0.0}}
#: The start parameters a scenario does not carry (the recording's own, and the scenario file).
NOT_IN_SCENARIO = ("record", "record_path", SCENARIO_PARAMETER)
#: Tolerance of :func:`compare` in every column: |a - b| <= REPRODUCTION_TOLERANCE +
#: REPRODUCTION_RELATIVE |a| (the columns' units).
REPRODUCTION_TOLERANCE = 1e-9
REPRODUCTION_RELATIVE = 1e-12
#: The longest flight a re-simulation with changes flies when the recording ended at ground
#: contact and had no duration (s of simulation time).
LONGEST_FLIGHT = 1e5


@dataclass
class RecordedFlight:
    """A recorded run: ``values`` the start parameters by name (typed), ``events`` the
    :class:`ScenarioEvent` s that changed the flight in recorded order (times may repeat),
    ``run`` the recording, ``end_ns`` the time of its last ~/state sample (ns), ``ended_by`` the
    recorded end event's reason ('' when the recording has none), ``warnings`` what the reader
    should know (one line each)."""

    values: dict
    events: list
    run: RecordedRun
    end_ns: int
    ended_by: str = ""
    warnings: list = field(default_factory=list)
    #: the integration method of a ``simulate --mcap`` recording ('' for the node's), its
    #: tolerances and output step (s)
    method: str = ""
    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL
    output_dt: float = 0.1

    def scenario(self) -> Scenario:
        """The flight as a scenario: the start parameters (not ``record``, ``record_path``,
        ``scenario_file``) and its events with their times; events at one time keep their order,
        each later one a float step (1e-16 s order) after the one before, as a scenario's times
        must increase."""
        parameters = {n: v for n, v in self.values.items() if n not in NOT_IN_SCENARIO}
        events, previous = [], None
        for e in self.events:
            t = e.t if previous is None or e.t > previous else math.nextafter(previous, math.inf)
            events.append(ScenarioEvent(t, e.kind, dict(e.values)))
            previous = t
        return Scenario(parameters=parameters, events=tuple(events))


def _typed(name: str, text: str, where: str):
    spec = parameter_specs().get(name)
    if spec is None:
        raise InputError(f"{where}: unknown parameter '{name}'")
    return spec.coerce(text)


def _recorded_float(text: str) -> bool:
    """Whether ``text`` reads as a float that may have been cut to 12 significant digits."""
    digits = text.lower().split("e")[0].lstrip("-").replace(".", "").lstrip("0")
    return len(digits) == 12


def _table_options(start: dict, warnings: list) -> dict:
    """The recorded tolerances and output step of a ``simulate --mcap`` recording's start event
    (a recording of an older build has none: the defaults, and a warning)."""
    try:
        options = {k: float(start[k]) for k in ("rtol", "atol", "output_dt")}
    except KeyError:
        warnings.append("the start event gives the method but not its tolerances and output step "
                        "(a recording of an older build): simulate's defaults are used, so the "
                        "two agree to the integration accuracy")
        return {}
    except ValueError as exc:
        raise InputError(f"the start event's tolerances cannot be read ({exc})") from None
    return options


def _flight_event(e: dict, path, in_plane: bool) -> ScenarioEvent:
    """The recorded event ``e`` (kick, wind_gust, wind_input, set, reset) as flown again."""
    kind = FLIGHT_EVENT_KINDS[e["kind"]]
    where = f"{path}: the {e['kind']} event at t = {e['t_s']:.9f} s"
    try:
        if kind == "set":
            return ScenarioEvent(e["t_s"], kind,
                                 {n: _typed(n, text, where) for n, text in e["values"].items()})
        optional = OPTIONAL_VALUES.get(kind, {})
        body = {k: e["values"][k] for k in EVENT_VALUES[kind] if k in e["values"] or k not in optional}
        body = {k: v if k == "direction" else float(v) for k, v in body.items()}
    except (KeyError, ValueError) as exc:
        raise InputError(f"{where} cannot be read ({exc!r}); expected the node's event values") from None
    if in_plane:                                         # a kick in the model's plane
        body = {k: v for k, v in body.items() if k not in optional or v != optional[k]}
    return ScenarioEvent(e["t_s"], kind, body)


def flight_events(run: RecordedRun, path) -> list:
    """The recorded events of ``run`` that changed the flight, as :class:`ScenarioEvent` s in
    recorded order (not the auto_reset's resets nor the deploy triggers' deploys: the flight makes
    its own)."""
    in_plane = not registry.kind(run.model).kick_azimuth
    return [_flight_event(e, path, in_plane) for e in run.events
            if FLIGHT_EVENT_KINDS.get(e["kind"]) is not None
            and not (e["kind"] == "reset" and e["message"].startswith("auto_reset"))
            and not (e["kind"] == "deploy" and "trigger" in e["values"])]


def recorded_flight(path, node_name: str | None = None) -> RecordedFlight:
    """The flight of the recording ``path`` (see the module docstring); raises
    :class:`~parachute_sim.recording.reader.RecordingReadError` for an unusable file and
    :class:`~parachute_sim.physics.errors.InputError` for a recording without a start event."""
    run = read_run(path, node_name)
    start = next((e for e in run.events if e["kind"] == "start"), None)
    if start is None:
        raise InputError(f"{path}: the recording has no start event on ~/events, so its start "
                         "parameters are unknown; expected a recording of parachute_sim_node or "
                         "simulate --mcap")
    warnings = []
    specs = parameter_specs()
    values = {n: s.default for n, s in specs.items()}
    missing = [n for n in specs if n not in start["values"]]
    for name, text in start["values"].items():
        if name in specs:
            values[name] = _typed(name, text, f"{path}: the start event")
    model_kind = registry.kind(values["model"])  # parameters its dynamics ignore: no warning
    missing = [n for n in missing
               if n not in model_kind.ignored_parameters and n not in PLACE_PARAMETERS
               and n != "canopy"                   # before parachute files: the values as given
               and not (values["start"] == "steady" and n in DROP_PARAMETERS)]
    method = start["values"].get("method", "")
    if method:                             # a simulate --mcap recording: a table's flight
        missing = [n for n in missing if specs[n].group == "physics"]
    if missing and all(specs[n].group != "physics" for n in missing):
        warnings.append("the start event carries no node parameters (a simulate --mcap recording?): "
                        f"their defaults are used (publish_rate = {values['publish_rate']:g} Hz, "
                        f"integration_step = {values['integration_step']:g} s; the sample times "
                        "are the recording's)")
    elif missing:
        warnings.append(f"the start event carries no {', '.join(missing)}: the defaults are used")
    table = _table_options(start["values"], warnings) if method else {}
    cut = [n for n, text in start["values"].items()
           if n in specs and specs[n].kind is float and _recorded_float(text)]
    if cut:
        warnings.append(f"the start event gives {', '.join(cut)} with 12 significant digits (a "
                        "recording of an older build): they may not be exact")
    end = next((e for e in reversed(run.events) if e["kind"] == "end"), None)
    if run.model != values["model"]:
        raise InputError(f"{path}: the start event gives model '{values['model']}' but "
                         f"{run.state_topic} holds the {run.model} model's {len(run.output_names)} "
                         "columns")
    events = flight_events(run, path)
    if run.truncated:
        warnings.append(f"the recording is cut (its writer was killed): re-simulated up to where "
                        f"it ends, t = {run.table[-1, 0]:.6f} s")
    return RecordedFlight(values=values, events=events, run=run,
                          end_ns=int(round(run.table[-1, 0] * 1e9)),
                          ended_by=end["values"].get("reason", "") if end else "", warnings=warnings,
                          method=method, **table)


@dataclass
class Resimulation:
    """A re-simulated flight: ``times_ns`` and ``table`` (n, len(output_names)) of its samples,
    ``output_names`` the model's columns (the planar :data:`OUTPUT_NAMES` or the spatial model's),
    ``params`` the physics parameters at the start, ``ground_contact`` the time (s) of the first
    ground contact or None, ``warnings`` (one line each)."""

    times_ns: np.ndarray
    table: np.ndarray
    params: Parameters
    ground_contact: float | None
    warnings: list = field(default_factory=list)
    output_names: tuple = OUTPUT_NAMES


def typed_changes(changes: dict | None) -> dict:
    """``changes`` (by name; strings or values) as values of their parameters; an unknown name,
    ``scenario_file`` or a bad value raises ParameterError."""
    specs = parameter_specs()
    out = {}
    for name, value in (changes or {}).items():
        if name not in specs or name == SCENARIO_PARAMETER:
            raise ParameterError(name, "unknown parameter; known: " + ", ".join(
                n for n in specs if n != SCENARIO_PARAMETER))
        out[name] = specs[name].coerce(value)
    return out


def resimulate(flight: RecordedFlight, changes: dict | None = None) -> Resimulation:
    """Fly ``flight`` again through the flight engine, as the node flew it (a ``simulate --mcap``
    recording with its recorded method), with the start parameters under ``changes`` (by name;
    strings or values; the recorded live changes still happen at their times). It ends where the
    recording ends; with changes, when the recording ended at ground contact (and ``auto_reset``
    is off), at the re-simulated ground contact (or the recorded duration, or
    :data:`LONGEST_FLIGHT`). Bad changes raise ParameterError; a change of ``model`` InputError."""
    values = {**flight.values, **typed_changes(changes)}
    if values["model"] != flight.values["model"]:
        raise InputError(f"model '{values['model']}': the recording is of the "
                         f"{flight.values['model']} model and a re-simulation flies that model (its "
                         "columns are the recording's); leave model out")
    if flight.method:
        return _resimulate_table(flight, values)
    to_contact = flight.ended_by == "ground_contact" and not values["auto_reset"]
    end_ns = int(round((values["duration"] or LONGEST_FLIGHT) * 1e9)) if to_contact else flight.end_ns
    warnings, times, rows = [], [], []

    def sample(row=None):
        times.append(engine.t_ns)
        rows.append(engine.row() if row is None else row)

    def occurred(occ):
        if not occ.applied:
            if occ.event.kind == "kick":
                warnings.append(f"the kick at t = {occ.event.t:.6f} s is refused, as the node "
                                f"would: {occ.message}")
            else:
                raise InputError(f"the recorded {occ.event.kind} at t = {occ.event.t:.6f} s "
                                 f"cannot be flown: {occ.message}")
        elif occ.event.kind in ("kick", "reset"):
            sample()
    engine = FlightEngine(values, flight.events, on_event=occurred)
    params0 = engine.params
    sample()
    while engine.t_ns < end_ns:
        row = engine.advance()
        if row is None:
            if engine.failure is not None:
                warnings.append(f"the re-simulated flight stops: {engine.failure}")
            break
        sample(row)
    if to_contact and changes and engine.first_contact is None and not warnings:
        warnings.append(f"no ground contact before t = {engine.t_ns * 1e-9:g} s")
    return Resimulation(times_ns=np.array(times, dtype=np.int64), table=np.array(rows),
                        params=params0, ground_contact=engine.first_contact, warnings=warnings,
                        output_names=tuple(engine.model.output_names))


def _resimulate_table(flight: RecordedFlight, values: dict) -> Resimulation:
    """A ``simulate --mcap`` recording, flown again by :func:`simulate` with its recorded method,
    tolerances, output step and duration."""
    physics = Parameters.create({n: v for n, v in values.items() if n in Parameters.__dataclass_fields__})
    duration = values["duration"] or flight.end_ns * 1e-9
    result = simulate(physics, duration, flight.output_dt, flight.method, values["integration_step"],
                      flight.rtol, flight.atol, Scenario(parameters={}, events=tuple(flight.events)))
    times = np.round(result.table[:, 0] * 1e9).astype(np.int64)
    return Resimulation(times_ns=times, table=result.table, params=physics,
                        ground_contact=result.ground_contact, output_names=result.output_names)


@dataclass(frozen=True)
class Comparison:
    """:func:`compare`'s answer: ``reproduced`` (every recorded sample within
    :data:`REPRODUCTION_TOLERANCE` in every column), ``samples`` compared, ``largest`` difference
    over all, and for the first sample that differs its ``index`` among the recorded samples,
    time ``t`` (s), ``column`` and the two values (None when a re-simulated sample is missing)."""

    reproduced: bool
    samples: int
    largest: float
    index: int | None = None
    t: float | None = None
    column: str | None = None
    recorded: float | None = None
    resimulated: float | None = None

    def describe(self) -> str:
        """One line saying so, or naming the first sample and column that differ."""
        if self.reproduced:
            return (f"reproduced: all {self.samples} recorded ~/state samples to "
                    f"{REPRODUCTION_TOLERANCE:g} + {REPRODUCTION_RELATIVE:g} |value| in every column "
                    f"(largest difference {self.largest:.3g})")
        if self.column is None:
            return (f"differs: recorded sample {self.index} (t = {self.t:.9f} s) has no "
                    "re-simulated sample at its time")
        return (f"differs: first at recorded sample {self.index} (t = {self.t:.9f} s), column "
                f"'{self.column}': recorded {self.recorded!r}, re-simulated {self.resimulated!r} "
                f"(difference {abs(self.recorded - self.resimulated):.3g})")


def compare(run: RecordedRun, result: Resimulation,
            tolerance: float = REPRODUCTION_TOLERANCE) -> Comparison:
    """Check every recorded ~/state sample against the re-simulated samples of the same time (in
    order: a recorded sample matches the re-simulated one matched last or the next one, so a
    state the node sent twice, e.g. when paused, matches once more). The two must hold the same
    model's columns (else InputError: e.g. a spatial recording re-flown with ``model=planar``)."""
    if tuple(run.output_names) != tuple(result.output_names):
        raise InputError(f"the recording holds the {run.model} model's {len(run.output_names)} "
                         f"columns, the re-simulation {len(result.output_names)}: they cannot be "
                         "compared")
    recorded_ns = np.round(run.table[:, 0] * 1e9).astype(np.int64)
    by_time: dict[int, list[int]] = {}
    for k, t in enumerate(result.times_ns):
        by_time.setdefault(int(t), []).append(k)
    largest, cursor = 0.0, {}
    for i, t_ns in enumerate(recorded_ns):
        candidates = by_time.get(int(t_ns))
        if not candidates:
            return Comparison(False, i, largest, i, run.table[i, 0])
        j = cursor.get(int(t_ns), 0)
        options = [j] + ([j + 1] if j + 1 < len(candidates) else [])
        diffs = [np.abs(run.table[i] - result.table[candidates[o]]) for o in options]
        best = min(range(len(options)), key=lambda o: float(np.max(diffs[o])))
        diff = diffs[best]
        allowed = tolerance + REPRODUCTION_RELATIVE * np.abs(run.table[i])
        if not np.all(diff <= allowed):
            c = int(np.argmax(~(diff <= allowed)))
            return Comparison(False, i, largest, i, float(run.table[i, 0]), run.output_names[c],
                              float(run.table[i, c]), float(result.table[candidates[options[best]], c]))
        cursor[int(t_ns)] = options[best]
        largest = max(largest, float(np.max(diff)))
    return Comparison(True, len(recorded_ns), largest)
