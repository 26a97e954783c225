"""One flight as a table: :func:`simulate` flies it through the flight engine, with the engine's
fixed-step RK4 ('rk4') or scipy's adaptive DOP853 ('adaptive'), and returns the model's output
columns at a regular output step (:class:`SimulationResult`).

The stepper itself is :mod:`parachute_sim.physics.stepper` (re-exported here: ``Simulator``,
``GammaLimitError``, ``model_of``, ``DEFAULT_STEP``). Bad options raise
:class:`~parachute_sim.physics.errors.InputError`; a failed adaptive integration is a RuntimeError.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from parachute_sim.physics import registry
from parachute_sim.physics.equations import OUTPUT_NAMES
from parachute_sim.physics.errors import InputError
from parachute_sim.physics.integrators import locate_contact, rk4, rk4_step  # noqa: F401 (re-exported)
from parachute_sim.physics.parameters import Parameters
from parachute_sim.physics.stepper import (  # noqa: F401 (re-exported)
    DEFAULT_ATOL,
    DEFAULT_RTOL,
    DEFAULT_STEP,
    GammaLimitError,
    Simulator,
    model_of,
)


@dataclass
class SimulationResult:
    """Output of :func:`simulate`: ``table`` (n, len(output_names)) with the columns of the model's
    ``output_names``; ``ground_contact`` its time (s) or None; ``method`` and its tolerances;
    ``drop_events`` the drop's transitions (:class:`~parachute_sim.physics.drop.DropEvent`)."""

    table: np.ndarray
    params: Parameters
    ground_contact: float | None
    method: str
    output_names: tuple = OUTPUT_NAMES
    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL
    drop_events: tuple = ()

    def column(self, name: str) -> np.ndarray:
        """One output column by name."""
        return self.table[:, self.output_names.index(name)]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.column(name)


#: The most output rows of one flight (10 million rows of 18 columns are 1.4 GB).
MAX_OUTPUT_ROWS = 10_000_000


def output_times(duration: float, output_dt: float) -> np.ndarray:
    """Output instants 0, dt, 2 dt, ... up to ``duration`` inclusive (within 1e-9 of a step);
    raises InputError beyond :data:`MAX_OUTPUT_ROWS`."""
    rows = math.floor(duration / output_dt + 1e-9) + 1
    if rows > MAX_OUTPUT_ROWS:
        raise InputError(f"duration {duration:g} s at output_dt {output_dt:g} s gives {rows:,} output "
                         f"rows; at most {MAX_OUTPUT_ROWS:,} (a longer output step or a shorter "
                         "duration)")
    return np.arange(rows) * output_dt


def simulate(params: Parameters, duration: float = 60.0, output_dt: float = 0.1,
             method: str = "adaptive", integration_step: float = DEFAULT_STEP,
             rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL, scenario=None) -> SimulationResult:
    """Fly one flight from the model's initial state for ``duration`` s.

    ``method`` 'adaptive' (scipy DOP853 with ``rtol``/``atol``, stopping exactly at each event time
    and, with turbulence, at each grid point of ``integration_step``) or 'rk4' (the engine's
    fixed-step RK4 at ``integration_step``; ``output_dt`` a multiple of it; each event at the first
    step boundary at or after its t). The flight ends early at ground contact, with a last row
    at the contact time. ``scenario``: its events are played through the engine's dispatcher
    (``params`` are used as given; :func:`~parachute_sim.physics.scenario.start_parameters`
    merges a scenario's start values).
    ``params.model`` names the model flown (:mod:`~parachute_sim.physics.registry`); a kick the model
    cannot take (:func:`~parachute_sim.physics.registry.kick_refusal`) is an InputError.
    """
    from parachute_sim.physics.engine import fly_adaptive, fly_rk4
    if not (duration > 0 and math.isfinite(duration)):
        raise InputError(f"duration must be a positive number of seconds, got {duration}")
    if not (output_dt > 0 and math.isfinite(output_dt)):
        raise InputError(f"output_dt must be a positive number of seconds, got {output_dt}")
    times = output_times(duration, output_dt)
    events = list(scenario.events) if scenario is not None else []
    model_kind = registry.kind(params.model)
    for event in events:
        refusal = (registry.kick_refusal(model_kind, event.values.get("azimuth", 0.0))
                   if event.kind == "kick" else None)
        if refusal is not None:
            raise InputError(f"the kick at t = {event.t:g} s: " + (
                f"a kick's azimuth {refusal.reason}" if refusal.of_azimuth else refusal.reason))
    model = model_kind.build(params)
    if method == "adaptive":
        table, contact, drop_events = fly_adaptive(params, model, times, integration_step, rtol,
                                                   atol, events)
    elif method == "rk4":
        per_output = output_dt / integration_step
        if abs(per_output - round(per_output)) > 1e-9 * per_output:
            raise InputError(f"output_dt ({output_dt}) must be a multiple of integration_step "
                             f"({integration_step}) for method 'rk4'")
        table, contact, drop_events = fly_rk4(params, model, len(times) - 1, int(round(per_output)),
                                              integration_step, events)
    else:
        raise InputError(f"method must be 'adaptive' or 'rk4', got {method!r}")
    return SimulationResult(table, params, contact, method, tuple(model.output_names), rtol, atol,
                            tuple(drop_events))
