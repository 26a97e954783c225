"""Scenario files: start parameters and a timeline of events, one format for the CLI, the node and batch.

A scenario is a YAML mapping with optional ``parameters`` (start values of any parameter of
``config/parameters.yaml`` except ``scenario_file``) and ``events``, each a mapping of ``t`` (s,
increasing) and one kind: ``kick`` (the gamma kick: ``delta_gamma`` rad, ``delta_omega`` rad/s,
optionally ``azimuth`` rad in the spatial model), ``wind_gust`` (``amplitude`` m/s, ``duration`` s,
``direction`` horizontal or vertical), ``set`` (new values of live parameters), ``reset``
(``{}``) or ``deploy`` (``{}``: the parachute of a ``start: release`` flight deploys now).
:func:`load_scenario` reads a file into a :class:`Scenario`. A bad file raises
:class:`ScenarioError` with one line naming the file, the event's index and line and the problem
with what is allowed. The format is in docs/wind.md.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import yaml

from parachute_sim.physics import yaml_text
from parachute_sim.physics.errors import ParachuteSimError
from parachute_sim.physics.files import write_text
from parachute_sim.physics.parameters import ParameterError, Parameters, parameter_specs
from parachute_sim.physics.wind import GUST_DIRECTIONS

#: Event kinds and, for those with fixed fields, the parameter whose range each field takes.
EVENT_FIELDS: dict[str, dict[str, str] | None] = {
    "kick": {"delta_gamma": "gust.delta_gamma", "delta_omega": "gust.delta_omega"},
    "wind_gust": {"amplitude": "wind_gust.amplitude", "duration": "wind_gust.duration",
                  "direction": "wind_gust.direction"},
    "wind_input": {"w_y": "wind_speed", "w_up": "wind_vertical"},
    "set": None,                                         # NAME: VALUE of live parameters
    "reset": {},
    "deploy": {},                                        # start 'release': deploy now
}
#: Fields an event may leave out (then absent from its values), with the parameter whose range each
#: takes: the kick's direction (model 'spatial'; 0 = toward east, the planar model's plane).
OPTIONAL_EVENT_FIELDS: dict[str, dict[str, str]] = {"kick": {"azimuth": "gust.azimuth"}}
TOP_LEVEL_KEYS = ("parameters", "events")
SCENARIO_PARAMETER = "scenario_file"                     # not settable from a scenario


class ScenarioError(ParachuteSimError, ValueError):
    """A scenario file that is refused; the message is one line: file, place, problem, what is allowed."""


@dataclasses.dataclass(frozen=True)
class ScenarioEvent:
    """One event: time ``t`` (s), ``kind`` (a key of :data:`EVENT_FIELDS`) and its ``values``."""

    t: float
    kind: str
    values: dict[str, Any]


@dataclasses.dataclass(frozen=True)
class Scenario:
    """Start ``parameters`` (by name, validated values) and ``events`` in increasing time order."""

    parameters: dict[str, Any] = dataclasses.field(default_factory=dict)
    events: tuple[ScenarioEvent, ...] = ()

    def to_yaml(self) -> str:
        """The scenario as a YAML file's text that :func:`load_scenario` reads back equal."""
        lines = []
        if self.parameters:
            lines.append("parameters: " + _flow(self.parameters))
        lines.append("events:" + ("" if self.events else " []"))
        lines += [f"  - {_flow({'t': e.t, e.kind: dict(e.values)})}" for e in self.events]
        return "\n".join(lines) + "\n"


def _flow(mapping: dict) -> str:
    return yaml.safe_dump(mapping, default_flow_style=True, sort_keys=False, width=math.inf).strip()


def write_scenario(path: str | Path, scenario: Scenario) -> None:
    """Write ``scenario`` to ``path`` as YAML (see :meth:`Scenario.to_yaml`)."""
    write_text(path, scenario.to_yaml())


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate the scenario file ``path``; raises :class:`ScenarioError`."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise ScenarioError(_one_line(f"{path}: cannot read the scenario file ({reason}); expected a "
                                      "readable YAML file")) from None
    return parse_scenario(text, str(path))


def _one_line(text: str) -> str:
    return " ".join(text.split())


