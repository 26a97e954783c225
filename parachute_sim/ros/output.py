"""What a run sends: the state topics and /clock, the visualisation, events and diagnostics.

:class:`RunOutput` serialises a :class:`~parachute_sim.ros.run.SimulationRun`'s flight into
``(topic, bytes, stamp_ns)`` items for the run's outlet: :meth:`RunOutput.state` every period,
:meth:`RunOutput.event` on ``~/events``, :meth:`RunOutput.diagnostics` on ``/diagnostics``, ``~/fix``
every :data:`~parachute_sim.ros.topics.FIX_PERIOD_NS` with the state. The
visualisation's ticks of the rows computed ahead are made at once (``shown_block``).
"""

from __future__ import annotations

import numpy as np

from parachute_sim.physics.place import world_places
from parachute_sim.ros.cdr import nav_sat_fix
from parachute_sim.ros.messages import StateMessages, diagnostics_message, event_message
from parachute_sim.ros.topics import FIX_PERIOD_NS
from parachute_sim.ros.visualization import VisualizationMessages

#: How long the diagnostics report WARN after a refused request (s of wall time).
REJECTION_WARN_S = 1.0


def _next_tick(due_ns: int, t_ns: int, period_ns: int) -> int:
    """The next tick of a rate after one at ``t_ns`` that was due at ``due_ns``: on the grid of
    ``period_ns``, or a period after ``t_ns`` when that is past."""
    due = due_ns + period_ns
    return due if due > t_ns else t_ns + period_ns


