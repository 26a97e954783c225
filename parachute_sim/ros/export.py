"""A batch run written as the node records one (``parachute-sim simulate --mcap``).

The node records inside itself (:mod:`parachute_sim.ros.node`, :mod:`parachute_sim.ros.run`);
this writes the same topics, types and format from a
:class:`~parachute_sim.physics.simulator.SimulationResult` of either model (``result.params.model``),
without DDS: ``~/state`` with the model's columns (its ``output_names``, comma-joined in the
layout's label), the poses and twists of the model's ``world_motion``, ``~/wind`` the air velocity
at the canopy in the world frame (planar (w_y, 0, w_up), spatial (w_east, w_north, w_up)).
"""

from __future__ import annotations

import math

from parachute_sim.physics import registry
from parachute_sim.physics.drop import DROP_EVENT_KINDS
from parachute_sim.physics.drop import event_text as drop_event_text
from parachute_sim.physics.files import replacing
from parachute_sim.physics.simulator import model_of
from parachute_sim.recording.rosbag2 import McapRecorder
from parachute_sim.ros.messages import (
    StateMessages,
    diagnostics_message,
    event_message,
    wind_input_text,
)
from parachute_sim.ros.topics import TOPIC_QOS, TOPIC_TYPES

NODE_NAME = "parachute_sim"
def applied_events(events, method: str, integration_step: float, t_end: float) -> list[tuple]:
    """(t, event) of the scenario events (:class:`~parachute_sim.physics.scenario.ScenarioEvent`,
    in order) that :func:`~parachute_sim.physics.simulator.simulate` applied in a run ending at
    ``t_end`` (s), each at the time it applied it (s): 'rk4' at the first integration step boundary
    at or after its t (within 1e-9 s), 'adaptive' at its t; those at or after ``t_end`` it did not
    apply."""
    out = []
    for e in events:
        t = e.t
        if method == "rk4":
            t = max(0, math.ceil((e.t - 1e-9) / integration_step)) * integration_step
        if t < t_end - 1e-12:
            out.append((t, e))
    return out


def _event_record(event, model: str) -> tuple[str, str, dict]:
    """(kind, message, values) of a scenario event as the node records it on ``~/events``."""
    v = event.values
    if event.kind == "kick":
        values = {"delta_gamma": v["delta_gamma"], "delta_omega": v["delta_omega"]}
        if registry.kind(model).kick_azimuth or v.get("azimuth", 0.0) != 0.0:
            values["azimuth"] = v.get("azimuth", 0.0)
        return "kick", f"gamma kick of {v['delta_gamma']:g} rad (scenario)", values
    if event.kind == "wind_gust":
        return "wind_gust", f"1-cosine {v['direction']} gust of {v['amplitude']:g} m/s over " \
            f"{v['duration']:g} s (scenario)", dict(v)
    if event.kind == "set":
        return "set", ", ".join(f"{k} = {x}" for k, x in v.items()), dict(v)
    if event.kind == "wind_input":                  # a re-flown recording's (rerun --mcap)
        return "wind_input", wind_input_text(v["w_y"], v["w_up"]), dict(v)
    if event.kind == "reset":
        return "reset", "scenario reset", {}
    if event.kind in DROP_EVENT_KINDS:              # a scenario's deploy, or the drop's own
        return event.kind, drop_event_text(event.kind, v, "scenario"), dict(v)
    raise ValueError(f"no event record for a {event.kind!r} event")


