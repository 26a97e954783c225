"""What a drop's output rows say (``start: release``): per phase its span, the altitude lost, the
peak deceleration and line tension (:func:`phases`), and the opening figures (:func:`opening`:
the opening force, its shock factor, the altitude at full open). Read from the rows, so their
output step bounds how well a peak is seen. Equations: docs/drop.md.
"""

from __future__ import annotations

import math

import numpy as np

from parachute_sim.physics.inflation import (
    DEPLOYMENT,
    INFLATION,
    ON_GROUND,
    OPEN,
    PHASE_NAMES,
)

#: Monte Carlo's per-case outputs of a drop, after the others.
DROP_OUTPUT_COLUMNS = ("opening_force_N", "opening_shock_factor", "altitude_at_full_open_m")


def _columns(table, names) -> dict:
    return {n: table[:, i] for i, n in enumerate(names)}


def has_phases(names) -> bool:
    """Whether rows of ``names`` carry a drop's phases."""
    return "phase" in names and "line_tension" in names


def opening(table, names, altitude0: float, density) -> dict:
    """:data:`DROP_OUTPUT_COLUMNS` of a flight's rows (n, len(names)) of the point-mass model
    started at ``altitude0`` (m; NaN: unknown), ``density(depth)`` the air's (kg/m^3) with the
    load ``depth`` m below its start, of the last canopy's opening (the main's, after a drogue):
    the largest line tension in its fills (N), that over q_ls (C_D S)_open (q_ls of its first row
    after line stretch, (C_D S)_open the drag area of the last row: the open canopy's), the
    altitude (m) of its first row fully open and how far below the release
    (``below_release_at_full_open_m``); NaN where the rows do not get there."""
    out = dict.fromkeys(DROP_OUTPUT_COLUMNS, math.nan)
    c = _columns(table, names)
    phase = c["phase"]
    deployments = np.flatnonzero(phase == DEPLOYMENT)
    after = deployments[-1] + 1 if len(deployments) else 0      # the last canopy's deployment
    filling = np.flatnonzero(phase[after:] == INFLATION) + after
    if not len(filling):
        return out
    first = int(filling[0])
    out["opening_force_N"] = force = float(np.max(c["line_tension"][filling]))
    opened = np.flatnonzero(phase[first:] == OPEN)
    if not len(opened):
        return out
    airspeed = math.sqrt(sum((c[f"v_{a}"][first] - c[f"w_{a}"][first]) ** 2
                             for a in ("east", "north", "up")))
    q_ls = 0.5 * density(-c["up"][first]) * airspeed ** 2
    out["opening_shock_factor"] = force / (q_ls * c["drag_area"][-1])
    out["altitude_at_full_open_m"] = float(altitude0 + c["up"][first + int(opened[0])])
    out["below_release_at_full_open_m"] = float(-c["up"][first + int(opened[0])])
    return out


def phases(table, names, gravity: float) -> list[dict]:
    """One entry per phase the rows pass through, in order: ``phase`` (its name), ``start_s`` and
    ``end_s`` (the first and last row's time, s), ``duration_s``, ``altitude_lost_m``,
    ``peak_deceleration_g`` (the largest rate of loss of speed over ``gravity``, by differences of
    the rows) and ``peak_line_tension_N`` of its own rows."""
    c = _columns(table, names)
    t, phase = c["t"], c["phase"]
    speed = np.sqrt(c["v_east"] ** 2 + c["v_north"] ** 2 + c["v_up"] ** 2)
    slowing = np.zeros(len(t))
    if len(t) > 1:
        slowing[1:] = -np.diff(speed) / np.maximum(np.diff(t), 1e-12)
    out = []
    bounds = np.flatnonzero(np.diff(phase) != 0) + 1
    for lo, hi in zip(np.r_[0, bounds], np.r_[bounds, len(t)], strict=True):
        if int(phase[lo]) == ON_GROUND:
            continue
        end = min(hi, len(t) - 1)             # its span: to the first row of the next phase
        out.append({"phase": PHASE_NAMES[int(phase[lo])], "start_s": float(t[lo]),
                    "end_s": float(t[end]), "duration_s": float(t[end] - t[lo]),
                    "altitude_lost_m": float(c["up"][lo] - c["up"][end]),
                    "peak_deceleration_g": float(np.max(slowing[lo + 1:hi], initial=0.0)) / gravity,
                    "peak_line_tension_N": float(np.max(c["line_tension"][lo:hi]))})
    return out
