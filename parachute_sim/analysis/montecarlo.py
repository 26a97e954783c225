"""Monte Carlo drops: many flights with scattered inputs, their landing dispersion and oscillations.

A SPEC (a YAML mapping, :func:`parse_spec`, a refused one raises :class:`SpecError`) gives
distributions of model parameters and scenario event values and the flight's ``duration`` and
``output_dt``; ``model: spatial`` flies every case on the spatial model. Case i draws from
``SeedSequence(seed).spawn(n)[i]``, so the results are identical bit for bit whatever the scheduler,
the number of workers and the chunk size. :func:`run_chunk` flies a chunk by
:func:`~parachute_sim.physics.batch.simulate_batch` (rk4); :func:`run_cases` runs the chunks here,
on an Executor or on a Dask cluster, and can resume an interrupted run. Per case the columns of
:data:`OUTPUT_COLUMNS`: touchdown, gamma statistics, the first period and damping of the first
segment between kicks and resets that oscillates (:mod:`~parachute_sim.analysis.segments`), drift,
the oscillation's kind and the status (:func:`spatial_case_outputs` for the spatial model).
:func:`write_outputs` writes ``cases.parquet``, ``summary.json`` (:func:`summary`), ``landing.geojson``
and the figures. See docs/montecarlo.md.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from parachute_sim.analysis import coning, footprint, segments
from parachute_sim.analysis import drop as drop_analysis
from parachute_sim.analysis.drop import DROP_OUTPUT_COLUMNS
from parachute_sim.physics import batch as batch_module
from parachute_sim.physics import registry, spatial
from parachute_sim.physics.batch import simulate_batch
from parachute_sim.physics.equations import COL, MAX_OMEGA, MAX_SPEED
from parachute_sim.physics.errors import ParachuteSimError
from parachute_sim.physics.files import replacing, write_text
from parachute_sim.physics.parameters import ParameterError, Parameters, parameter_specs
from parachute_sim.physics.place import PLACE_PARAMETERS, ground_lon_lat
from parachute_sim.physics.regime import combined_warnings
from parachute_sim.physics.scenario import EVENT_FIELDS, OPTIONAL_EVENT_FIELDS, Scenario, ScenarioEvent

DISTRIBUTIONS = ("normal", "truncnormal", "uniform", "choice", "constant")
#: The fields of each distribution: (required, optional).
DISTRIBUTION_FIELDS = {"normal": (("mean", "std"), ()), "truncnormal": (("mean", "std"), ("low", "high")),
                       "uniform": (("low", "high"), ())}
TOP_LEVEL_KEYS = ("cases", "seed", "duration", "output_dt", "parameters", "events")
DEFAULTS = {"cases": 1000, "seed": 0, "duration": 300.0, "output_dt": 0.1}
#: The integration step of every case (s): the node's, as simulate(method='rk4').
INTEGRATION_STEP = batch_module.DEFAULT_BATCH_STEP
#: The per-case outputs, after the inputs.
OUTPUT_COLUMNS = ("touchdown_t_s", "touchdown_east_m", "touchdown_north_m", "max_abs_gamma_rad",
                  "rms_gamma_rad", "T1_s", "k1_per_s", "max_abs_alpha_c_rad", "max_lateral_speed_mps",
                  "drift_mps")
#: The per-case column that says whether the first segment oscillates regularly ('regular',
#: 'irregular' or 'none'), after the outputs and before ``status``.
OSCILLATION_COLUMN = "oscillation"
#: The per-case outputs of the spatial model only, after :data:`OUTPUT_COLUMNS` in a spatial run.
SPATIAL_OUTPUT_COLUMNS = ("max_vertical_omega_rad_per_s",)
STATUSES = ("ok", "diverged", "no_touchdown")
DEFAULT_CHUNK_SIZE = 100
CHUNKS_DIR = "chunks"
RUN_FILE = "run.json"


class SpecError(ParachuteSimError, ValueError):
    """A Monte Carlo SPEC that is refused: one line naming the key and the problem."""


# -- the SPEC ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Distribution:
    """One input: ``kind`` (one of :data:`DISTRIBUTIONS`) and its ``args`` (a dict; for 'choice'
    {'values': [...]}, for 'constant' {'value': v})."""

    kind: str
    args: dict

    @property
    def varies(self) -> bool:
        """Whether the draws can differ (not a constant, nor a choice of one value)."""
        if self.kind == "choice":
            return len({repr(v) for v in self.args["values"]}) > 1
        return self.kind != "constant"

    def nominal(self):
        """The nominal value: a normal's mean (a truncated one's clipped into its bounds), a
        uniform's midpoint, a choice's first value, the constant."""
        a = self.args
        if self.kind == "constant":
            return a["value"]
        if self.kind == "choice":
            return a["values"][0]
        if self.kind == "uniform":
            return 0.5 * (a["low"] + a["high"])
        return min(max(float(a["mean"]), a.get("low", -math.inf)), a.get("high", math.inf))

    def draw(self, rng: np.random.Generator):
        """One value from ``rng`` (constants draw nothing)."""
        a = self.args
        if self.kind == "constant":
            return a["value"]
        if self.kind == "normal":
            return float(rng.normal(a["mean"], a["std"]))
        if self.kind == "uniform":
            return float(rng.uniform(a["low"], a["high"]))
        if self.kind == "choice":
            return a["values"][int(rng.integers(len(a["values"])))]
        from scipy.special import ndtr, ndtri
        lo = ndtr((a.get("low", -math.inf) - a["mean"]) / a["std"])
        hi = ndtr((a.get("high", math.inf) - a["mean"]) / a["std"])
        x = float(a["mean"] + a["std"] * ndtri(lo + rng.random() * (hi - lo)))
        return min(max(x, a.get("low", -math.inf)), a.get("high", math.inf))


@dataclass(frozen=True)
class EventSpec:
    """One scenario event of the SPEC: its ``kind`` and the distribution of ``t`` and of each value
    (``t`` first, then by name)."""

    kind: str
    fields: dict           # name -> Distribution, 't' first


@dataclass(frozen=True)
class Spec:
    """A parsed SPEC: the run's ``cases``, ``seed``, ``duration`` (s), ``output_dt`` (s), the
    ``parameters`` (name -> :class:`Distribution`, sorted by name) and ``events``
    (:class:`EventSpec`)."""

    cases: int
    seed: int
    duration: float
    output_dt: float
    parameters: dict
    events: tuple

    def input_columns(self) -> list[str]:
        """The input columns of the table: the parameters, turbulence_seed, the event values."""
        cols = list(self.parameters)
        if "turbulence_seed" not in cols:
            cols.append("turbulence_seed")
        for i, e in enumerate(self.events):
            cols += [f"event{i}.{e.kind}.{k}" for k in e.fields]
        return cols

    @property
    def model(self) -> str:
        """The model every case flies: ``parameters.model`` (a constant), the parameter's default
        without it."""
        dist = self.parameters.get("model")
        return dist.args["value"] if dist is not None else parameter_specs()["model"].default

    @property
    def releases(self) -> bool:
        """Whether a case may start at release (``start: release``, constant or a choice)."""
        dist = self.parameters.get("start")
        values = () if dist is None else (
            dist.args["values"] if dist.kind == "choice" else [dist.args["value"]])
        return "release" in values

    def output_columns(self) -> list[str]:
        """The output columns of the table (before ``status``): :data:`OUTPUT_COLUMNS`, for the
        model with a swing in space :data:`SPATIAL_OUTPUT_COLUMNS`, and for a drop from release
        :data:`~parachute_sim.analysis.drop.DROP_OUTPUT_COLUMNS`."""
        analysis = registry.kind(self.model).analysis
        spatial = analysis.in_space and analysis.swing is not None
        return [*OUTPUT_COLUMNS, *(SPATIAL_OUTPUT_COLUMNS if spatial else ()),
                *(DROP_OUTPUT_COLUMNS if self.releases else ())]

    def scattered(self) -> list[str]:
        """The inputs that differ from case to case: the parameters and event values with a
        distribution, and ``turbulence_seed`` when there is turbulence and the SPEC gives no seed.
        Empty: every case flies the same drop."""
        names = [n for n, d in self.parameters.items() if d.varies]
        names += [f"event{i}.{e.kind}.{k}" for i, e in enumerate(self.events)
                  for k, d in e.fields.items() if d.varies]
        turbulence = self.parameters.get("turbulence")
        if (turbulence is not None and (turbulence.varies or turbulence.args["value"] != "none")
                and "turbulence_seed" not in self.parameters):
            names.append("turbulence_seed")
        return names

    def nominal(self) -> Spec:
        """The SPEC of the one nominal drop: every distribution at its :meth:`Distribution.nominal`
        value (its turbulence seed drawn from the SPEC's seed as case 0's generator gives it)."""
        def constant(d: Distribution) -> Distribution:
            return Distribution("constant", {"value": d.nominal()})
        return Spec(1, self.seed, self.duration, self.output_dt,
                    {n: constant(d) for n, d in self.parameters.items()},
                    tuple(EventSpec(e.kind, {k: constant(d) for k, d in e.fields.items()})
                          for e in self.events))

    def fingerprint(self) -> str:
        """A digest of everything that determines the cases' inputs and flights."""
        text = repr((self.seed, self.duration, self.output_dt, sorted(self.parameters.items(), key=str),
                     self.events))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _fail(key: str, problem: str):
    raise SpecError(f"SPEC {key}: {problem}")


