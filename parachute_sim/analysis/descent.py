"""The analysis of a run by its model's registry entry, and of a descent without swing.

:func:`summarize_run` summarises a run table by the registered model whose columns it has
(:func:`~parachute_sim.physics.registry.kind_of_columns`): a model without a swing angle by
:func:`summarize_descent` (drift, ground track, touchdown; no oscillations), one in space by
:func:`~parachute_sim.analysis.coning.summarize_spatial`, the planar one by
:func:`~parachute_sim.analysis.segments.summarize`. :func:`run_figures_of` gives the figures'
function of a model the same way.
"""

from __future__ import annotations

import math

import numpy as np

from parachute_sim.analysis import coning
from parachute_sim.analysis import drop as drop_analysis
from parachute_sim.analysis.segments import summarize
from parachute_sim.physics import registry
from parachute_sim.physics.inflation import OPEN

#: Standard gravity (m/s^2), the unit of a deceleration in g.
STANDARD_GRAVITY = 9.80665
#: What a summary of a model without swing says of the oscillations.
NO_SWING = "none: the model has no swing angle"


def touchdown_of(columns: dict, analysis: registry.AnalysisColumns, events) -> dict | None:
    """The load at the ``ground_contact`` event of ``events`` (t_s, then each position column in
    m as ``<name>_m`` and each velocity column in m/s as ``<name>_mps``), or None without one."""
    t = columns["t"]
    for e in events:
        if e.get("kind") == "ground_contact":
            k = min(int(np.searchsorted(t, e["t_s"] - 1e-9)), len(t) - 1)
            return {"t_s": float(t[k]),
                    **{f"{n}_m": float(columns[n][k]) for n in analysis.position},
                    **{f"{n}_mps": float(columns[n][k]) for n in analysis.velocity}}
    return None


def summarize_descent(table, names, events=(), params=None) -> dict:
    """The analysis of a run of a model without swing (its columns ``names``; keys carry their
    units): ``model``, ``duration_s``, ``samples``, ``oscillations`` (empty) and ``swing``
    (:data:`NO_SWING`); ``drift_velocity_mps`` (the load's mean horizontal speed over the run) and
    ``drift_<position>_mps`` per position column; ``ground_track``: each position column at the end
    (``<name>_end_m``), ``distance_m`` from the start and ``path_length_m``; ``descent_rate_mps``
    (the mean of -v_up over the run's last tenth); ``touchdown`` (:func:`touchdown_of`); ``events``.
    A drop from release: the drift and the descent rate of its open part, and ``phases``
    (:func:`~parachute_sim.analysis.drop.phases`) and ``opening``
    (:func:`~parachute_sim.analysis.drop.opening`, the density and start altitude of ``params``;
    without them the default density, and the altitude unknown)."""
    kind = registry.kind_of_columns(names)
    a = kind.analysis
    table = np.asarray(table, float)
    col = {n: table[:, i] for i, n in enumerate(names)}
    released = drop_analysis.has_phases(names) and bool(np.any(col["phase"] < OPEN))
    steady = {n: c[col["phase"] == OPEN] for n, c in col.items()} if released else col
    t = steady["t"]
    span = float(t[-1] - t[0]) if len(t) else 0.0
    position = [steady[n] for n in a.position]
    drift = [float((p[-1] - p[0]) / span) if span > 0 else math.nan for p in position]
    track = [col[n] for n in a.position]
    steps = np.sqrt(sum(np.diff(p) ** 2 for p in track))
    tail = t >= t[-1] - 0.1 * span
    out = {
        "model": kind.name,
        "duration_s": span,
        "samples": int(len(t)),
        "oscillations": [],
        "swing": NO_SWING,
        "drift_velocity_mps": float(math.hypot(*drift)),
        **{f"drift_{n}_mps": d for n, d in zip(a.position, drift, strict=True)},
        "descent_rate_mps": (float(-np.mean(steady["v_up"][tail])) if "v_up" in col and len(t)
                             else math.nan),
        "ground_track": {**{f"{n}_end_m": float(p[-1]) for n, p in zip(a.position, track,
                                                                         strict=True)},
                         "distance_m": float(math.hypot(*(p[-1] for p in track))),
                         "path_length_m": float(np.sum(steps))},
        "touchdown": touchdown_of(col, a, events),
        "events": list(events),
    }
    if released:                   # a CSV carries no parameters: the default density
        from parachute_sim.physics.parameters import Parameters
        known = params if params is not None else Parameters.create(model=kind.name)
        out["duration_s"] = float(col["t"][-1] - col["t"][0])
        out["phases"] = drop_analysis.phases(table, names, STANDARD_GRAVITY)
        out["opening"] = drop_analysis.opening(table, names, known.altitude if params is not None
                                               else math.nan, registry.model_of(known).density)
    return out


def start_parameters(events):
    """The physics parameters of a recording's ``start`` event (its values as text), or None when
    it has none or they cannot be read."""
    from parachute_sim.physics.errors import ParachuteSimError
    from parachute_sim.physics.parameters import Parameters, parameter_specs
    start = next((e for e in events if e.get("kind") == "start"), None)
    if start is None:
        return None
    specs = parameter_specs()
    try:
        return Parameters.create({n: specs[n].coerce(v) for n, v in start["values"].items()
                                  if n in specs and specs[n].group == "physics"})
    except (ParachuteSimError, ValueError):
        return None


def summarize_run(table, names, events=()) -> dict:
    """The summary of a run table with the columns ``names`` of a registered model (see the
    module docstring)."""
    kind = registry.kind_of_columns(names)
    if kind.analysis.swing is None:
        return summarize_descent(table, names, events, start_parameters(events))
    if kind.analysis.in_space:
        return coning.summarize_spatial(table, events)
    return summarize(table, names, events)


def run_figures_of(model: str):
    """The function writing the figures of one run of ``model`` (columns by name, a folder, a
    label -> paths): the ground track alone for a model without swing."""
    from parachute_sim.analysis import plots
    analysis = registry.kind(model).analysis
    if analysis.swing is None:
        return plots.descent_figures
    return plots.spatial_run_figures if analysis.in_space else plots.run_figures