class RunOutput:
    """The messages of ``run`` (its engine, settings and run state) to ``outlet``."""

    def __init__(self, run, outlet, name: str, frame_prefix: str = ""):
        self.run, self.outlet, self.name, self.frame_prefix = run, outlet, name, frame_prefix
        names = run.engine.model.output_names
        self._alpha_c = names.index("alpha_c") if "alpha_c" in names else None
        self._messages = StateMessages(run.settings.frame_id, names)
        self.last_row = None
        self.next_diag_ns = 0
        self.next_visualization_ns = 0
        self.next_fix_ns = 0
        self._fix = None           # (frame, the NavSatFix serializer)
        self._places = None        # (the look-ahead's table, physics, {row: place})
        self._diag_key = None
        self._diag_params = (None, {})
        self._visualization: VisualizationMessages | None = None
        self._visualization_settings = None
        self._shown = None         # (visualization, the look-ahead's table, {row: (stamp, items)})

    def state(self, row=None) -> None:
        """Send the state topics and /clock for the current state in one outlet call; ``row`` is
        its output row when already computed (finite)."""
        engine, t_ns = self.run.engine, self.run.t_ns
        if row is None:
            row = engine.row()
            total = sum(row)
            if total - total != 0.0:                    # never publish a non-finite value
                raise ArithmeticError(f"non-finite output at t = {t_ns * 1e-9:.6f} s")
        self.last_row = row
        model = engine.model
        motion = model.world_motion(row)
        batch = self._messages.fill(t_ns, row, model, motion)
        s = self.run.settings
        if t_ns >= self.next_visualization_ns and s.visualization_period_ns:
            visualization = self._visualization_messages()
            batch += visualization.fill(t_ns, row, model, motion, self._shown_ahead(visualization, row))
            self.next_visualization_ns = self._next_visualization(self.next_visualization_ns, t_ns)
        if t_ns >= self.next_fix_ns:
            batch.append(("~/fix", self._fix_message(t_ns, motion[0]), t_ns))
            self.next_fix_ns = _next_tick(self.next_fix_ns, t_ns, FIX_PERIOD_NS)
        self.outlet(batch)

    def _fix_message(self, t_ns: int, load_pose) -> bytes:
        """``~/fix`` of the load at its world pose (the load frame's NavSatFix)."""
        s = self.run.settings
        frame = self.frame_prefix + s.load_frame
        if self._fix is None or self._fix[0] != frame:
            self._fix = (frame, nav_sat_fix(frame))
        place = self._place_ahead()
        if place is None:
            place = tuple(float(v[0]) for v in world_places(s.physics, *([c] for c in load_pose[:3])))
        sec, nanosec = divmod(t_ns, 1_000_000_000)
        return self._fix[1](sec, nanosec, *place)

    def _place_ahead(self):
        """The load's place (deg, deg, m) at the current row when it is a row computed ahead: the
        places of every fix period's row of the look-ahead at once (one geodesy call instead of
        one a fix; a fix costs the node about a period's work otherwise); else None."""
        upcoming = self.run.engine.upcoming()
        if upcoming is None or FIX_PERIOD_NS % upcoming.period_ns:
            return None
        table, i, physics = upcoming.table, upcoming.index, self.run.settings.physics
        made = self._places
        if made is None or made[0] is not table or made[1] is not physics or i not in made[2]:
            rows = np.arange(i, len(table), FIX_PERIOD_NS // upcoming.period_ns)
            block = self.run.engine.model.world_block(table[rows])
            lat, lon, h = world_places(physics, block[:, 0], block[:, 1], block[:, 2])
            made = self._places = (table, physics, {int(r): (float(a), float(b), float(c))
                                                    for r, a, b, c in zip(rows, lat, lon, h)})
        return made[2][i]

    def settings_changed(self, old, new) -> None:
        """New settings are in force: the frame, and the rates' next ticks."""
        if new.frame_id != old.frame_id:
            self._messages.set_frame_id(new.frame_id)
        if new.diagnostics_rate != old.diagnostics_rate:
            self.next_diag_ns = self.run.t_ns
        if new.visualization_rate != old.visualization_rate:
            self.next_visualization_ns = self.run.t_ns

    def reset(self) -> None:
        """A reset: the trails start again, the visualisation and the fix are due now."""
        if self._visualization is not None:
            self._visualization.clear_trails()
        self.next_visualization_ns = self.next_fix_ns = self.run.t_ns

    def _next_visualization(self, due_ns: int, t_ns: int) -> int:
        """The next visualization tick after one at ``t_ns`` that was due at ``due_ns``."""
        return _next_tick(due_ns, t_ns, self.run.settings.visualization_period_ns)

    def _shown_ahead(self, visualization: VisualizationMessages, row):
        """The outlet items of this tick's markers, transforms and /tf when ``row`` is a row
        computed ahead: made at its first visualization tick for all of them at once; else None."""
        upcoming, t_ns = self.run.engine.upcoming(), self.run.t_ns
        if upcoming is None:
            return None
        table, i, period = upcoming.table, upcoming.index, upcoming.period_ns
        shown = self._shown
        if shown is not None and shown[0] is visualization and shown[1] is table:
            made = shown[2].get(i)
            if made is not None and made[0] == t_ns:
                return made[1]
        n = len(table)
        if t_ns + (n - i) * period >= 2**31 * 1_000_000_000:
            return None                   # a stamp's sec past int32: as the per-tick path does
        ticks = self._ticks_ahead(i, n, period, t_ns)
        stamps = [t_ns + (j - i) * period for j in ticks]
        made = {j: (stamp, items) for j, stamp, items in zip(
            ticks, stamps, visualization.shown_block(stamps, table[ticks], self.run.engine.model))}
        self._shown = (visualization, table, made)
        return made[i][1]

    def _ticks_ahead(self, i: int, n: int, period: int, t_ns: int) -> list[int]:
        """The rows i..n-1 that are visualization ticks: every one when the visualisation is faster
        than publishing; else this row's, then the first at or after each due time (less than a
        period past it, so that the next due time is due + every)."""
        every = self.run.settings.visualization_period_ns
        if every < period:
            return list(range(i, n))
        ticks, due = [i], self._next_visualization(self.next_visualization_ns, t_ns)
        j = i - ((t_ns - due) // period)
        while j < n:
            ticks.append(j)
            due += every
            j = i - ((t_ns - due) // period)
        return ticks

    def _visualization_messages(self) -> VisualizationMessages:
        """The visualization serializers of the current settings (made again, with new trails,
        when a frame, the canopy radius, the line length, the trail length or the rate changed)."""
        s = self.run.settings
        if s is self._visualization_settings:      # the usual case: the settings of the last tick
            return self._visualization
        p = s.physics
        key = (s.frame_id, self.frame_prefix + s.load_frame, self.frame_prefix + s.canopy_frame,
               p.canopy_radius, p.line_length, s.trail_length, s.visualization_period_ns,
               self.run.model_kind.world_axes)
        if self._visualization is None or self._visualization.key != key:
            self._visualization = VisualizationMessages(*key)
        self._visualization_settings = s
        return self._visualization

    def event(self, kind: str, message: str, level: str = "OK", t_ns: int | None = None,
              **values) -> None:
        """Send one ``~/events`` message (docs/node.md, "Events"), stamped ``t_ns`` (default: the
        run's time)."""
        t_ns = self.run.t_ns if t_ns is None else t_ns
        self.outlet([("~/events", event_message(t_ns, kind, message, level, values), t_ns)])

    def _out_of_table(self, row) -> bool:
        return (row is not None and self._alpha_c is not None
                and not self.run.engine.model.table.in_range(row[self._alpha_c]))

    def level_key(self) -> tuple:
        """What decides the level of the diagnostics (cheap; sent again when it changes)."""
        run = self.run
        return (bool(run.error), bool(run.recording_error),
                run.clock() - run.last_rejection < REJECTION_WARN_S, run.engine.landed,
                self._out_of_table(self.last_row), run.paused)

    def diagnostics_on_change(self) -> None:
        """Send the diagnostics when their level (see level_key) changed since the last ones."""
        if self.level_key() != self._diag_key:
            self.diagnostics()

    def status(self) -> tuple[str, str]:
        """(level, message) of the diagnostics: OK, WARN or ERROR and why."""
        run = self.run
        if run.error:
            return "ERROR", run.error
        if run.recording_error:
            return "ERROR", f"recording failed (the simulation goes on): {run.recording_error}"
        warnings = []
        row = self.last_row
        if self._out_of_table(row):
            table = run.engine.model.table
            warnings.append(f"alpha_c = {row[self._alpha_c]:.4f} rad is outside the coefficient "
                            f"table (|alpha_c| <= {table.alpha_max:.4f} rad; its end values are held)")
        if run.engine.landed:
            warnings.append("ground contact")
        if run.clock() - run.last_rejection < REJECTION_WARN_S:
            warnings.append(f"a request was refused in the last second ({run.rejected} in all)")
        if warnings:
            return "WARN", "; ".join(warnings)
        return "OK", "paused" if run.paused else "running"

    def diagnostics(self) -> None:
        """Send one /diagnostics message: the level, the output row, the run state and the active
        parameters."""
        run = self.run
        self._diag_key = self.level_key()
        level, message = self.status()
        values = dict(zip(run.engine.model.output_names, self.last_row or ()))
        values.update({"paused": run.paused, "rejected_requests": run.rejected,
                       "altitude": run.engine.altitude})
        values.update(self._parameter_values())
        t_ns = run.t_ns
        self.outlet([("/diagnostics", diagnostics_message(t_ns, self.name, level, message, values),
                      t_ns)])
        self.next_diag_ns = t_ns + int(round(1e9 / run.settings.diagnostics_rate))

    def _parameter_values(self) -> dict:
        """The active parameters (and record_path), built again only when the settings change."""
        run = self.run
        if self._diag_params[0] is not run.settings:
            values = run.active_parameters()
            if run.record_path:
                values["record_path"] = run.record_path
            self._diag_params = (run.settings, values)
        return self._diag_params[1]