class _Reader:
    """Walks the composed YAML nodes (for their line numbers) and constructs the values."""

    def __init__(self, text: str, name: str):
        self.name = name
        self.loader = yaml_text.Loader(text)

    def fail(self, node, problem: str, event: int | None = None):
        where = f"line {node.start_mark.line + 1}"
        if event is not None:
            where = f"events[{event}] (line {node.start_mark.line + 1})"
        raise ScenarioError(_one_line(f"{self.name}: {where}: {problem}"))

    def value(self, node):
        return self.loader.construct_object(node, deep=True)

    def mapping(self, node, what: str, event: int | None = None) -> dict:
        """{key: (key node, value node)} of a mapping node (null is an empty mapping)."""
        if isinstance(node, yaml.ScalarNode) and node.tag == "tag:yaml.org,2002:null":
            return {}
        if not isinstance(node, yaml.MappingNode):
            self.fail(node, f"{what} is not a mapping; expected {{KEY: VALUE, ...}}", event)
        out = {}
        for key_node, value_node in node.value:
            key = self.value(key_node)
            if not isinstance(key, str):
                self.fail(key_node, f"{what}: key {key!r} is not a name", event)
            if key in out:
                self.fail(key_node, f"{what}: duplicate key '{key}'; each key once", event)
            out[key] = (key_node, value_node)
        return out


def parse_scenario(text: str, name: str = "<scenario>") -> Scenario:
    """Validate the scenario in ``text``; ``name`` (the file) starts every error message."""
    reader = _Reader(text, name)
    try:
        try:
            root = reader.loader.get_single_node()
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f"line {mark.line + 1}: " if mark is not None else ""
            problem = getattr(exc, "problem", None) or str(exc)
            raise ScenarioError(_one_line(f"{name}: {where}YAML error: {problem}; expected a YAML "
                                          "mapping with 'parameters' and 'events'")) from None
        if root is None or not isinstance(root, yaml.MappingNode):
            line = f"line {root.start_mark.line + 1}: " if root is not None else ""
            raise ScenarioError(f"{name}: {line}the scenario is not a mapping; expected a mapping "
                                "with the keys 'parameters' (optional) and 'events'")
        return _read(reader, root)
    finally:
        reader.loader.dispose()


def _read(reader: _Reader, root) -> Scenario:
    top = reader.mapping(root, "the scenario")
    for key, (key_node, _) in top.items():
        if key not in TOP_LEVEL_KEYS:
            reader.fail(key_node, f"unknown key '{key}'; expected 'parameters' (optional) and 'events'")
    specs = parameter_specs()
    physics_fields = {f.name for f in dataclasses.fields(Parameters)}
    parameters = {}
    if "parameters" in top:
        for pname, (key_node, value_node) in reader.mapping(top["parameters"][1], "parameters").items():
            if pname not in specs or pname == SCENARIO_PARAMETER:
                known = ", ".join(n for n in specs if n != SCENARIO_PARAMETER)
                reader.fail(key_node, f"parameters: unknown parameter '{pname}'; known parameters: {known}")
            parameters[pname] = _coerce(reader, value_node, pname, None, "parameters: ")
    physics = {n: v for n, v in parameters.items() if n in physics_fields}
    _check_physics(reader, physics, top["parameters"][1] if "parameters" in top else root, None)

    events = []
    if "events" not in top:
        reader.fail(root, "no 'events'; expected a list of events (may be empty: events: [])")
    events_node = top["events"][1]
    if isinstance(events_node, yaml.ScalarNode) and events_node.tag == "tag:yaml.org,2002:null":
        events_node = yaml.SequenceNode("tag:yaml.org,2002:seq", [], events_node.start_mark)
    if not isinstance(events_node, yaml.SequenceNode):
        reader.fail(events_node, "'events' is not a list; expected a list of {t: TIME, KIND: {...}}")
    previous = None
    for index, node in enumerate(events_node.value):
        event = _read_event(reader, node, index, previous, specs)
        if event.kind == "set":
            changed = {n: v for n, v in event.values.items() if n in physics_fields}
            if changed:
                physics = {**physics, **changed}
                _check_physics(reader, physics, node, index)
        events.append(event)
        previous = event.t
    return Scenario(parameters=parameters, events=tuple(events))


def _check_physics(reader: _Reader, physics: dict, node, index):
    """The physics parameters in force, checked together (a porosity needs a table, ...)."""
    try:
        Parameters.create(physics)
    except ParameterError as exc:
        reader.fail(node, str(exc), index)


def _coerce(reader: _Reader, node, pname: str, index, prefix: str):
    spec, value = parameter_specs()[pname], reader.value(node)
    if spec.kind in (float, int) and isinstance(value, str):    # typed, as the node's parameters
        reader.fail(node, f"{prefix}parameter '{pname}': got the string {value!r}; expected "
                    f"{spec.allowed()}", index)
    try:
        return spec.coerce(value)
    except ParameterError as exc:
        reader.fail(node, prefix + str(exc), index)


