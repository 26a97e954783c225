"""Parachute files: one canopy's geometry, coefficients, fill constant, inflation exponent and
apparent mass (YAML, ``config/canopies/``; the format: ``config/canopies/README.md``).

:func:`load_canopy` reads and checks a file into a :class:`Canopy`; :func:`shipped_canopies` lists
the shipped ones. A file that cannot be used raises :class:`CanopyFileError`, one line naming the
file, the field and the problem (the command line's exit status 2). :meth:`Canopy.inflation` gives
the opening's inputs (:class:`~parachute_sim.physics.inflation.CanopyInflation`),
:meth:`Canopy.table` the coefficient table, :meth:`Canopy.parameter_values` the model parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import yaml

from parachute_sim.physics import yaml_text
from parachute_sim.physics.aerodynamics import CoefficientTable, CoefficientTableError
from parachute_sim.physics.errors import ParachuteSimError
from parachute_sim.physics.inflation import CanopyInflation, ReefingStage
from parachute_sim.physics.parameters import ParameterError, config_dir, parameter_specs

#: The numeric fields: name -> (unit, lowest, highest, required). Those that are model parameters
#: take their range from config/parameters.yaml (None here).
NUMBERS = {
    "nominal_diameter": ("m", 0.1, 200.0, True),
    "canopy_radius": ("m", None, None, True),
    "line_length": ("m", None, None, True),
    "inertia_radius_sq": ("m^2", None, None, True),
    "axial_inertia_radius_sq": ("m^2", None, None, False),
    "apparent_mass": ("kg", None, None, True),
    "porosity": ("1", None, None, False),
    "drag_coefficient": ("1", 0.01, 5.0, False),
    "fill_constant": ("1", 0.01, 100.0, True),
    "inflation_exponent": ("1", 0.05, 20.0, True),
    "overinflation": ("1", 1.0, 3.0, False),
    "overinflation_time": ("s", 0.0, 60.0, False),
}
DEFAULTS = {"axial_inertia_radius_sq": 0.5, "overinflation": 1.0, "overinflation_time": 0.0}
#: The ways of giving the coefficients; a file names exactly one.
COEFFICIENT_FIELDS = ("porosity", "coefficients_file", "drag_coefficient")
TEXT_FIELDS = ("name", "description", "coefficients_file")
FIELDS = TEXT_FIELDS + tuple(NUMBERS) + ("reefing",)
#: The keys of a number given with its provenance.
NUMBER_KEYS = ("value", "unit", "source", "representative")
#: Rows of the table of a canopy given by its C_D0 alone (a drag body), deg.
DRAG_BODY_ALPHA_DEG = np.arange(0.0, 90.0 + 1e-9, 15.0)


class CanopyFileError(ParachuteSimError, ValueError):
    """A parachute file that cannot be used: ``path``, ``field`` (None for the whole file) and
    ``problem``, in one line."""

    def __init__(self, path, field: str | None, problem: str):
        where = f"field '{field}': " if field else ""
        super().__init__(f"canopy file {path}: {where}{problem}")
        self.path, self.field, self.problem = str(path), field, problem


@dataclass(frozen=True)
class Canopy:
    """A checked parachute file. Lengths in m, ``apparent_mass`` in kg at sea-level density
    (1.225 kg/m^3), ``overinflation_time`` in s, the rest in 1; the coefficients are given by
    ``porosity`` (a shipped table), ``coefficients_file`` (absolute path, '' when not used) or
    ``drag_coefficient`` (C_D0 on S = pi R^2 of a drag body: C_L = C_M = 0). ``sources``: field
    -> its source text; ``representative``: the fields marked as estimates."""

    path: str
    name: str
    description: str
    nominal_diameter: float
    canopy_radius: float
    line_length: float
    inertia_radius_sq: float
    axial_inertia_radius_sq: float
    apparent_mass: float
    porosity: float | None
    coefficients_file: str
    drag_coefficient: float | None
    fill_constant: float
    inflation_exponent: float
    overinflation: float
    overinflation_time: float
    reefing: tuple[ReefingStage, ...]
    sources: dict
    representative: frozenset

    @property
    def reference_area(self) -> float:
        """S = pi R^2 (m^2)."""
        return math.pi * self.canopy_radius ** 2

    def table(self) -> CoefficientTable:
        """The coefficient table: the shipped one, the named file, or a drag body's (C_D = C_D0,
        C_L = C_M_C = 0 from 0 to 90 deg)."""
        if self.porosity is not None:
            return CoefficientTable.shipped(self.porosity)
        if self.coefficients_file:
            return CoefficientTable.load(self.coefficients_file)
        zeros = np.zeros(len(DRAG_BODY_ALPHA_DEG))
        return CoefficientTable(np.radians(DRAG_BODY_ALPHA_DEG), zeros + self.drag_coefficient, zeros,
                                zeros, source=f"{self.path} (drag body)")

    @property
    def open_drag_area(self) -> float:
        """(C_D S)_open = C_D0 S (m^2)."""
        return self.table().C_D0 * self.reference_area

    def inflation(self) -> CanopyInflation:
        """The inputs of this canopy's opening."""
        return CanopyInflation(self.open_drag_area, self.nominal_diameter, self.fill_constant,
                               self.inflation_exponent, self.overinflation, self.overinflation_time,
                               self.reefing)

    def flight_values(self) -> dict:
        """The model parameters this file sets for a flight (:meth:`parameter_values`) and its
        opening's (nominal_diameter, fill_constant, inflation_exponent, overinflation,
        overinflation_time); a drag body's coefficients are its :meth:`table` (no porosity or
        coefficients file)."""
        return {**self.parameter_values(),
                **{k: getattr(self, k) for k in ("nominal_diameter", "fill_constant",
                                                 "inflation_exponent", "overinflation",
                                                 "overinflation_time")},
                **({"coefficients_file": ""} if self.drag_coefficient is not None else {})}

    def parameter_values(self) -> dict:
        """The model parameters this file sets (config/parameters.yaml names); the coefficients as
        ``porosity`` or ``coefficients_file``, not at all for a drag body (use :meth:`table`)."""
        out = {k: getattr(self, k) for k in ("canopy_radius", "line_length", "inertia_radius_sq",
                                             "axial_inertia_radius_sq", "apparent_mass")}
        if self.porosity is not None:
            out.update(porosity=self.porosity, coefficients_file="")
        elif self.coefficients_file:
            out["coefficients_file"] = self.coefficients_file
        return out