def _number(key: str, value, what: str = "a finite number") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        _fail(key, f"{value!r} is not {what}")
    return float(value)


def _distribution(key: str, node) -> Distribution:
    """The distribution of one input (a plain value is a constant)."""
    if not isinstance(node, Mapping):
        if isinstance(node, list):
            _fail(key, f"a list {node!r}; expected a value or one of {{{', '.join(DISTRIBUTIONS)}: ...}}")
        return Distribution("constant", {"value": node})
    if len(node) != 1 or next(iter(node)) not in DISTRIBUTIONS:
        _fail(key, f"unknown distribution {', '.join(map(str, node)) or '{}'}; expected exactly one of "
              + ", ".join(DISTRIBUTIONS))
    kind, body = next(iter(node.items()))
    if kind == "constant":
        return Distribution(kind, {"value": body})
    if kind == "choice":
        if not isinstance(body, list) or not body:
            _fail(f"{key}.choice", f"{body!r}; expected a non-empty list of values")
        return Distribution(kind, {"values": list(body)})
    required, optional = DISTRIBUTION_FIELDS[kind]
    if not isinstance(body, Mapping):
        _fail(f"{key}.{kind}", f"{body!r}; expected {{{', '.join(required + optional)}}}")
    for name in body:
        if name not in required + optional:
            _fail(f"{key}.{kind}.{name}", f"unknown field; expected {', '.join(required + optional)}")
    for name in required:
        if name not in body:
            _fail(f"{key}.{kind}", f"missing '{name}'; a {kind} needs {', '.join(required)}")
    args = {n: _number(f"{key}.{kind}.{n}", v) for n, v in body.items()}
    if "std" in args and not args["std"] > 0:
        _fail(f"{key}.{kind}.std", f"{args['std']:g}; expected a standard deviation > 0")
    low, high = args.get("low", -math.inf), args.get("high", math.inf)
    if not low < high:
        _fail(f"{key}.{kind}", f"low = {low:g} is not below high = {high:g}")
    return Distribution(kind, args)


def _field_checker(kind: str, name: str):
    """The check of one event field's value: the parameter whose range it takes, or None."""
    if name == "t":
        return None
    fields = {**(EVENT_FIELDS.get(kind) or {}), **OPTIONAL_EVENT_FIELDS.get(kind, {})}
    return parameter_specs().get(fields.get(name, name))


