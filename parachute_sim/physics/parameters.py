"""Model parameters of the parachute-load system, in SI units.

The defaults, units and allowed ranges are data: ``config/parameters.yaml``. This module reads that file
once, checks values against it and holds a validated, immutable parameter set (:class:`Parameters`).
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from typing import Any

import yaml

from parachute_sim.physics.errors import ParachuteSimError

#: Sea-level standard density rho0 in kg/m^3 (ICAO); apparent mass is given at this density.
RHO0 = 1.225


class ParameterError(ParachuteSimError, ValueError):
    """A parameter value that is refused; ``name`` is the parameter, the message says what is allowed."""

    def __init__(self, name: str, message: str):
        super().__init__(f"parameter '{name}': {message}")
        self.name = name


def config_dir() -> Path:
    """Directory holding the package's data (``parameters.yaml``, coefficient tables).

    Looked up, in order: ``$PARACHUTE_SIM_CONFIG_DIR``; the source tree (``config/`` beside the
    ``parachute_sim`` package); ``share/parachute_sim/config`` under a parent of the package (a pip
    or colcon install). Found once per value of the variable.
    """
    return _config_dir(os.environ.get("PARACHUTE_SIM_CONFIG_DIR"))


@lru_cache(maxsize=8)
def _config_dir(env: str | None) -> Path:
    candidates = [Path(env)] if env else []
    package = Path(__file__).resolve().parents[1]          # parachute_sim/
    candidates.append(package.parent / "config")
    candidates += [p / "share" / "parachute_sim" / "config" for p in package.parents]
    for c in candidates:
        if (c / "parameters.yaml").is_file():
            return c
    raise FileNotFoundError(
        "parachute_sim: cannot find config/parameters.yaml (set PARACHUTE_SIM_CONFIG_DIR)")


@dataclasses.dataclass(frozen=True)
class ParameterSpec:
    """Definition of one parameter as written in ``config/parameters.yaml``."""

    name: str
    default: Any
    unit: str
    description: str
    group: str
    min: float | None = None
    max: float | None = None
    choices: tuple | None = None
    read_only: bool = False

    @property
    def kind(self) -> type:
        """Python type of the value: float, int (a whole number, e.g. a seed), bool or str."""
        return type(self.default)

    def allowed(self) -> str:
        """Human-readable statement of the allowed values."""
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind is int:
            return f"an integer in [{self.min}, {self.max}]"
        if self.min is not None:
            unit = f" {self.unit}" if self.unit and self.unit != "1" else ""
            return f"a finite number in [{self.min:g}, {self.max:g}]{unit}"
        if self.kind is bool:
            return "true or false"
        return "a string"

    def coerce(self, value: Any) -> Any:
        """Return ``value`` converted to this parameter's type, or raise :class:`ParameterError`."""
        if self.kind is float:
            if isinstance(value, bool):
                raise ParameterError(self.name, f"got a boolean; expected {self.allowed()}")
            if isinstance(value, str):
                try:
                    value = float(value.strip())
                except ValueError:
                    raise ParameterError(
                        self.name, f"{value!r} is not a number; expected {self.allowed()}") from None
            if not isinstance(value, (int, float)):
                raise ParameterError(
                    self.name, f"got {type(value).__name__}; expected {self.allowed()}")
            value = float(value)
            if not math.isfinite(value):
                raise ParameterError(self.name, f"{value} is not finite; expected {self.allowed()}")
            if not (self.min <= value <= self.max):
                raise ParameterError(self.name, f"{value:g} is out of range; expected {self.allowed()}")
            return value
        if self.kind is int:
            return self._coerce_int(value)
        if self.kind is bool:
            if isinstance(value, str) and value.strip().lower() in ("true", "false"):
                return value.strip().lower() == "true"
            if not isinstance(value, bool):
                raise ParameterError(self.name, f"{value!r} is not a boolean; expected {self.allowed()}")
            return value
        if not isinstance(value, str):
            raise ParameterError(self.name, f"got {type(value).__name__}; expected {self.allowed()}")
        if self.choices is not None and value not in self.choices:
            raise ParameterError(self.name, f"{value!r} is not allowed; expected {self.allowed()}")
        return value

    def _coerce_int(self, value: Any) -> int:
        """An integer parameter: ints (not bools) and strings of whole numbers, in [min, max]."""
        if isinstance(value, bool):
            raise ParameterError(self.name, f"got a boolean; expected {self.allowed()}")
        if isinstance(value, str):
            try:
                value = int(value.strip())
            except ValueError:
                raise ParameterError(
                    self.name, f"{value!r} is not an integer; expected {self.allowed()}") from None
        if not isinstance(value, int):
            raise ParameterError(self.name, f"got {type(value).__name__} {value!r}; "
                                 f"expected {self.allowed()}")
        if not (self.min <= value <= self.max):
            raise ParameterError(self.name, f"{value} is out of range; expected {self.allowed()}")
        return value