def write_result_mcap(path, result, node_name: str = NODE_NAME, frame_id: str = "world",
                      diagnostics_period: float = 1.0, events=(), output_dt: float = 0.1,
                      duration: float = 0.0, integration_step: float = 0.02,
                      start_values: dict | None = None) -> dict[str, int]:
    """Write a :class:`~parachute_sim.physics.simulator.SimulationResult` as the node records a run.

    Topics ``/<node>/load/pose`` etc., ``/clock``, ``/diagnostics`` (every ``diagnostics_period`` s
    of simulation time) and ``/<node>/events``: start (``start_values``, by default every physics
    parameter with the method, its tolerances, ``output_dt``, ``duration`` and
    ``integration_step``), the scenario's ``events`` as (t in s, ScenarioEvent) at the times they
    were applied (:func:`applied_events`), after the row of their time, ground contact, end.
    The file appears whole or not at all. Returns the count of messages per topic.
    """
    if start_values is None:
        start_values = {**result.params.as_dict(), "method": result.method, "rtol": result.rtol,
                        "atol": result.atol, "output_dt": output_dt, "duration": duration,
                        "integration_step": integration_step}
    # at one time the drop's own first (a drogue's release before the deploy that released it)
    events = [te for *_, te in sorted([*((t, 1, (t, e)) for t, e in events),
                                       *((e.t, 0, (e.t, e)) for e in result.drop_events)],
                                      key=lambda k: k[:2])]
    with replacing(path) as tmp, McapRecorder(tmp) as rec:
        writer = _ResultWriter(rec, result, node_name, frame_id)
        writer.event(0, "start", "batch run started", **start_values)
        writer.rows([(int(round(t * 1e9)), e) for t, e in events], diagnostics_period)
        writer.end()
        counts = dict(rec.counts)
    return counts


class _ResultWriter:
    """The messages of one :class:`SimulationResult` into an open recorder."""

    def __init__(self, rec, result, node_name: str, frame_id: str):
        self.rec, self.result, self.node_name = rec, result, node_name
        self.params = result.params.as_dict()
        self.model = model_of(result.params)
        self.names = tuple(self.model.output_names)
        self.messages = StateMessages(frame_id, self.names)
        self.channels = {name: rec.add_topic(self._full(name), mtype, TOPIC_QOS[name])
                         for name, mtype in TOPIC_TYPES.items()}
        self.pending = []

    def _full(self, name: str) -> str:
        return f"/{self.node_name}/{name[2:]}" if name.startswith("~/") else name

    def event(self, t_ns: int, kind: str, message: str, level: str = "OK", **values) -> None:
        self.rec.write(self.channels["~/events"], event_message(t_ns, kind, message, level, values),
                       t_ns)

    def _played_before(self, t_ns: int) -> None:
        while self.pending and self.pending[0][0] < t_ns:
            e_ns, e = self.pending.pop(0)
            kind, message, values = _event_record(e, self.params["model"])
            self.event(e_ns, kind, message, **values)

    def rows(self, pending: list, diagnostics_period: float) -> None:
        """Every row's state topics, the events before it and the diagnostics when due."""
        self.pending, next_diag, rec = pending, 0, self.rec
        for row in self.result.table:
            t_ns = int(round(row[0] * 1e9))
            self._played_before(t_ns)
            for name, data, stamp_ns in self.messages.fill(t_ns, row, self.model):
                rec.write(self.channels[name], data, stamp_ns)
            if t_ns >= next_diag:
                values = dict(zip(self.names, (float(v) for v in row)))
                values.update(self.params)
                rec.write(self.channels["/diagnostics"], diagnostics_message(
                    t_ns, f"/{self.node_name}", "OK", "batch run", values), t_ns)
                next_diag = t_ns + int(round(diagnostics_period * 1e9))

    def end(self) -> None:
        """The events left, ground contact and the end."""
        result, names = self.result, self.names
        t_end = int(round(result.table[-1, 0] * 1e9))
        self._played_before(t_end + 1)
        if result.ground_contact is not None:
            row = result.table[-1]
            self.event(t_end, "ground_contact", "the load reached the ground", "WARN",
                       **{n: float(row[names.index(n)])
                          for n in registry.kind(self.params["model"]).contact_values})
        self.event(t_end, "end", "run ended",
                   reason="ground_contact" if result.ground_contact is not None else "duration")