def _read_event(reader: _Reader, node, index: int, previous: float | None, specs) -> ScenarioEvent:
    kinds = ", ".join(EVENT_FIELDS)
    fields = reader.mapping(node, "the event", index)
    if "t" not in fields:
        reader.fail(node, f"no time 't'; expected {{t: TIME, KIND: {{...}}}} with KIND one of {kinds}", index)
    t = reader.value(fields["t"][1])
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) or t < 0:
        reader.fail(fields["t"][1], f"t = {t!r}; expected a finite time >= 0 in s", index)
    t = float(t)
    if previous is not None and not t > previous:
        reader.fail(fields["t"][1], f"t = {t:g} s is not after the previous event's t = {previous:g} s; "
                    "expected events in increasing time order", index)
    others = [k for k in fields if k != "t"]
    if len(others) != 1 or others[0] not in EVENT_FIELDS:
        unknown = [k for k in others if k not in EVENT_FIELDS]
        problem = (f"unknown event kind '{unknown[0]}'" if unknown
                   else f"{len(others)} event kinds ({', '.join(others) or 'none'})")
        reader.fail(node, f"{problem}; expected exactly one of {kinds} beside t", index)
    kind = others[0]
    body = reader.mapping(fields[kind][1], kind, index)
    if kind == "set":
        return ScenarioEvent(t, kind, _read_set(reader, fields[kind][1], body, index, specs))
    allowed = EVENT_FIELDS[kind]
    optional = OPTIONAL_EVENT_FIELDS.get(kind, {})
    for key, (key_node, _) in body.items():
        if key not in allowed and key not in optional:
            expected = ", ".join([*allowed, *(f"{n} (optional)" for n in optional)]) if allowed \
                else "no fields ({})"
            reader.fail(key_node, f"{kind}: unknown field '{key}'; expected {expected}", index)
    values = {}
    for key, pname in allowed.items():
        if key not in body:
            reader.fail(fields[kind][1], f"{kind}: missing '{key}'; a {kind} needs "
                        + ", ".join(allowed), index)
        values[key] = _event_field(reader, body[key][1], kind, key, pname, index, specs)
    for key, pname in optional.items():
        if key in body:
            values[key] = _event_field(reader, body[key][1], kind, key, pname, index, specs)
    return ScenarioEvent(t, kind, values)


def _event_field(reader: _Reader, node, kind: str, key: str, pname: str, index: int, specs):
    """One field of a kick or wind gust, in the range of the parameter ``pname``."""
    if pname in specs:
        value = _coerce(reader, node, pname, index, f"{kind}.{key}: ")
    else:                                 # the parameter table has no such entry: type checks only
        value = reader.value(node)
        if key == "direction":
            if value not in GUST_DIRECTIONS:
                reader.fail(node, f"{kind}.{key}: {value!r}; expected one of {', '.join(GUST_DIRECTIONS)}",
                            index)
        elif isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            reader.fail(node, f"{kind}.{key}: {value!r}; expected a finite number", index)
        value = value if key == "direction" else float(value)
    if key == "duration" and not value > 0.0:
        reader.fail(node, f"{kind}.duration: {value:g} s; expected a duration > 0 s", index)
    return value


def _read_set(reader: _Reader, node, body: dict, index: int, specs) -> dict:
    if not body:
        reader.fail(node, "set: nothing to set; expected {NAME: VALUE, ...} of live parameters", index)
    values = {}
    for pname, (key_node, value_node) in body.items():
        spec = specs.get(pname)
        if spec is None:
            reader.fail(key_node, f"set: unknown parameter '{pname}'; known parameters: "
                        + ", ".join(n for n, s in specs.items() if not s.read_only), index)
        if spec.read_only:
            reader.fail(key_node, f"set: parameter '{pname}' is read-only (set at start only, in "
                        "'parameters'); live parameters: "
                        + ", ".join(n for n, s in specs.items() if not s.read_only), index)
        values[pname] = _coerce(reader, value_node, pname, index, "set: ")
    return values


def start_parameters(scenario: Scenario | None, values=None) -> Parameters:
    """The physics parameters at the start of ``scenario``'s run: its ``parameters`` under
    ``values`` (the caller's, e.g. the command line's -p: they win)."""
    physics_fields = {f.name for f in dataclasses.fields(Parameters)}
    start = {n: v for n, v in (scenario.parameters if scenario else {}).items() if n in physics_fields}
    return Parameters.create({**start, **(values or {})})