@lru_cache(maxsize=1)
def parameter_specs() -> dict[str, ParameterSpec]:
    """All parameter definitions from ``config/parameters.yaml``, by name."""
    with open(config_dir() / "parameters.yaml", encoding="utf-8") as f:
        data = yaml.safe_load(f)
    specs = {}
    for group, entries in data.items():
        for name, e in entries.items():
            choices = e.get("choices")
            if choices == "registry":                # the model's: the registered names
                from parachute_sim.physics import registry
                choices = registry.names()
            choices = tuple(choices) if choices is not None else None
            specs[name] = ParameterSpec(
                name=name, default=e["default"], unit=str(e.get("unit", "")),
                description=" ".join(str(e["description"]).split()), group=group,
                min=e.get("min"), max=e.get("max"), choices=choices,
                read_only=bool(e.get("read_only", False)))
    return specs


@lru_cache(maxsize=1)
def shipped_porosities() -> tuple[float, ...]:
    """Effective porosities with a shipped table (``config/coefficients/porosity_*.csv``)."""
    files = (config_dir() / "coefficients").glob("porosity_*.csv")
    return tuple(sorted(float(f.stem.split("_", 1)[1]) for f in files))


@dataclasses.dataclass(frozen=True)
class Parameters:
    """A validated parameter set of the model (SI units, radians). Build with :meth:`create`.

    ========================  =========  ======  ===================================================
    field                     report     unit    meaning
    ========================  =========  ======  ===================================================
    load_mass                 m_l        kg      mass of the load (W_l = m_l g)
    apparent_mass             m_c0       kg      apparent air mass at rho0 = 1.225 kg/m^3
    line_length               s          m       load point L to canopy centre C
    canopy_radius             R          m       inflated canopy radius, S = pi R^2
    inertia_radius_sq         i_c^2      m^2     canopy radius of inertia squared, about C
    porosity                  eta        1       effective porosity (selects the shipped table)
    atmosphere                                   'constant' or 'isa'
    air_density               rho        kg/m^3  density for 'constant'
    altitude                             m       initial load altitude above ground (sea level)
    gravity                   g          m/s^2
    gamma0                    gamma_0    rad     initial deflection
    omega0                               rad/s   initial angular velocity
    coefficients_file                            user coefficient table ('' = shipped)
    wind_speed                w        m/s     steady wind toward +y' at wind_reference_height
    wind_reference_height     h_ref    m       height of wind_speed (power_law profile)
    wind_profile                                'uniform' or 'power_law'
    wind_exponent                      1       exponent of the power_law profile
    wind_vertical             w_up     m/s     steady vertical wind, positive up
    turbulence                                  'none', 'light', 'moderate' or 'severe' (Dryden)
    turbulence_seed                    1       seed of the turbulence's white noise (integer)
    model                                      a registered model (physics.registry): 'planar', 'spatial', ...
    axial_inertia_radius_sq   i_a^2    m^2     canopy radius of inertia squared about its axis
                                               (spatial)
    azimuth0                           rad     direction of gamma0, counter-clockwise from east
                                               (spatial)
    omega0_vertical                    rad/s   initial angular velocity about the vertical (spatial)
    wind_direction            psi      deg     where the wind blows toward, clockwise from north
                                               (spatial; the planar dynamics ignore it)
    origin_latitude                    deg     WGS-84 latitude of the world origin's ground point
    origin_longitude                   deg     WGS-84 longitude of it (the flight ignores both)
    origin_height                      m       its height above the ellipsoid
    canopy                                     a parachute file ('' = the parameters as given)
    start                                      'steady' (open canopy) or 'release' (the drop)
    release_speed                      m/s     airspeed at release
    release_heading                    deg     heading at release, clockwise from north
    release_flight_path                deg     flight-path angle at release, positive climbing
    load_drag_area            C_D S    m^2     load and pack in free fall and deployment
    deploy_trigger                             'time', 'altitude' or 'manual'
    deploy_delay                       s       release to deploy ('time')
    deploy_altitude                    m       altitude of deploy ('altitude')
    deployment_time                    s       deploy to line stretch
    pilot_drag_area           C_D S    m^2     pilot chute in deployment, canopy at line stretch
    drogue                                     a drogue's parachute file ('' = none)
    main_trigger                               'time', 'altitude' or 'manual' (with a drogue)
    main_delay                         s       drogue's deploy to the main's ('time')
    main_altitude                      m       altitude of the main's deploy ('altitude')
    nominal_diameter          D0       m       the canopy's nominal diameter
    fill_constant             n        1       fill time t_f = n D0 / v_ls
    inflation_exponent        j        1       drag-area growth ((t - t_ls) / t_f)^j
    overinflation             C_k      1       peak drag area over the open one
    overinflation_time                 s       ramp back from the peak
    ========================  =========  ======  ===================================================
    """

    load_mass: float
    apparent_mass: float
    line_length: float
    canopy_radius: float
    inertia_radius_sq: float
    porosity: float
    atmosphere: str
    air_density: float
    altitude: float
    gravity: float
    gamma0: float
    omega0: float
    coefficients_file: str
    wind_speed: float
    wind_reference_height: float
    wind_profile: str
    wind_exponent: float
    wind_vertical: float
    turbulence: str
    turbulence_seed: int
    model: str
    axial_inertia_radius_sq: float
    azimuth0: float
    omega0_vertical: float
    wind_direction: float
    origin_latitude: float
    origin_longitude: float
    origin_height: float
    canopy: str
    start: str
    release_speed: float
    release_heading: float
    release_flight_path: float
    load_drag_area: float
    deploy_trigger: str
    deploy_delay: float
    deploy_altitude: float
    deployment_time: float
    pilot_drag_area: float
    drogue: str
    main_trigger: str
    main_delay: float
    main_altitude: float
    nominal_diameter: float
    fill_constant: float
    inflation_exponent: float
    overinflation: float
    overinflation_time: float

    @classmethod
    def create(cls, values: Mapping[str, Any] | None = None, **kwargs: Any) -> Parameters:
        """Defaults from ``config/parameters.yaml`` updated with ``values`` and ``kwargs``.

        Raises :class:`ParameterError` naming the first unknown or invalid parameter.
        """
        specs = parameter_specs()
        merged = {n: s.default for n, s in specs.items() if s.group == "physics"}
        changes = {**(values or {}), **kwargs}
        return cls._validated(_with_canopy(merged, changes.get("canopy")), changes)

    def replace(self, **changes: Any) -> Parameters:
        """A copy with ``changes`` applied and validated (this object is unchanged); a new
        ``canopy`` brings its file's values (beneath ``changes``)."""
        base = dataclasses.asdict(self)
        if changes.get("canopy", self.canopy) != self.canopy:
            base = _with_canopy(base, changes["canopy"])
        return self._validated(base, changes)

    @classmethod
    def _validated(cls, base: dict, changes: Mapping[str, Any]) -> Parameters:
        specs = parameter_specs()
        out = dict(base)
        for name, value in changes.items():
            spec = specs.get(name)
            if spec is None or spec.group != "physics":
                known = ", ".join(n for n, s in specs.items() if s.group == "physics")
                raise ParameterError(name, f"unknown parameter; known parameters: {known}")
            out[name] = spec.coerce(value)
        if not out["coefficients_file"]:
            shipped = shipped_porosities()
            if not any(abs(out["porosity"] - eta) < 1e-9 for eta in shipped):
                raise ParameterError("porosity", f"{out['porosity']:g} has no shipped coefficient "
                                     f"table; expected one of {', '.join(f'{e:g}' for e in shipped)}"
                                     " (or set coefficients_file to a table of your own)")
        if out["drogue"]:
            from parachute_sim.physics.canopy import CanopyFileError, canopy_of
            try:
                canopy_of(out["drogue"])
            except CanopyFileError as exc:
                raise ParameterError("drogue", str(exc)) from None
        if out["start"] == "release":
            from parachute_sim.physics import registry
            if not registry.kind(out["model"]).releases:
                takers = " or ".join(repr(k.name) for k in registry.kinds() if k.releases)
                raise ParameterError("start", f"'release' needs model {takers} (model "
                                     f"'{out['model']}' starts at steady descent: use start "
                                     "'steady')")
        return cls(**out)

    def as_dict(self) -> dict[str, Any]:
        """The parameters as a plain dictionary."""
        return dataclasses.asdict(self)

    @property
    def reference_area(self) -> float:
        """S = pi R^2 in m^2."""
        return math.pi * self.canopy_radius ** 2


def _with_canopy(base: dict, canopy) -> dict:
    """``base`` with the values of the parachute file ``canopy`` (a name or path; '' or None:
    ``base`` as it is); a file that cannot be used raises ParameterError for ``canopy``."""
    if not canopy:
        return base
    from parachute_sim.physics.canopy import CanopyFileError, canopy_of
    if not isinstance(canopy, str):
        raise ParameterError("canopy", f"got {type(canopy).__name__} {canopy!r}; expected a "
                             "parachute file's name or path")
    try:
        return {**base, **canopy_of(canopy).flight_values()}
    except CanopyFileError as exc:
        raise ParameterError("canopy", str(exc)) from None


def parse_assignments(items: list[str] | None) -> dict[str, str]:
    """Parse ``NAME=VALUE`` strings (command line ``-p``) into a dict; values stay strings."""
    out = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ParameterError(item, "expected NAME=VALUE")
        out[name] = value
    return out