def canopies_dir() -> Path:
    """The folder of the shipped parachute files."""
    return config_dir() / "canopies"


def shipped_canopies() -> tuple[Path, ...]:
    """The shipped parachute files, by name."""
    return tuple(sorted(canopies_dir().glob("*.yaml")))


def canopy_path(canopy: str) -> Path:
    """The file of ``canopy``: a shipped canopy's name (``t10``: config/canopies/t10.yaml) or a
    path."""
    shipped = canopies_dir() / f"{canopy}.yaml"
    if "/" not in canopy and not canopy.endswith((".yaml", ".yml")) and shipped.is_file():
        return shipped
    return Path(canopy)


def canopy_of(canopy: str) -> Canopy:
    """The parachute file ``canopy`` (:func:`canopy_path`), read once while it is unchanged;
    raises :class:`CanopyFileError`."""
    path = canopy_path(canopy)
    if not path.is_file():
        names = ", ".join(p.stem for p in shipped_canopies())
        raise CanopyFileError(path, None, f"no such file; expected a shipped canopy's name "
                              f"({names}) or a parachute file's path")
    return _canopy_at(str(path.resolve()), path.stat().st_mtime_ns)


@lru_cache(maxsize=32)
def _canopy_at(path: str, stamp) -> Canopy:
    return load_canopy(path)