def _event(index: int, node) -> EventSpec:
    key = f"events[{index}]"
    if not isinstance(node, Mapping):
        _fail(key, f"{node!r}; expected {{KIND: {{t: ..., ...}}}} with KIND one of {', '.join(EVENT_FIELDS)}")
    body_t = {k: v for k, v in node.items() if k == "t"}
    kinds = [k for k in node if k != "t"]
    if len(kinds) != 1 or kinds[0] not in EVENT_FIELDS:
        _fail(key, f"event kinds {kinds}; expected exactly one of {', '.join(EVENT_FIELDS)}")
    kind = kinds[0]
    body = node[kind] if node[kind] is not None else {}
    if not isinstance(body, Mapping):
        _fail(f"{key}.{kind}", f"{body!r}; expected a mapping of t and the event's fields")
    body = {**body_t, **body}
    if "t" not in body:
        _fail(f"{key}.{kind}", "no time 't'")
    allowed = EVENT_FIELDS[kind]
    optional = OPTIONAL_EVENT_FIELDS.get(kind, {})
    specs = parameter_specs()
    for name in body:
        if name == "t":
            continue
        if allowed is None:                              # 'set': live parameters
            if name not in specs or specs[name].read_only or specs[name].group != "physics":
                _fail(f"{key}.set.{name}", "not a live physics parameter")
        elif name not in allowed and name not in optional:
            extra = f" (optional: {', '.join(optional)})" if optional else ""
            _fail(f"{key}.{kind}.{name}", f"unknown field; expected {', '.join(['t', *allowed])}{extra}")
    for name in allowed or {}:
        if name not in body:
            _fail(f"{key}.{kind}", f"missing '{name}'; a {kind} needs t, {', '.join(allowed)}")
    fields = {"t": _distribution(f"{key}.{kind}.t", body["t"])}
    fields.update({n: _distribution(f"{key}.{kind}.{n}", body[n]) for n in sorted(body) if n != "t"})
    return EventSpec(kind, fields)


def _check_parameters(params: Mapping) -> None:
    """Refuse a SPEC's ``parameters`` that name no physics parameter, or give a distribution over
    the place of the drop or over the model (one of each for the whole run)."""
    specs = parameter_specs()
    for name in params:
        if name not in specs or specs[name].group != "physics":
            _fail(f"parameters.{name}", "unknown parameter; known parameters: "
                  + ", ".join(n for n, s in specs.items() if s.group == "physics"))
    for name in PLACE_PARAMETERS:
        if isinstance(params.get(name), Mapping) and list(params[name]) != ["constant"]:
            _fail(f"parameters.{name}", "a distribution over the place of the drop; expected one "
                  "place for the whole run, a plain value (scatter the release point by the wind "
                  "or the events instead)")
    if "model" in params:
        node = params["model"]
        if isinstance(node, Mapping) and list(node) != ["constant"]:
            _fail("parameters.model", f"a distribution ({', '.join(map(str, node)) or '{}'}) over the model; "
                  f"expected one model for the whole run, a plain value: {' or '.join(registry.names())}")


def parse_spec(data: Mapping, cases: int | None = None, seed: int | None = None) -> Spec:
    """A :class:`Spec` from a SPEC mapping (``cases``, ``seed``: the caller's, they win).

    Checks the keys, the distributions and one draw of every case; raises :class:`SpecError`."""
    if not isinstance(data, Mapping):
        _fail("(top level)", f"{type(data).__name__}; expected a mapping of {', '.join(TOP_LEVEL_KEYS)}")
    for key in data:
        if key not in TOP_LEVEL_KEYS:
            _fail(str(key), f"unknown key; expected {', '.join(TOP_LEVEL_KEYS)}")
    values = {**DEFAULTS, **{k: data[k] for k in DEFAULTS if k in data}}
    if cases is not None:
        values["cases"] = cases
    if seed is not None:
        values["seed"] = seed
    for key in ("cases", "seed"):
        v = values[key]
        if isinstance(v, bool) or not isinstance(v, int) or v < (1 if key == "cases" else 0):
            _fail(key, f"{v!r}; expected an integer >= {1 if key == 'cases' else 0}")
    for key in ("duration", "output_dt"):
        if not _number(key, values[key]) > 0:
            _fail(key, f"{values[key]!r}; expected a positive number of seconds")
    per_output = values["output_dt"] / INTEGRATION_STEP
    if abs(per_output - round(per_output)) > 1e-9 * per_output:
        _fail("output_dt", f"{values['output_dt']!r}; expected a multiple of the integration step "
              f"{INTEGRATION_STEP:g} s")
    params = data.get("parameters") or {}
    if not isinstance(params, Mapping):
        _fail("parameters", f"{params!r}; expected a mapping NAME: DISTRIBUTION")
    _check_parameters(params)
    events = data.get("events") or []
    if not isinstance(events, list):
        _fail("events", f"{events!r}; expected a list of events")
    spec = Spec(int(values["cases"]), int(values["seed"]), float(values["duration"]),
                float(values["output_dt"]),
                {n: _distribution(f"parameters.{n}", params[n]) for n in sorted(params)},
                tuple(_event(i, e) for i, e in enumerate(events)))
    for i in range(spec.cases):                          # every case's inputs, checked
        inputs = case_inputs(spec, i, check=True)
        for k, e in enumerate(spec.events):
            col = f"event{k}.kick.azimuth"
            refusal = (registry.kick_refusal(registry.kind(spec.model), inputs.get(col, 0.0))
                       if e.kind == "kick" else None)
            if refusal is not None:
                _fail(col if refusal.of_azimuth else f"events[{k}]", f"case {i}: " + (
                    f"{inputs[col]:g} rad; a kick's azimuth other than 0 {refusal.reason}"
                    if refusal.of_azimuth else refusal.reason))
    return spec


