"""Many cases at once: :func:`simulate_batch` integrates N parameter sets side by side.

Methods: 'abm6' (default; 6th-order Adams-Bashforth-Moulton at a fixed step, compiled per case
with numba when there is no turbulence), 'rk4' (each case flown as ``simulate(method='rk4')`` flies
it, its events through the flight engine's dispatcher, on the compiled kernel) and 'dopri5' (one
adaptive Dormand-Prince step for the batch). The derivatives are those of
:mod:`~parachute_sim.physics.equations` on arrays; a model without vectorised kernels (its
:class:`~parachute_sim.physics.registry.ModelKind` ``batch_kernels``) flies 'rk4' only. Results:
:class:`BatchResult`. Accuracy, contact and events: docs/physics.md, "The batch".
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from parachute_sim.physics import compiled, registry
from parachute_sim.physics.aerodynamics import CoefficientTable
from parachute_sim.physics.air import NO_TURBULENCE, AirState
from parachute_sim.physics.atmosphere import isa_density
from parachute_sim.physics.engine import table_engine
from parachute_sim.physics.equations import (
    X,
    canopy_height,
    canopy_kinematics,
    on_arrays,
    state_derivative,
)
from parachute_sim.physics.errors import InputError
from parachute_sim.physics.integrators import AB6, AM6, dopri_step, locate_contact, rk4
from parachute_sim.physics.model import ParachuteModel, load_coefficients
from parachute_sim.physics.parameters import RHO0, Parameters
from parachute_sim.physics.scenario import Scenario
from parachute_sim.physics.simulator import DEFAULT_STEP, SimulationResult, output_times
from parachute_sim.physics.wind import profile_shear

#: Default fixed step of the batch methods 'abm6' and 'rk4' in s (as the node's stepper).
DEFAULT_BATCH_STEP = DEFAULT_STEP
#: Default tolerances of the batch 'dopri5' method (gamma within ~1e-7 rad of the reference over 60 s).
DEFAULT_BATCH_RTOL = 1e-9
DEFAULT_BATCH_ATOL = 1e-9
METHODS = ("abm6", "rk4", "dopri5")

_kinematics = on_arrays(canopy_kinematics)
_derivative = on_arrays(state_derivative)


class _Cases:
    """Per-case constants of the equations as arrays (n,), for the active cases."""

    def __init__(self, params: list[Parameters], tables: list[CoefficientTable]):
        self.params = params
        self.tables = tables
        f = np.array
        self.m_l = f([p.load_mass for p in params], float)
        self.m_c0 = f([p.apparent_mass for p in params], float)      # at rho0
        self.s = f([p.line_length for p in params], float)
        self.S = f([p.reference_area for p in params], float)
        self.two_R = f([2.0 * p.canopy_radius for p in params], float)
        self.i2 = f([p.inertia_radius_sq for p in params], float)
        self.g = f([p.gravity for p in params], float)
        self.alt0 = f([p.altitude for p in params], float)
        self.rho = f([p.air_density for p in params], float)
        self.isa = f([p.atmosphere == "isa" for p in params], bool)
        self.index = np.arange(len(params))
        #: Each case's air (its steady wind, gusts and turbulence), as the Simulator's.
        self.air = [AirState(p, 1.0, p.altitude, p.line_length) for p in params]
        self._counter = [0]
        self._derive()

    @property
    def evaluations(self) -> int:
        """Derivative evaluations of this batch (shared by its subsets)."""
        return self._counter[0]

    _PER_CASE = ("m_l", "m_c0", "s", "S", "two_R", "i2", "g", "alt0", "rho", "isa", "index")

    def set_sample_step(self, dt: float) -> None:
        """The turbulence grid of every case: the integration step ``dt`` (s)."""
        self.air = [AirState(p, dt, p.altitude, p.line_length) for p in self.params]
        self._derive()

    def _derive(self):
        # values shared by every case enter the arithmetic as floats (fewer array operations)
        def compact(a):
            return float(a[0]) if len(a) and np.all(a == a[0]) else a
        self.k = {n: compact(getattr(self, n)) for n in ("m_l", "s", "S", "two_R", "i2", "g")}
        self.isa_idx = np.flatnonzero(self.isa)
        self.any_isa = len(self.isa_idx) > 0
        self.m_c = compact(self.m_c0 * self.rho / RHO0)     # constant-density cases
        self.rho_k = compact(self.rho)
        steady = np.array([a.steady for a in self.air], float).reshape(-1, 5)
        #: 'still': no wind at all; 'uniform': a steady uniform wind; 'general': per-case scalar air.
        self.wind_kind = ("general" if any(not a.still for a in self.air) or np.any(steady[:, 3] != 0.0)
                          else "uniform" if np.any(steady[:, [0, 4]] != 0.0) else "still")
        self.w_y_k, self.w_up_k = compact(steady[:, 0]), compact(steady[:, 4])
        self.intervals = [None] * len(self.air)
        groups: dict[int, list[int]] = {}
        for k, tab in enumerate(self.tables):
            groups.setdefault(id(tab), []).append(k)
        # each distinct table with its cases: a slice when they are contiguous (simulate_batch
        # orders the cases by table), an index array otherwise
        self.groups = []
        for ks in groups.values():
            ks = np.array(ks)
            contiguous = ks[-1] - ks[0] == len(ks) - 1
            self.groups.append((self.tables[ks[0]], slice(ks[0], ks[-1] + 1) if contiguous else ks))

    def subset(self, keep: np.ndarray) -> _Cases:
        """The cases at positions ``keep`` (integer array) of this set."""
        new = object.__new__(_Cases)
        new.params = [self.params[k] for k in keep]
        new.tables = [self.tables[k] for k in keep]
        for name in self._PER_CASE:
            setattr(new, name, getattr(self, name)[keep])
        new._counter = self._counter
        new.air = [self.air[k] for k in keep]
        new._derive()
        return new

    def __len__(self):
        return len(self.index)

    def coefficients(self, alpha_c: np.ndarray):
        """(C_D, C_L, C_M_C) of every case at its alpha_c (rad), each table on its cases."""
        if len(self.groups) == 1:
            return self.groups[0][0].evaluate(alpha_c)
        C_D, C_L, C_M_C = np.empty_like(alpha_c), np.empty_like(alpha_c), np.empty_like(alpha_c)
        for table, idx in self.groups:
            C_D[idx], C_L[idx], C_M_C[idx] = table.evaluate(alpha_c[idx])
        return C_D, C_L, C_M_C

    def rhs(self, Y, args=None, t: float = 0.0) -> np.ndarray:
        """Derivative (6, n) of the states Y (6, n), or a 6-tuple of rows (n,) (rows as
        :data:`~parachute_sim.physics.model.STATE_NAMES`): :meth:`ParachuteModel.rhs` on arrays."""
        self._counter[0] += 1
        k = self.k
        v_x, v_y, omega, gamma, x, _ = Y
        s = k["s"]
        v_cy, v_c, alpha_c, sin_g, cos_g = _kinematics(v_x, v_y, omega, gamma, s)
        C_D, C_L, C_M_C = self.coefficients(alpha_c)
        if self.any_isa:
            rho = self.rho.copy()
            rho[self.isa_idx] = isa_density(self.alt0[self.isa_idx] - x[self.isa_idx])
            m_c = self.m_c0 * rho / RHO0
        else:
            rho, m_c = self.rho_k, self.m_c
        if self.wind_kind == "still":
            return np.array(_derivative(v_x, v_y, omega, sin_g, cos_g, v_cy, v_c, C_D, C_L, C_M_C,
                                        rho, k["m_l"], m_c, s, k["S"], k["two_R"], k["i2"], k["g"]))
        w_y, w_up, dw_y, dw_up, shear = self.air_velocity(Y, cos_g, t)
        return np.array(_derivative(v_x, v_y, omega, sin_g, cos_g, v_cy, v_c, C_D, C_L, C_M_C, rho,
                                    k["m_l"], m_c, s, k["S"], k["two_R"], k["i2"], k["g"],
                                    w_y, w_up, dw_y, dw_up, shear))

    def prepare_step(self, t: float, h, Y) -> None:
        """Generate each case's turbulence samples for the step from ``t`` over ``h`` s, from its
        state in ``Y`` (6, n), as the Simulator does (:meth:`AirState.prepare_step`)."""
        if self.wind_kind != "general":
            return
        hs = np.broadcast_to(h, (len(self.air),))
        self.intervals = [a.prepare_step(t, float(hs[i]), tuple(float(v) for v in Y[:, i]))
                          for i, a in enumerate(self.air)]

    def winds(self, t: float, Y) -> np.ndarray:
        """(w_y, w_up) of every case at time ``t`` (s) for the states ``Y`` (6, n): (n, 2), m/s."""
        if self.wind_kind == "still":
            return np.zeros((len(self.air), 2))
        w_y, w_up = self.air_velocity(Y, np.cos(Y[3]), t)[:2]
        return np.column_stack(np.broadcast_arrays(w_y, w_up))

    def air_velocity(self, Y, cos_g, t):
        """(w_y, w_up, dw_y/dt, dw_up/dt, dw_y/dh) of every case at time ``t`` (s): arrays (n,) or
        floats (m/s, m/s^2, 1/s; dw_y/dh the steady profile's gradient, :func:`profile_shear`)."""
        if self.wind_kind == "uniform":
            return self.w_y_k, self.w_up_k, 0.0, 0.0, 0.0
        h = np.broadcast_to(canopy_height(self.alt0, Y[X], self.k["s"], cos_g), (len(self.air),))
        out = np.array([(*a.at(t, float(h[i]), self.intervals[i] or NO_TURBULENCE),
                         profile_shear(float(h[i]), *a.steady))
                        for i, a in enumerate(self.air)]).reshape(-1, 5)
        return out[:, 0], out[:, 1], out[:, 2], out[:, 3], out[:, 4]


def _rk4_step(cases: _Cases, Y: np.ndarray, h, t: float = 0.0) -> np.ndarray:
    """One RK4 step of size h (float, or array (n,) per case) from time ``t`` (s) for states Y (6, n)."""
    return np.array(rk4(cases.rhs)(Y, h, None, t))


@dataclass
class BatchResult:
    """N runs integrated together; ``results()`` gives one :class:`SimulationResult` per case.

    ``t`` (n_t,) output instants in s; ``states`` (N, n_t, 6; 13 for the spatial model) integrated
    states at ``t`` (NaN after ground contact); ``ground_contact`` (N,) contact time in s (NaN:
    none); ``contact_states`` (N, 6 or 13) state at contact (NaN: none).
    """

    params: list[Parameters]
    t: np.ndarray
    states: np.ndarray
    ground_contact: np.ndarray
    contact_states: np.ndarray
    method: str
    tables: list[CoefficientTable]
    steps: int = 0
    evaluations: int = 0
    #: (N, n_t, 2) the air velocity (w_y, w_up) in m/s at each output instant; (N, 2) at contact.
    winds: np.ndarray | None = None
    contact_winds: np.ndarray | None = None
    _results: list | None = field(default=None, repr=False)

    def __len__(self):
        return len(self.params)

    def result(self, i: int) -> SimulationResult:
        """Case ``i`` as :func:`~parachute_sim.physics.simulator.simulate` returns it (rows up to contact,
        then a row at the contact time)."""
        return self.results()[i]

    def __getitem__(self, i: int) -> SimulationResult:
        return self.result(i)

    def __iter__(self):
        return iter(self.results())

    def results(self) -> list[SimulationResult]:
        """One :class:`SimulationResult` per case (cached)."""
        if self._results is None:
            out = []
            for i, p in enumerate(self.params):
                model = ParachuteModel(p, self.tables[i])
                contact = self.ground_contact[i]
                winds = self.winds[i] if self.winds is not None else np.zeros((len(self.t), 2))
                if math.isnan(contact):
                    times, states, gc = self.t, self.states[i], None
                else:
                    keep = self.t < contact
                    times = np.append(self.t[keep], contact)
                    states = np.vstack([self.states[i][keep], self.contact_states[i]])
                    contact_w = self.contact_winds[i] if self.contact_winds is not None else (0.0, 0.0)
                    winds = np.vstack([winds[keep], contact_w])
                    gc = float(contact)
                out.append(SimulationResult(model.outputs(times, states, winds), p, gc,
                                            f"batch-{self.method}"))
            self._results = out
        return self._results

    def array(self) -> np.ndarray:
        """All outputs as one array (N, n_rows, the model's columns), NaN-padded after each case's
        last row."""
        res = self.results()
        n = max(len(r.table) for r in res)
        out = np.full((len(res), n, len(res[0].output_names)), np.nan)
        for i, r in enumerate(res):
            out[i, :len(r.table)] = r.table
        return out

    def column(self, name: str) -> np.ndarray:
        """One output quantity of every case at ``t``: (N, n_t), NaN after ground contact."""
        res = self.results()
        k = res[0].output_names.index(name)
        out = np.full((len(res), len(self.t)), np.nan)
        for i, r in enumerate(res):
            n = min(len(r.table), len(self.t))
            if r.ground_contact is not None:
                n = int(np.sum(self.t < r.ground_contact))
            out[i, :n] = r.table[:n, k]
        return out


def simulate_batch(params_list, duration: float = 60.0, output_dt: float = 0.1,
                   method: str = "abm6", integration_step: float = DEFAULT_BATCH_STEP,
                   rtol: float = DEFAULT_BATCH_RTOL, atol: float = DEFAULT_BATCH_ATOL,
                   tables=None, progress=None, scenarios=None) -> BatchResult:
    """Integrate every case of ``params_list`` from the report's initial state for ``duration`` s.

    ``params_list``: sequence of :class:`Parameters` (N >= 1). ``duration`` (s); ``output_dt`` (s):
    output step, the instants being those of :func:`~parachute_sim.physics.simulator.simulate`.
    ``method``: 'abm6' or 'rk4' (fixed step, each output interval split into equal steps no longer
    than ``integration_step`` s) or 'dopri5' (shared adaptive step with ``rtol``/``atol``).
    ``tables``: optional sequence of N :class:`CoefficientTable` (or None entries) overriding each
    case's table (e.g. a modified table built in memory); by default each case's table is its
    ``coefficients_file`` or the shipped table for its porosity. ``progress``: optional callable,
    called with the fraction of the duration done (0 to 1) after each output instant (the compiled
    'abm6': for each output instant, after each of :data:`PROGRESS_PIECES` pieces of the run; 'rk4'
    flown case by case: the fraction of the cases done, after each case). ``scenarios``: None, one
    :class:`~parachute_sim.physics.scenario.Scenario` for all cases, or a sequence of N (Scenario
    or None); events need method 'rk4' and, as in ``simulate``, an ``output_dt`` that is a multiple
    of ``integration_step``. Raises :class:`~parachute_sim.physics.errors.InputError` on bad input.
    """
    params_list = list(params_list)
    events = _check_options(params_list, duration, output_dt, method, integration_step, tables,
                            scenarios)
    resolved = _resolve_tables(params_list, tables)
    times = output_times(duration, output_dt)
    fly_each = not registry.kind(params_list[0].model).batch_kernels   # each case by the engine
    if method == "rk4" and (any(events) or _compiled_enabled() or fly_each):
        return _fly_batch(params_list, resolved, events, times, integration_step, progress)
    if (method == "abm6" and _compiled_enabled()
            and all(p.turbulence == "none" for p in params_list)):
        return _on_the_ground_at_start(
            _abm6_compiled(params_list, resolved, times, integration_step, progress))
    return _on_the_ground_at_start(
        _vectorised(params_list, resolved, times, method, integration_step, rtol, atol, progress))


def _on_the_ground_at_start(result: BatchResult) -> BatchResult:
    """``result`` with each case that starts at or below the ground (``altitude`` 0) landed at
    t = 0 in its initial state, as the flight engine lands it (the vectorised kernels look for a
    crossing of the ground only)."""
    for i in [i for i, p in enumerate(result.params) if p.altitude <= 0.0]:
        result.ground_contact[i] = 0.0
        result.contact_states[i] = result.states[i, 0]
        result.states[i, 1:] = np.nan
        if result.winds is not None:
            result.contact_winds[i] = result.winds[i, 0]
            result.winds[i, 1:] = 0.0
    return result


def _check_options(params_list, duration, output_dt, method, integration_step, tables,
                   scenarios) -> list[list]:
    """Refuse bad options of :func:`simulate_batch` (InputError); the events of each case."""
    if not params_list:
        raise InputError("simulate_batch needs at least one parameter set")
    if not all(isinstance(p, Parameters) for p in params_list):
        raise InputError("simulate_batch expects a list of Parameters")
    if not (duration > 0 and math.isfinite(duration)):
        raise InputError(f"duration must be a positive number of seconds, got {duration}")
    if not (output_dt > 0 and math.isfinite(output_dt)):
        raise InputError(f"output_dt must be a positive number of seconds, got {output_dt}")
    if method not in METHODS:
        raise InputError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if not (integration_step > 0 and math.isfinite(integration_step)):
        raise InputError(f"integration_step must be a positive number of seconds, "
                         f"got {integration_step}")
    if tables is not None and len(tables) != len(params_list):
        raise InputError(f"tables must have one entry per case ({len(params_list)}), "
                         f"got {len(tables)}")
    scenarios = _scenario_per_case(scenarios, len(params_list))
    events = [list(sc.events) if sc is not None else [] for sc in scenarios]
    kinds = {p.model for p in params_list}
    if len(kinds) > 1:
        raise InputError("a batch flies one model: its cases have model " + " and ".join(sorted(kinds)))
    model_kind = registry.kind(params_list[0].model)
    if not model_kind.batch_kernels and method != "rk4":
        raise InputError(f"model '{model_kind.name}' in a batch needs method 'rk4', not {method!r}")
    if any(events):
        _check_events(events, method, output_dt, integration_step, tables)
    return events


def _check_events(events, method, output_dt, integration_step, tables) -> None:
    if method != "rk4":
        raise InputError(f"scenario events in a batch need method 'rk4' (applied at the first "
                         f"step boundary at or after their t, as simulate does), not {method!r}")
    per_output = output_dt / integration_step
    if abs(per_output - round(per_output)) > 1e-9 * per_output:
        raise InputError(f"output_dt ({output_dt}) must be a multiple of integration_step "
                         f"({integration_step}) for scenario events")
    if tables is not None and any(tables[i] is not None and any(e.kind == "set" for e in ev)
                                  for i, ev in enumerate(events)):
        raise InputError("a 'set' event takes the coefficient table of the new parameters: "
                         "not with a table override (tables=)")


def _resolve_tables(params_list, tables) -> list:
    """Each case's coefficient table: its override, or its file's or porosity's (loaded once)."""
    cache: dict = {}
    resolved = []
    for i, p in enumerate(params_list):
        if tables is not None and tables[i] is not None:
            resolved.append(tables[i])
            continue
        key = ("file", p.coefficients_file) if p.coefficients_file else ("eta", round(p.porosity, 9))
        if key not in cache:
            cache[key] = load_coefficients(p)
        resolved.append(cache[key])
    return resolved


def _vectorised(params_list, resolved, times, method, integration_step, rtol, atol,
                progress) -> BatchResult:
    """The vectorised methods in numpy: every case a column of one state array."""
    n_cases, n_t = len(params_list), len(times)
    states = np.full((n_cases, n_t, 6), np.nan)
    contact_t = np.full(n_cases, np.nan)
    contact_y = np.full((n_cases, 6), np.nan)
    Y = np.array([ParachuteModel(p, tab).initial_state()
                  for p, tab in zip(params_list, resolved)]).T.copy()          # (6, N)
    states[:, 0, :] = Y.T
    winds = np.zeros((n_cases, n_t, 2))
    # integrate the cases ordered by coefficient table, so that each table evaluates a slice
    first_of = {}
    order = sorted(range(n_cases), key=lambda k: first_of.setdefault(id(resolved[k]), k))
    order = np.array(order)
    Y = Y[:, order]
    cases = _Cases([params_list[k] for k in order], [resolved[k] for k in order])
    cases.index = order
    cases.set_sample_step(integration_step)
    if method == "dopri5" and any(a.turbulence is not None for a in cases.air):
        raise InputError("turbulence in a batch needs a fixed-step method: 'rk4' or 'abm6' "
                         "(not 'dopri5')")
    stepper = {"rk4": _RK4, "abm6": _ABM6, "dopri5": _Dopri5}[method](
        cases, Y, integration_step, rtol, atol, contact_t, contact_y)
    for k in range(1, n_t):
        stepper.advance(float(times[k]))
        if len(stepper.cases) == 0:
            break
        states[stepper.cases.index, k, :] = stepper.Y.T
        winds[stepper.cases.index, k, :] = stepper.cases.winds(float(times[k]), stepper.Y)
        if progress is not None:
            progress(k / (n_t - 1))
    winds[order, 0, :] = cases.winds(0.0, Y)
    return BatchResult(params_list, times, states, contact_t, contact_y, method, resolved,
                       stepper.steps, stepper.evaluations, winds=winds, contact_winds=stepper.contact_w)


def _scenario_per_case(scenarios, n: int) -> list:
    """``scenarios`` (None, one Scenario, or a sequence of n Scenario-or-None) as a list of n."""
    if scenarios is None or isinstance(scenarios, Scenario):
        return [scenarios] * n
    if isinstance(scenarios, (str, bytes)) or not hasattr(scenarios, "__len__"):
        raise InputError(f"scenarios must be a Scenario or a list of one per case, got "
                         f"{type(scenarios).__name__}")
    if len(scenarios) != n:
        raise InputError(f"scenarios must have one entry per case ({n}), got {len(scenarios)}")
    if not all(sc is None or isinstance(sc, Scenario) for sc in scenarios):
        raise InputError("scenarios must be Scenario objects (or None)")
    return list(scenarios)


def _compiled_enabled() -> bool:
    """True when the cases run on the compiled kernel (numba installed, PARACHUTE_SIM_COMPILED not 0,
    as :attr:`ParachuteModel.compiled`)."""
    return compiled.available() and os.environ.get("PARACHUTE_SIM_COMPILED", "1") != "0"


#: Threads flying the cases on the compiled kernel (it releases the GIL): one per core.
FLY_WORKERS = max(1, min(2, os.cpu_count() or 1))


def _fly_batch(params_list, resolved, events, times, h_max, progress) -> BatchResult:
    """'rk4': every case flown as :func:`~parachute_sim.physics.simulator.simulate` flies it with
    method='rk4' (:func:`_fly_case`), on the compiled kernel when there is one, the cases shared
    among :data:`FLY_WORKERS` threads. ``steps`` and ``evaluations`` of the result are those of
    the longest case (as the shared count of the vectorised methods). The cases' model is that of
    the first (a batch flies one model); its rows end with the air velocity's components."""
    n_cases, n_t = len(params_list), len(times)
    model_class = registry.kind(params_list[0].model).model
    names, n_state, n_air = (model_class.output_names, len(model_class.state_names),
                             model_class.air_components)
    rows = np.full((n_cases, n_t, len(names)), np.nan)
    states = np.full((n_cases, n_t, n_state), np.nan)
    contact_rows = [None] * n_cases
    contact_y = np.full((n_cases, n_state), np.nan)
    steps = np.zeros(n_cases, int)

    def fly(i):
        # the case's table as resolved above (its override, or the shared loaded table)
        engine = table_engine(params_list[i], model_class(params_list[i], resolved[i]), h_max, ())
        steps[i], contact_rows[i] = _fly_case(engine, times, list(events[i]), h_max, rows[i],
                                              states[i])
        if contact_rows[i] is not None:
            contact_y[i] = engine.state

    done = 0
    if FLY_WORKERS > 1 and n_cases > 1 and _compiled_enabled():
        with ThreadPoolExecutor(FLY_WORKERS) as pool:
            for _ in pool.map(fly, range(n_cases)):
                done += 1
                if progress is not None:
                    progress(done / n_cases)
    else:
        for i in range(n_cases):
            fly(i)
            if progress is not None:
                progress((i + 1) / n_cases)
    results = []
    contact_t = np.full(n_cases, np.nan)
    contact_w = np.zeros((n_cases, n_air))
    for i, p in enumerate(params_list):
        table = rows[i][~np.isnan(rows[i][:, 0])]
        gc = None
        if contact_rows[i] is not None:
            gc = contact_t[i] = float(contact_rows[i][0])
            table = np.vstack([table[table[:, 0] < gc], contact_rows[i]])
            contact_w[i] = contact_rows[i][-n_air:]
        results.append(SimulationResult(table, p, gc, "batch-rk4", names))
    return BatchResult(params_list, times, states, contact_t, contact_y, "rk4", resolved,
                       int(steps.max()), 4 * int(steps.max()), winds=rows[:, :, -n_air:].copy(),
                       contact_winds=contact_w, _results=results)


#: Output intervals per call of the compiled 'abm6' when progress is reported (a call per
#: 1/PROGRESS_PIECES of the run).
PROGRESS_PIECES = 100


def _abm6_compiled(params_list, resolved, times, h_max, progress) -> BatchResult:
    """'abm6' on the compiled kernel (:meth:`~parachute_sim.physics.compiled.CompiledBatch.abm6`):
    every case as :class:`_ABM6` integrates it, per case on the compiled derivative, the cases
    shared among the cores; a case stops before its step that reaches the ground, and the contact
    is located here as :class:`_Stepper` does (:func:`_locate_contact` on the case's RK4 step).
    ``steps`` and ``evaluations`` of the result are those of the longest case (without the
    contact searches)."""
    n_cases, n_t = len(params_list), len(times)
    models = [ParachuteModel(p, tab) for p, tab in zip(params_list, resolved)]
    Y0 = np.array([m.initial_state() for m in models], float)
    states = np.empty((n_cases, n_t, 6))          # every row written by the kernel
    winds = np.empty((n_cases, n_t, 2))
    kernel = compiled.CompiledBatch(models, Y0)
    pieces = 1 if progress is None else min(n_t - 1, PROGRESS_PIECES)
    bounds = np.linspace(1, n_t, pieces + 1).round().astype(int)
    for k_from, k_to in zip(bounds[:-1], bounds[1:]):
        kernel.abm6(times, int(k_from), int(k_to), h_max, states, winds)
        if progress is not None:
            for k in range(k_from, k_to):
                progress(k / (n_t - 1))
    contact_t = np.full(n_cases, np.nan)
    contact_y = np.full((n_cases, 6), np.nan)
    contact_w = np.zeros((n_cases, 2))
    for i in np.flatnonzero(kernel.active == 0):
        case = _Cases([params_list[i]], [resolved[i]])
        case.set_sample_step(h_max)
        t0 = float(kernel.stop_t[i])
        t_c, Y_c = _locate_contact(case, kernel.Y[i][:, None], float(kernel.stop_h[i]), t0)
        contact_t[i] = t0 + t_c[0]
        contact_y[i] = Y_c[:, 0]
        contact_w[i] = case.winds(t0 + t_c[0], Y_c)[0]
    steps, evaluations = kernel.counts.max(axis=0)
    return BatchResult(params_list, times, states, contact_t, contact_y, "abm6", resolved,
                       int(steps), int(evaluations), winds=winds, contact_winds=contact_w)


def _fly_case(engine, times: np.ndarray, events: list, h_max: float, rows: np.ndarray,
              states: np.ndarray):
    """Fly ``sim`` as :func:`~parachute_sim.physics.simulator.simulate` does with method='rk4':
    one step of ``h_max`` s at a time, the due ``events`` (popped) applied before a step by
    :func:`~parachute_sim.physics.simulator.apply_event` (at the first step boundary at or after
    their t) and a row once the time is within 1e-9 s of an output instant.
    The compiled kernel (:meth:`~parachute_sim.physics.compiled.CompiledModel.fly`) takes the
    steps between events and away from the ground; the Simulator itself applies the events and
    takes the step (or interval) that reaches the ground. Writes the output rows (n_t, the model's
    columns) and states (n_t, its state's length) up to contact; returns (the RK4 steps taken,
    the row at ground contact or None)."""
    n_t, sim = len(times), engine._sim
    rows[0], states[0] = sim.model.output_row(0.0, sim.state), sim.state
    if sim.ground_contact is not None:                 # it starts on the ground
        return 0, rows[0].copy()
    # simulate(method='rk4') takes one integration step at a time (as the node at its default
    # publish rate), so every interval is flown in step mode
    k, step_mode, taken = 1, True, 0
    while k < n_t:
        fly, status = getattr(sim.model.compiled, "fly", None), None   # the planar kernel's
        if fly is not None:
            t, state, k, step_mode, status, n = fly(
                sim.t, sim.state, times, k, h_max, step_mode, events[0].t if events else math.inf,
                sim.air, rows, states)
            sim.take(t, state)
            taken += n
            if status == compiled.FLY_DONE:
                break
        target = float(times[k])
        if step_mode:
            if sim.t < target - 1e-9:
                while events and events[0].t <= sim.t + 1e-9:
                    engine.apply_at_step(events.pop(0))
                if sim.ground_contact is not None:     # an event moved the ground to the load
                    return taken, np.array(sim.model.output_row(sim.t, sim.state))
                if status == compiled.FLY_EVENT:
                    continue                     # the kernel takes the step
                taken += sim.step()
                if sim.ground_contact is None and sim.t < target - 1e-9:
                    continue
        else:
            taken += sim.step(target - sim.t)
        if sim.ground_contact is not None:
            return taken, np.array(sim.model.output_row(sim.t, sim.state))
        rows[k], states[k] = sim.model.output_row(sim.t, sim.state), sim.state
        k, step_mode = k + 1, True
    return taken, None


class _Stepper:
    """Advances the active cases from output instant to output instant; a case whose load reaches
    the ground within a step gets its contact instant and state located, and leaves the batch."""

    def __init__(self, cases, Y, integration_step, rtol, atol, contact_t, contact_y):
        self.cases, self.Y, self.t = cases, Y, 0.0
        self.h_max, self.rtol, self.atol = integration_step, rtol, atol
        self.contact_t, self.contact_y = contact_t, contact_y
        self.contact_w = np.zeros((len(contact_t), 2))
        self.steps = 0

    @property
    def evaluations(self) -> int:
        """Number of derivative evaluations of the batch so far."""
        return self.cases.evaluations

    def advance(self, target: float) -> None:
        """Fixed step: the interval to ``target`` in equal steps no longer than ``h_max``."""
        interval = target - self.t
        n = max(1, math.ceil(interval / self.h_max - 1e-9))
        h = interval / n
        for _ in range(n):
            self.cases.prepare_step(self.t, h, self.Y)
            Y_new = self.step(h)
            self.steps += 1
            self._accept(Y_new, h)
            if len(self.cases) == 0:
                break
        self.t = target

    def _accept(self, Y_new, h) -> None:
        """Take the step to ``Y_new`` (from ``self.Y`` at ``self.t``), handling ground contact."""
        cases, Y = self.cases, self.Y
        alt_old = cases.alt0 - Y[X]
        alt_new = cases.alt0 - Y_new[X]
        hit = (alt_new <= 0.0) & (alt_old > 0.0)
        if hit.any():
            idx = np.flatnonzero(hit)
            t_c, Y_c = _locate_contact(cases.subset(idx), Y[:, idx], h, self.t)
            self.contact_t[cases.index[idx]] = self.t + t_c
            self.contact_y[cases.index[idx]] = Y_c.T
            hit_cases = cases.subset(idx)
            for i, k in enumerate(cases.index[idx]):
                self.contact_w[k] = hit_cases.subset(np.array([i])).winds(self.t + t_c[i],
                                                                           Y_c[:, i:i + 1])[0]
            keep = np.flatnonzero(~hit)
            self.cases = cases.subset(keep)
            Y_new = Y_new[:, keep]
            self.drop(keep)
        self.Y = Y_new
        self.t += h

    def step(self, h):                       # pragma: no cover - abstract
        raise NotImplementedError

    def drop(self, keep) -> None:
        """Forget the cases not in ``keep`` (positions) in any per-case memory of the method."""


def _locate_contact(cases: _Cases, Y0: np.ndarray, h: float, t0: float = 0.0):
    """Contact within a step of length h from Y0 (6, n): (time after the step start (n,), state
    (6, n)), each case by :func:`~parachute_sim.physics.integrators.locate_contact` on the length of
    its RK4 step from Y0 (contact happens once a run, so a search per case costs little)."""
    n = Y0.shape[1]
    root, Y_c = np.empty(n), np.empty_like(Y0)
    for i in range(n):
        case, y0 = cases.subset(np.array([i])), Y0[:, i:i + 1]
        alt0 = float(case.alt0[0])

        def height(dt):
            return alt0 - float(_rk4_step(case, y0, dt, t0)[X, 0])
        root[i] = locate_contact(height, h, alt0 - float(y0[X, 0]))
        Y_c[:, i:i + 1] = _rk4_step(case, y0, root[i], t0)
    return root, Y_c


class _RK4(_Stepper):
    """Classic 4th-order Runge-Kutta, 4 derivative evaluations per step."""

    def step(self, h):
        return _rk4_step(self.cases, self.Y, h, self.t)


class _ABM6(_Stepper):
    """6th-order Adams-Bashforth-Moulton predictor-corrector (PECE): 2 derivative evaluations per
    step. The first 5 steps are taken by RK4 with 4 sub-steps each; the method keeps the last 6
    derivatives of every case (the step length is the same in every output interval)."""

    def __init__(self, *args):
        super().__init__(*args)
        self.F: list[np.ndarray] = []           # f_n, f_n-1, ... (newest first)
        self.h_hist: float | None = None

    def step(self, h):
        cases, Y = self.cases, self.Y
        if self.h_hist is not None and abs(h - self.h_hist) > 1e-12 * h:
            self.F = []                          # step changed: start again
        self.h_hist = h
        if not self.F:
            self.F = [cases.rhs(Y, None, self.t)]
        if len(self.F) < 6:                      # start-up
            Y_new = Y
            for i in range(4):
                Y_new = _rk4_step(cases, Y_new, 0.25 * h, self.t + i * 0.25 * h)
        else:
            F = self.F
            Y_p = Y + h * (AB6[0] * F[0] + AB6[1] * F[1] + AB6[2] * F[2] + AB6[3] * F[3]
                           + AB6[4] * F[4] + AB6[5] * F[5])
            f_p = cases.rhs(Y_p, None, self.t + h)
            Y_new = Y + h * (AM6[0] * f_p + AM6[1] * F[0] + AM6[2] * F[1] + AM6[3] * F[2]
                             + AM6[4] * F[3] + AM6[5] * F[4])
        return Y_new

    def _accept(self, Y_new, h) -> None:
        super()._accept(Y_new, h)
        if len(self.cases):
            self.F.insert(0, self.cases.rhs(self.Y, None, self.t))
            del self.F[6:]

    def drop(self, keep) -> None:
        self.F = [f[:, keep] for f in self.F]


class _Dopri5(_Stepper):
    """Dormand-Prince 5(4) with one adaptive step for the batch (error norm: the largest over the
    active cases of scipy's RMS norm); the last step of each output interval ends on the instant."""

    def __init__(self, *args):
        super().__init__(*args)
        self.h = None
        self.f = None

    def advance(self, target: float) -> None:
        if self.h is None:
            self.h = min(0.01, target - self.t)
        while self.t < target - 1e-12 and len(self.cases):
            if self.f is None:
                self.f = self.cases.rhs(self.Y, None, self.t)
            h = min(self.h, target - self.t)
            last = h >= target - self.t - 1e-12
            Y_new, f_new, err = dopri_step(self.cases.rhs, self.Y, h, self.f, self.t)
            scale = self.atol + self.rtol * np.maximum(np.abs(self.Y), np.abs(Y_new))
            norm = float(np.max(np.sqrt(np.mean((err / scale) ** 2, axis=0))))
            if norm > 1.0:
                self.h = h * max(0.2, 0.9 * norm ** -0.2)
                continue
            self.steps += 1
            self._f_new = f_new
            self._accept(Y_new, h)
            if last:
                self.t = target
            factor = 10.0 if norm == 0.0 else min(10.0, 0.9 * norm ** -0.2)
            if not last:
                self.h = h * factor
            elif factor < 1.0:                  # a step clipped to the output instant
                self.h = min(self.h, h * factor)
        self.t = target

    def _accept(self, Y_new, h) -> None:
        self.f = self._f_new
        super()._accept(Y_new, h)

    def drop(self, keep) -> None:
        self.f = self.f[:, keep]