def load_canopy(path) -> Canopy:
    """Read and check a parachute file; raises :class:`CanopyFileError`."""
    path = Path(path)
    try:
        data = yaml_text.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise CanopyFileError(path, None, f"cannot read the file ({exc})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise CanopyFileError(path, None, f"not valid YAML{where}") from None
    if not isinstance(data, dict):
        raise CanopyFileError(path, None, "expected a mapping of fields (name: ..., "
                              "nominal_diameter: ..., ...)")
    for key in data:
        if key not in FIELDS:
            raise CanopyFileError(path, str(key), f"unknown field; known fields: {', '.join(FIELDS)}")
    values, sources, marked = {}, {}, set()
    for name in NUMBERS:
        values[name] = _number(path, name, data.get(name), sources, marked)
    for name in TEXT_FIELDS:
        if data.get(name) is not None and not isinstance(data[name], str):
            raise CanopyFileError(path, name, f"expected a string, got {type(data[name]).__name__}")
    if not data.get("name"):
        raise CanopyFileError(path, "name", "missing; expected the canopy's name")
    coefficients = _coefficients(path, data, values)
    return Canopy(path=str(path), name=data["name"], description=data.get("description") or "",
                  **{k: values[k] for k in NUMBERS if k not in COEFFICIENT_FIELDS}, **coefficients,
                  reefing=_reefing(path, data.get("reefing")), sources=sources,
                  representative=frozenset(marked))


def _number(path: Path, name: str, entry, sources: dict, marked: set):
    """One numeric field: a number, or a mapping of value, unit, source, representative."""
    unit, low, high, required = NUMBERS[name]
    if entry is None:
        if required:
            raise CanopyFileError(path, name, f"missing; expected a number in {unit}")
        return DEFAULTS.get(name)
    if isinstance(entry, dict):
        for key in entry:
            if key not in NUMBER_KEYS:
                raise CanopyFileError(path, name, f"unknown key {key!r}; expected {', '.join(NUMBER_KEYS)}")
        if "value" not in entry:
            raise CanopyFileError(path, name, "no 'value'")
        if "unit" in entry and str(entry["unit"]) != unit:
            raise CanopyFileError(path, name, f"unit {entry['unit']!r}; expected {unit!r}")
        if "source" in entry and not isinstance(entry["source"], str):
            raise CanopyFileError(path, name, "'source' must be a string")
        if not isinstance(entry.get("representative", False), bool):
            raise CanopyFileError(path, name, "'representative' must be true or false")
        if entry.get("source"):
            sources[name] = " ".join(entry["source"].split())
        if entry.get("representative"):
            marked.add(name)
        entry = entry["value"]
    if isinstance(entry, bool) or not isinstance(entry, (int, float)) or not math.isfinite(entry):
        raise CanopyFileError(path, name, f"{entry!r} is not a finite number")
    if low is None:
        try:
            return float(parameter_specs()[name].coerce(float(entry)))
        except ParameterError as exc:
            raise CanopyFileError(path, name, str(exc).split(": ", 1)[1]) from None
    if not low <= entry <= high:
        raise CanopyFileError(path, name, f"{entry:g} is out of range; expected [{low:g}, {high:g}] {unit}")
    return float(entry)


def _coefficients(path: Path, data: dict, values: dict) -> dict:
    """The one way the file gives the coefficients, checked (a table that loads)."""
    given = [k for k in COEFFICIENT_FIELDS if data.get(k) not in (None, "")]
    if len(given) != 1:
        raise CanopyFileError(path, "porosity" if not given else given[1],
                              "give exactly one of porosity (a shipped table), coefficients_file "
                              f"(a table of your own) or drag_coefficient (C_D0); got {len(given)}")
    out = {"porosity": values["porosity"], "coefficients_file": "",
           "drag_coefficient": values["drag_coefficient"]}
    if given[0] == "porosity":
        try:
            CoefficientTable.shipped(values["porosity"])
        except ValueError as exc:
            raise CanopyFileError(path, "porosity", str(exc)) from None
    elif given[0] == "coefficients_file":
        table = Path(data["coefficients_file"])
        table = table if table.is_absolute() else path.resolve().parent / table
        try:
            CoefficientTable.load(table)
        except CoefficientTableError as exc:
            raise CanopyFileError(path, "coefficients_file", str(exc)) from None
        out["coefficients_file"] = str(table)
    return out


def _reefing(path: Path, entry) -> tuple[ReefingStage, ...]:
    """The reefing stages: a list of {drag_area_ratio, disreef_time}, both increasing."""
    if entry is None:
        return ()
    if not isinstance(entry, list):
        raise CanopyFileError(path, "reefing", "expected a list of stages "
                              "({drag_area_ratio: ..., disreef_time: ...})")
    stages = []
    for k, stage in enumerate(entry):
        if not isinstance(stage, dict) or set(stage) != {"drag_area_ratio", "disreef_time"}:
            raise CanopyFileError(path, "reefing", f"stage {k + 1}: expected exactly drag_area_ratio "
                                  "(1) and disreef_time (s after line stretch)")
        r, t = stage["drag_area_ratio"], stage["disreef_time"]
        if not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                   for x in (r, t)):
            raise CanopyFileError(path, "reefing", f"stage {k + 1}: values must be finite numbers")
        low_r, low_t = (stages[-1].drag_area_ratio, stages[-1].disreef_time) if stages else (0.0, 0.0)
        if not low_r < r < 1.0:
            raise CanopyFileError(path, "reefing", f"stage {k + 1}: drag_area_ratio {r:g} must lie in "
                                  f"({low_r:g}, 1), above the stage before")
        if not t > low_t:
            raise CanopyFileError(path, "reefing", f"stage {k + 1}: disreef_time {t:g} s must be after "
                                  f"{low_t:g} s")
        stages.append(ReefingStage(float(r), float(t)))
    return tuple(stages)