def load_spec(path, cases: int | None = None, seed: int | None = None) -> Spec:
    """:func:`parse_spec` of a YAML file (a file that cannot be read or parsed: :class:`SpecError`)."""
    import yaml

    from parachute_sim.physics import yaml_text
    try:
        with open(path, encoding="utf-8") as f:
            data = yaml_text.safe_load(f)
    except OSError as exc:
        raise SpecError(f"SPEC {path}: cannot read it: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise SpecError(f"SPEC {path}: {' '.join(str(exc).split())}") from None
    return parse_spec(data if data is not None else {}, cases, seed)


# -- the cases ---------------------------------------------------------------------------------

def case_rng(seed: int, i: int) -> np.random.Generator:
    """Case i's generator: ``SeedSequence(seed).spawn(n)[i]`` (for any n > i)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i,)))


def _checked(key: str, pname: str, value, case: int):
    spec = parameter_specs().get(pname)
    if spec is None:                                     # an event time
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value < math.inf:
            _fail(key, f"case {case}: t = {value!r}; expected a finite time >= 0 in s")
        return float(value)
    try:
        return spec.coerce(value)
    except ParameterError as exc:
        problem = str(exc)
        if key == f"parameters.{pname}":                 # the key names the parameter already
            problem = problem.removeprefix(f"parameter '{pname}': ")
        _fail(key, f"case {case}: {problem}")


def case_inputs(spec: Spec, i: int, check: bool = False) -> dict:
    """Case i's inputs by column name (:meth:`Spec.input_columns`), drawn as the module says, each
    checked in its range (:class:`SpecError`); ``check``: the physics parameters also together."""
    rng = case_rng(spec.seed, i)
    out = {}
    for name, dist in spec.parameters.items():
        value = dist.draw(rng)
        out[name] = _checked(f"parameters.{name}", name, value, i)
    for k, e in enumerate(spec.events):
        for name, dist in e.fields.items():
            col = f"event{k}.{e.kind}.{name}"
            checker = _field_checker(e.kind, name)
            out[col] = _checked(col, checker.name if checker is not None else "t", dist.draw(rng), i)
    turbulence_seed = int(rng.integers(0, 2 ** 32))
    out.setdefault("turbulence_seed", turbulence_seed)
    if check:
        try:
            case_parameters(out)
        except ParameterError as exc:
            _fail(f"parameters.{exc.name}", f"case {i}: {exc}")
    return out


def case_parameters(inputs: Mapping) -> Parameters:
    """The model parameters of a case from its inputs."""
    fields = Parameters.__dataclass_fields__
    return Parameters.create({n: v for n, v in inputs.items() if n in fields})


def regime_warnings_of(spec: Spec) -> list[str]:
    """The run's warnings of cases far outside the report's regime: one line per quantity, with the
    number of cases and the most extreme value (:func:`~parachute_sim.physics.regime.combined_warnings`)."""
    return combined_warnings(case_parameters(case_inputs(spec, i)) for i in range(spec.cases))


def case_scenario(spec: Spec, inputs: Mapping) -> Scenario | None:
    """The scenario of a case from its inputs: its events in the order of their times."""
    events = []
    for k, e in enumerate(spec.events):
        prefix = f"event{k}.{e.kind}."
        values = {n: inputs[prefix + n] for n in e.fields if n != "t"}
        events.append(ScenarioEvent(float(inputs[prefix + "t"]), e.kind, values))
    events.sort(key=lambda ev: ev.t)
    return Scenario(events=tuple(events)) if events else None


# -- one chunk ---------------------------------------------------------------------------------

def case_outputs(result, wind_direction_deg: float | None = None, scenario: Scenario | None = None) -> dict:
    """The per-case outputs (:data:`OUTPUT_COLUMNS`, :data:`OSCILLATION_COLUMN` and ``status``) of
    one flight (a :class:`~parachute_sim.physics.simulator.SimulationResult`) flown with ``scenario``
    (its kicks and resets cut the flight in segments); the planar landing point placed along
    ``wind_direction_deg`` (deg clockwise from north; None: the flight's parameter). A spatial
    flight: :func:`spatial_case_outputs`, of a model without swing :func:`descent_case_outputs`."""
    analysis = registry.kind(result.params.model).analysis
    if analysis.swing is None:
        return descent_case_outputs(result)
    if analysis.in_space:
        return spatial_case_outputs(result, scenario)
    if wind_direction_deg is None:
        wind_direction_deg = result.params.wind_direction
    table = result.table
    out = {**dict.fromkeys(OUTPUT_COLUMNS, math.nan), OSCILLATION_COLUMN: "none"}
    g, vx, vy, om = (table[:, COL[n]] for n in ("gamma", "v_x", "v_y", "omega"))
    finite = bool(np.all(np.isfinite(table)))
    if (not finite or np.any(np.abs(vx) > MAX_SPEED) or np.any(np.abs(vy) > MAX_SPEED)
            or np.any(np.abs(om) > MAX_OMEGA) or np.any(np.abs(g) >= 0.5 * math.pi)):
        out["status"] = "diverged"
        return out
    out["max_abs_gamma_rad"] = float(np.max(np.abs(g)))
    out["rms_gamma_rad"] = float(np.sqrt(np.mean(g * g)))
    out["max_abs_alpha_c_rad"] = float(np.max(np.abs(table[:, COL["alpha_c"]])))
    lateral = -vx * np.sin(g) - vy * np.cos(g) + table[:, COL["w_y"]]          # (A.16)
    out["max_lateral_speed_mps"] = float(np.max(np.abs(lateral)))
    _swing_figures(out, table[:, COL["t"]], g, table[:, COL["y"]], flight_spans(result, scenario))
    if result.ground_contact is None:
        out["status"] = "no_touchdown"
        return out
    psi = math.radians(wind_direction_deg)
    y = float(table[-1, COL["y"]])
    out.update(touchdown_t_s=float(result.ground_contact), touchdown_east_m=y * math.sin(psi),
               touchdown_north_m=y * math.cos(psi), status="ok")
    return out


def spatial_case_outputs(result, scenario: Scenario | None = None) -> dict:
    """The per-case outputs (:data:`OUTPUT_COLUMNS`, :data:`SPATIAL_OUTPUT_COLUMNS`,
    :data:`OSCILLATION_COLUMN` and ``status``) of one spatial flight flown with ``scenario``, as the
    module says: the landing point its own (east, north) in m, the swing's figures in the swing's own
    vertical plane (oriented toward azimuth0)."""
    table, c = result.table, spatial.COL
    out = {**dict.fromkeys(OUTPUT_COLUMNS + SPATIAL_OUTPUT_COLUMNS, math.nan),
           OSCILLATION_COLUMN: "none"}
    g = table[:, c["gamma"]]
    v = table[:, c["v_east"]:c["v_up"] + 1]
    omega = table[:, c["omega_x"]:c["omega_z"] + 1]
    if (not np.all(np.isfinite(table)) or np.any(np.abs(v) > MAX_SPEED)
            or np.any(np.linalg.norm(omega, axis=1) > MAX_OMEGA) or np.any(g >= 0.5 * math.pi)):
        out["status"] = "diverged"
        return out
    out["max_abs_gamma_rad"] = float(np.max(g))
    out["rms_gamma_rad"] = float(np.sqrt(np.mean(g * g)))
    out["max_abs_alpha_c_rad"] = float(np.max(np.abs(table[:, c["alpha_c"]])))
    out["max_lateral_speed_mps"] = float(np.max(np.hypot(v[:, 0], v[:, 1])))
    out["max_vertical_omega_rad_per_s"] = float(np.max(np.abs(omega[:, 2])))
    run = coning.columns(table)
    d = coning.swing_direction(*coning.axis_tip(run))   # the swing's plane, then its orientation:
    psi = math.radians(result.params.wind_direction)
    for toward in (result.params.azimuth0, 0.5 * math.pi - psi):   # azimuth0, the wind's heading
        dot = math.cos(d - toward)
        if abs(dot) > 1e-9:
            d = d + math.pi if dot < 0.0 else d
            break
    _swing_figures(out, run["t"], coning.swing_angle(run, d),
                   run["east"] * math.cos(d) + run["north"] * math.sin(d), flight_spans(result, scenario))
    if result.ground_contact is None:
        out["status"] = "no_touchdown"
        return out
    out.update(touchdown_t_s=float(result.ground_contact), touchdown_east_m=float(table[-1, c["east"]]),
               touchdown_north_m=float(table[-1, c["north"]]), status="ok")
    return out


def descent_case_outputs(result) -> dict:
    """The per-case outputs (:data:`OUTPUT_COLUMNS`, :data:`OSCILLATION_COLUMN` 'none' and
    ``status``) of one flight of a model without swing: the landing point its (east, north) in m,
    drift_mps the load's mean horizontal speed over the flight, max_lateral_speed_mps its largest
    horizontal speed; the swing's figures NaN; a drop from release adds its opening
    (:func:`~parachute_sim.analysis.drop.opening`)."""
    out = {**dict.fromkeys(OUTPUT_COLUMNS, math.nan), OSCILLATION_COLUMN: "none"}
    analysis, names, table = registry.kind(result.params.model).analysis, result.output_names, result.table
    position = [table[:, names.index(n)] for n in analysis.position]
    velocity = table[:, [names.index(n) for n in analysis.velocity]]
    if not np.all(np.isfinite(table)) or np.any(np.abs(velocity) > MAX_SPEED):
        out["status"] = "diverged"
        return out
    out["max_lateral_speed_mps"] = float(np.max(np.hypot(velocity[:, 0], velocity[:, 1])))
    if result.params.start == "release" and drop_analysis.has_phases(names):
        opening = drop_analysis.opening(table, names, result.params.altitude,
                                        registry.model_of(result.params).density)
        out.update({k: opening[k] for k in DROP_OUTPUT_COLUMNS})
    t = table[:, 0]
    span = float(t[-1] - t[0])
    out["drift_mps"] = (float(math.hypot(*(p[-1] - p[0] for p in position)) / span) if span > 0
                        else math.nan)
    if result.ground_contact is None:
        out["status"] = "no_touchdown"
        return out
    out.update(touchdown_t_s=float(result.ground_contact), touchdown_east_m=float(position[0][-1]),
               touchdown_north_m=float(position[1][-1]), status="ok")
    return out


def flight_spans(result, scenario: Scenario | None) -> list:
    """The segments (:func:`~parachute_sim.analysis.segments.spans`) of a flight flown with
    ``scenario``: cut at its kicks and resets, the samples within one integration step after each
    (where the fixed-step flight applies it) left out, with the linear swing of the flight's
    parameters and the scenario's sets."""
    events = [{"t_s": e.t, "kind": e.kind, "message": e.kind, "values": e.values}
              for e in (scenario.events if scenario is not None else ())]
    return segments.spans(result.table[:, 0], events, result.params, instant=INTEGRATION_STEP)


def _swing_figures(out: dict, t: np.ndarray, gamma: np.ndarray, along: np.ndarray, spans: list) -> None:
    """Into ``out``: the ``oscillation`` ('regular', 'irregular'; 'none' without one) of the first
    segment of ``spans`` that has a full oscillation of ``gamma`` (rad) at times ``t`` (s), T1_s and
    k1_per_s its first oscillation when it is regular (else NaN), and drift_mps, the velocity of
    the position ``along`` (m) over whole oscillations of each segment, pooled (as
    :func:`~parachute_sim.analysis.segments.summarize` takes them)."""
    swings = [segments.swing_of(t, gamma, s) for s in spans]
    first = next((w for w in swings if w.regularity.oscillation != "none"), swings[0])
    out[OSCILLATION_COLUMN] = first.regularity.oscillation
    if first.regular:
        out["T1_s"] = float(first.oscillations.period[0])
        out["k1_per_s"] = float(first.oscillations.damping[0])
    out["drift_mps"] = segments.pooled_rate(t, along, [w.window for w in swings])


@contextlib.contextmanager
def _fly_threads(threads: int | None):
    """Within the block, simulate_batch flies its cases on ``threads`` threads (None: its default)."""
    previous = batch_module.FLY_WORKERS
    if threads is not None:
        batch_module.FLY_WORKERS = threads
    try:
        yield
    finally:
        batch_module.FLY_WORKERS = previous


def _flights(spec: Spec, params: list, scenarios: list) -> list:
    """The flights of a chunk: one simulate_batch call; if it refuses a case (e.g. a kick past
    pi/2), the cases one by one, a refused one being None."""
    try:
        return simulate_batch(params, spec.duration, spec.output_dt, method="rk4",
                              integration_step=INTEGRATION_STEP, scenarios=scenarios).results()
    except (ParachuteSimError, ArithmeticError):
        if len(params) == 1:
            return [None]
        return [f for p, s in zip(params, scenarios) for f in _flights(spec, [p], [s])]


def run_chunk(spec: Spec, cases: list[int], threads: int | None = None) -> list[dict]:
    """The rows (inputs, outputs, status) of ``cases``, flown in one simulate_batch call on
    ``threads`` threads (None: simulate_batch's default)."""
    inputs = [case_inputs(spec, i) for i in cases]
    params = [case_parameters(x) for x in inputs]
    scenarios = [case_scenario(spec, x) for x in inputs]
    with _fly_threads(threads):
        flights = _flights(spec, params, scenarios)
    rows = []
    for i, x, flight, scenario in zip(cases, inputs, flights, scenarios):
        out = (case_outputs(flight, scenario=scenario) if flight is not None
               else {**dict.fromkeys(spec.output_columns(), math.nan), OSCILLATION_COLUMN: "none",
                     "status": "diverged"})
        rows.append({"case": i, **x, **out})
    return rows


def _frame(spec: Spec, rows: list[dict]):
    import pandas as pd
    columns = ["case", *spec.input_columns(), *spec.output_columns(), OSCILLATION_COLUMN, "status"]
    frame = pd.DataFrame(rows, columns=columns)
    frame["case"] = frame["case"].astype("int64")
    frame["turbulence_seed"] = frame["turbulence_seed"].astype("int64")
    return frame


# -- running the chunks ------------------------------------------------------------------------

def chunks_of(cases: list[int], size: int) -> list[list[int]]:
    """``cases`` in chunks of ``size`` (the last one shorter)."""
    return [cases[k:k + size] for k in range(0, len(cases), size)]


def _chunk_path(directory: Path, cases: list[int]) -> Path:
    return directory / CHUNKS_DIR / f"cases-{cases[0]:08d}-{cases[-1]:08d}.parquet"


def _write_chunk(directory: Path, spec: Spec, rows: list[dict]) -> None:
    """One chunk's rows as a parquet file, written whole then renamed (never seen half written)."""
    with replacing(_chunk_path(directory, [r["case"] for r in rows])) as tmp:
        _frame(spec, rows).to_parquet(tmp, engine="pyarrow", index=False)


def _read_chunks(directory: Path):
    """Every chunk file written so far, as one DataFrame (None if there is none)."""
    import pandas as pd
    files = sorted((directory / CHUNKS_DIR).glob("*.parquet"))
    if not files:
        return None
    return pd.concat([pd.read_parquet(f, engine="pyarrow") for f in files], ignore_index=True)


def cases_written(directory) -> int:
    """The number of cases whose rows are in the chunk files of ``directory`` (from the files'
    metadata, without reading the rows)."""
    import pyarrow.parquet as pq
    return sum(pq.read_metadata(f).num_rows for f in (Path(directory) / CHUNKS_DIR).glob("*.parquet"))


def _prepare_directory(directory: Path, spec: Spec, resume: bool) -> set:
    """Make ``directory`` ready: its run file and chunks; returns the cases already done
    (``resume``; a run of another SPEC, seed or case count is refused)."""
    run = {"fingerprint": spec.fingerprint(), "cases": spec.cases, "seed": spec.seed}
    chunks = directory / CHUNKS_DIR
    run_file = directory / RUN_FILE
    if resume and run_file.is_file():
        previous = json.loads(run_file.read_text())
        if previous != run:
            raise SpecError(f"--resume: {directory} holds another run (cases {previous.get('cases')}, "
                            f"seed {previous.get('seed')}, another SPEC or the same); expected cases "
                            f"{spec.cases}, seed {spec.seed} and the same SPEC")
        for tmp in chunks.glob("*.tmp"):
            tmp.unlink()
        done = _read_chunks(directory)
        return set() if done is None else set(int(c) for c in done["case"])
    chunks.mkdir(parents=True, exist_ok=True)
    for old in list(chunks.glob("*.parquet")) + list(chunks.glob("*.tmp")):
        old.unlink()
    write_text(run_file, json.dumps(run))
    return set()


def _is_dask_client(client) -> bool:
    return type(client).__module__.startswith("distributed")


def run_cases(spec: Spec, client=None, chunk_size: int = DEFAULT_CHUNK_SIZE, out=None,
              resume: bool = False, progress=None):
    """Fly every case of ``spec`` and return the table (a pandas DataFrame sorted by ``case``).

    ``client``: None (in this process), a :class:`concurrent.futures.Executor` or a
    ``dask.distributed.Client``; ``chunk_size``: cases per simulate_batch call; ``out``: a folder
    where the rows are written per chunk (``resume``: the cases already there are not flown again);
    ``progress``: a callable given the number of cases of each chunk done (and, first, with
    ``initial=`` the number already done)."""
    directory = Path(out) if out is not None else None
    done = _prepare_directory(directory, spec, resume) if directory is not None else set()
    todo = [i for i in range(spec.cases) if i not in done]
    if progress is not None:
        progress(0, initial=len(done))
    rows: list[dict] = []

    def take(chunk_rows):
        if directory is not None:
            _write_chunk(directory, spec, chunk_rows)
        else:
            rows.extend(chunk_rows)
        if progress is not None:
            progress(len(chunk_rows))

    chunks = chunks_of(todo, chunk_size)
    if client is None:
        for chunk in chunks:
            take(run_chunk(spec, chunk))
    elif _is_dask_client(client):
        from distributed import as_completed
        futures = [client.submit(run_chunk, spec, chunk, 1, key=f"montecarlo-{spec.fingerprint()}-"
                                 f"{chunk[0]}-{chunk[-1]}") for chunk in chunks]
        try:
            for future in as_completed(futures):
                take(future.result())
        finally:
            client.cancel(futures)
    else:
        from concurrent.futures import as_completed
        futures = [client.submit(run_chunk, spec, chunk, 1) for chunk in chunks]
        try:
            for future in as_completed(futures):
                take(future.result())
        finally:
            for future in futures:
                future.cancel()
    if directory is not None:
        frame = _read_chunks(directory)
        if frame is None:
            frame = _frame(spec, [])
    else:
        frame = _frame(spec, rows)
    frame = frame.sort_values("case", kind="stable").reset_index(drop=True)
    if len(frame) != spec.cases or not np.array_equal(frame["case"].to_numpy(), np.arange(spec.cases)):
        raise RuntimeError(f"the run's table holds {len(frame)} rows for {spec.cases} cases")
    return frame


def run(spec, cases: int | None = None, seed: int | None = None, client=None,
        chunk_size: int = DEFAULT_CHUNK_SIZE):
    """The Monte Carlo drops of ``spec`` (a SPEC mapping, a :class:`Spec` or a YAML file's path)
    with ``cases`` and ``seed`` (None: the SPEC's), as a pandas DataFrame, one row per case.
    With a Dask ``Client`` (or an Executor) the chunks run on it; otherwise in this process."""
    if isinstance(spec, Spec):
        if cases is not None or seed is not None:
            spec = Spec(cases if cases is not None else spec.cases, seed if seed is not None else spec.seed,
                        spec.duration, spec.output_dt, spec.parameters, spec.events)
    elif isinstance(spec, Mapping):
        spec = parse_spec(spec, cases, seed)
    else:
        spec = load_spec(spec, cases, seed)
    return run_cases(spec, client=client, chunk_size=chunk_size)


# -- summary and figures -----------------------------------------------------------------------

def _statistics(values: np.ndarray) -> dict:
    v = values[np.isfinite(values)]
    if not len(v):
        return {"count": 0}
    q = np.percentile(v, [5, 50, 95])
    return {"count": int(len(v)), "mean": float(np.mean(v)), "std": float(np.std(v, ddof=1)) if len(v) > 1
            else 0.0, "min": float(np.min(v)), "p5": float(q[0]), "median": float(q[1]),
            "p95": float(q[2]), "max": float(np.max(v))}


def landing_points(frame) -> tuple[np.ndarray, np.ndarray]:
    """(east, north) in m of the landing points of a table's 'ok' cases."""
    ok = frame[frame["status"] == "ok"]
    return ok["touchdown_east_m"].to_numpy(float), ok["touchdown_north_m"].to_numpy(float)


def summary(frame) -> dict:
    """``summary.json``: ``landing`` (of the 'ok' cases: mean and standard deviation of east and
    north (m), cep50_m/cep95_m/cep99_m with their bootstrap intervals and the containment ellipses
    p50/p90/p95/p99 of :mod:`~parachute_sim.analysis.footprint`), ``outputs`` (count, mean, std,
    min, p5, median, p95, max of every output) and ``status`` (cases by status)."""
    east, north = landing_points(frame)
    landing: dict[str, Any] = {"cases": int(len(east))}
    if len(east):
        landing.update(mean_east_m=float(np.mean(east)), mean_north_m=float(np.mean(north)),
                       std_east_m=float(np.std(east, ddof=1)) if len(east) > 1 else 0.0,
                       std_north_m=float(np.std(north, ddof=1)) if len(east) > 1 else 0.0,
                       **footprint.cep(east, north),
                       cep_bootstrap={"resamples": footprint.BOOTSTRAP_RESAMPLES,
                                      "level": footprint.BOOTSTRAP_LEVEL},
                       ellipses={f"p{round(100 * e.probability)}": e.as_dict()
                                 for e in footprint.containment_ellipses(east, north)})
    return {"cases": int(len(frame)), "landing": landing,
            "outputs": {c: _statistics(frame[c].to_numpy(float))
                        for c in (*OUTPUT_COLUMNS, *SPATIAL_OUTPUT_COLUMNS, *DROP_OUTPUT_COLUMNS)
                        if c in frame},
            "status": {s: int((frame["status"] == s).sum()) for s in STATUSES}}


def figures(frame, directory, target=None) -> list[Path]:
    """landing.png (the touchdown points, their mean, the containment ellipses, the CEP circles,
    the release point, the mean wind's heading and the ``target`` (east, north in m) when given),
    max_abs_gamma.png and k1.png (histograms of max |gamma| in degrees and of the first
    oscillation's k in 1/s)."""
    from parachute_sim.analysis.plots import pyplot, save_figure
    plt = pyplot()
    directory = Path(directory)
    east, north = landing_points(frame)
    fig, ax = plt.subplots(figsize=(7.5, 7.5), layout="constrained")
    ax.scatter(east, north, s=4, alpha=0.4, label=f"touchdown ({len(east)} cases)")
    ax.plot(0.0, 0.0, "g^", ms=9, label="release point")
    if target is not None:
        ax.plot(*target, "mx", ms=12, mew=2, label="target")
    if len(east) > 1:
        me, mn = np.mean(east), np.mean(north)
        ax.plot(me, mn, "k+", ms=12, label="mean point")
        for e, style in zip(footprint.containment_ellipses(east, north), ("-", "--", "-.", ":")):
            ax.plot(*footprint.ellipse_outline(e), "r" + style,
                    label=f"{100 * e.probability:g} % ellipse ({100 * e.inside:.1f} % inside)")
        for (q, r), style in zip(footprint.cep_radii(east, north).items(), ("-", "--", ":")):
            ax.plot(*footprint.circle_outline((me, mn), r, 145), "b" + style, lw=0.8,
                    label=f"CEP{q} {r:.0f} m")
    _wind_arrow(ax, frame)
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal", adjustable="datalim")
    _geodetic_ticks(ax, frame)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=7)
    ax.set_title("Landing dispersion")
    paths = [save_figure(fig, directory / "landing.png")]
    for column, name, scale, label in (("max_abs_gamma_rad", "max_abs_gamma.png", 180 / math.pi,
                                        "max |gamma| [deg]"),
                                       ("k1_per_s", "k1.png", 1.0, "first oscillation's damping k [1/s]")):
        v = frame[column].to_numpy(float) * scale
        v = v[np.isfinite(v)]
        fig, ax = plt.subplots(figsize=(7, 4.5))
        ax.hist(v, bins=min(50, max(5, len(v) // 10)) if len(v) else 5)
        ax.set_xlabel(label)
        ax.set_ylabel("cases")
        ax.grid(True, alpha=0.3)
        paths.append(save_figure(fig, directory / name))
    return paths


def _geodetic_ticks(ax, frame) -> None:
    """Longitude ticks on top and latitude ticks on the right of the east/north axes (m) when the
    table places the drop (its origin columns), by the local scale of the world frame at the origin
    (pymap3d: the degrees of 1 km east and north; within 0.2 m of the exact place over 1 km)."""
    if not all(n in frame for n in PLACE_PARAMETERS[:2]) or not len(frame):
        return
    from matplotlib.ticker import FormatStrFormatter
    origin = origin_of(frame)
    lon, lat = ground_lon_lat(*origin)(np.array([1000.0, 0.0]), np.array([0.0, 1000.0]))
    per_m_lon, per_m_lat = (lon[0] - origin[1]) / 1000.0, (lat[1] - origin[0]) / 1000.0
    top = ax.secondary_xaxis("top", functions=(lambda e: origin[1] + e * per_m_lon,
                                               lambda x: (x - origin[1]) / per_m_lon))
    right = ax.secondary_yaxis("right", functions=(lambda n: origin[0] + n * per_m_lat,
                                                   lambda y: (y - origin[0]) / per_m_lat))
    for axis in (top.xaxis, right.yaxis):
        axis.set_major_formatter(FormatStrFormatter("%.4f"))
    top.set_xlabel("longitude [deg]")
    right.set_ylabel("latitude [deg]")


def _wind_arrow(ax, frame) -> None:
    """An arrow from the release point along the cases' mean wind heading (where it blows toward),
    when the table has the wind."""
    if "wind_direction" not in frame or "wind_speed" not in frame:
        return
    speed = frame["wind_speed"].to_numpy(float)
    heading = np.radians(frame["wind_direction"].to_numpy(float))
    east, north = np.mean(speed * np.sin(heading)), np.mean(speed * np.cos(heading))
    if not (math.isfinite(east) and math.isfinite(north)) or math.hypot(east, north) == 0.0:
        return
    length = 0.25 * max(1.0, float(np.ptp(ax.get_xlim())))
    scale = length / math.hypot(east, north)
    ax.annotate("", xy=(east * scale, north * scale), xytext=(0.0, 0.0),
                arrowprops={"arrowstyle": "->", "color": "tab:green"})
    toward = math.degrees(math.atan2(east, north)) % 360.0
    ax.plot([], [], color="tab:green",
            label=f"mean wind toward {toward:.0f} deg, {math.hypot(east, north):.1f} m/s")


def origin_of(frame) -> tuple[float, float, float]:
    """The place of the world origin (:data:`~parachute_sim.physics.place.PLACE_PARAMETERS`: deg,
    deg, m) of a table's cases: its columns (a constant of the SPEC), else the defaults."""
    specs = parameter_specs()
    return tuple(float(frame[n].iloc[0]) if n in frame and len(frame) else float(specs[n].default)
                 for n in PLACE_PARAMETERS)


def origin_of_spec(spec: Spec) -> tuple[float, float, float]:
    """The place of the world origin (deg, deg, m) of a SPEC: its constants, else the defaults."""
    specs = parameter_specs()
    return tuple(float(spec.parameters[n].nominal()) if n in spec.parameters else float(specs[n].default)
                 for n in PLACE_PARAMETERS)


def landing_geojson(frame, target=None) -> dict:
    """``landing.geojson`` (:func:`~parachute_sim.analysis.footprint.landing_geojson`) of the
    'ok' cases, placed by :func:`origin_of`, with the ``target`` point (east, north in m) when
    given."""
    ok = frame[frame["status"] == "ok"]
    return footprint.landing_geojson(*landing_points(frame), ok["case"].to_numpy(),
                                     ground_lon_lat(*origin_of(frame)), target)


def write_outputs(frame, directory, with_figures: bool = True, target=None,
                  document: dict | None = None) -> list[Path]:
    """cases.parquet, summary.json, landing.geojson and (``with_figures``) the figures into
    ``directory``; ``target``: a target point (east, north in m of the cases' world frame) that
    the footprint and the landing figure show; ``document``: the table's :func:`summary` when the
    caller has it already."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = [directory / "cases.parquet", directory / "summary.json", directory / "landing.geojson"]
    with replacing(paths[0]) as tmp:
        frame.to_parquet(tmp, engine="pyarrow", index=False)
    document = summary(frame) if document is None else document
    write_text(paths[1], json.dumps(document, indent=2, allow_nan=False) + "\n")
    write_text(paths[2], json.dumps(landing_geojson(frame, target), allow_nan=False) + "\n")
    if with_figures:
        paths += figures(frame, directory, target)
    return paths
