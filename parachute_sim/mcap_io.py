"""Recordings: write a batch run as the node would record it, and read a recording back.

The node records inside itself (parachute_sim.node); ``parachute-sim simulate --mcap`` writes the same
topics, types and format from a batch run without DDS (rclpy's serialization only, no rclpy.init).
Reading rebuilds the 16 output columns from ``~/state`` and the events from ``~/events``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from .dynamics import OUTPUT_NAMES
from .recorder import McapRecorder, RecorderError, TruncatedRecording, read_messages

NODE_NAME = "parachute_sim"


class RecordingError(ValueError):
    """A recording that cannot be analysed: not MCAP, or without the topics the analysis needs."""


def write_result_mcap(path, result, node_name: str = NODE_NAME, frame_id: str = "world",
                      diagnostics_period: float = 1.0) -> dict[str, int]:
    """Write a :class:`~parachute_sim.simulator.SimulationResult` as the node records a run.

    Topics ``/<node>/load/pose`` etc., ``/clock``, ``/diagnostics`` (every ``diagnostics_period`` s
    of simulation time) and ``/<node>/events`` (start, ground contact, end). Returns the count of
    messages per topic.
    """

    from .ros_messages import TOPIC_QOS, TOPIC_TYPES, StateMessages, diagnostics_message, event_message

    def full(name):
        return f"/{node_name}/{name[2:]}" if name.startswith("~/") else name

    params = result.params.as_dict()
    altitude0 = params["altitude"]
    msgs = StateMessages(frame_id)
    with McapRecorder(path) as rec:
        channels = {name: rec.add_topic(full(name), mtype, TOPIC_QOS[name])
                    for name, mtype in TOPIC_TYPES.items()}

        def event(t_ns, kind, message, level="OK", **values):
            rec.write(channels["~/events"],
                      event_message(t_ns, kind, message, level, values), t_ns)

        event(0, "start", "batch run started", **params)
        next_diag = 0
        for row in result.table:
            t_ns = int(round(row[0] * 1e9))
            for name, data in msgs.fill(t_ns, row, altitude0):
                rec.write(channels[name], data, t_ns)
            if t_ns >= next_diag:
                values = dict(zip(OUTPUT_NAMES, (float(v) for v in row)))
                values.update(params)
                rec.write(channels["/diagnostics"],
                          diagnostics_message(t_ns, f"/{node_name}", "OK", "batch run", values), t_ns)
                next_diag = t_ns + int(round(diagnostics_period * 1e9))
        t_end = int(round(result.table[-1, 0] * 1e9))
        if result.ground_contact is not None:
            row = result.table[-1]
            event(t_end, "ground_contact", "the load reached the ground", "WARN",
                  v=float(row[1]), v_x=float(row[2]), v_y=float(row[3]), y=float(row[9]))
        event(t_end, "end", "run ended", reason="ground_contact" if result.ground_contact
              is not None else "duration")
        counts = dict(rec.counts)
    return counts


@dataclass
class RecordedRun:
    """A run rebuilt from a recording: ``table`` (n, 16) in :data:`OUTPUT_NAMES` order."""

    table: np.ndarray
    events: list = field(default_factory=list)
    topics: dict = field(default_factory=dict)     # topic -> message count
    truncated: bool = False
    state_topic: str = ""

    def columns(self) -> dict:
        return {n: self.table[:, i] for i, n in enumerate(OUTPUT_NAMES)}


def read_run(path, node_name: str | None = None) -> RecordedRun:
    """Rebuild a run from a recording; raises :class:`RecordingError` for unusable files.

    A truncated file (a writer killed before finishing it) is read up to where it ends and
    ``truncated`` is set. ``node_name`` picks one node's topics when several were recorded.
    """
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", TruncatedRecording)
            recording = read_messages(path)
            messages = list(recording)
    except RecorderError as exc:
        raise RecordingError(str(exc)) from None
    truncated = bool(recording.truncated) or any(
        issubclass(w.category, TruncatedRecording) for w in caught)
    topics: dict[str, int] = {}
    for m in messages:
        topics[m.topic] = topics.get(m.topic, 0) + 1
    state_topics = sorted({m.topic for m in messages
                           if m.msg_type == "std_msgs/msg/Float64MultiArray"
                           and m.topic.endswith("/state")})
    if node_name:
        state_topics = [t for t in state_topics if t == f"/{node_name.strip('/')}/state"]
    if not state_topics:
        raise RecordingError(f"{path}: no ~/state topic (std_msgs/msg/Float64MultiArray) in the "
                             f"recording; topics: {', '.join(sorted(topics)) or 'none'}")
    if len(state_topics) > 1:
        raise RecordingError(f"{path}: several state topics ({', '.join(state_topics)}); "
                             "choose one with --node NAME")
    state_topic = state_topics[0]
    events_topic = state_topic[: -len("state")] + "events"
    rows, events = [], []
    for m in messages:
        if m.topic == state_topic:
            msg = deserialize_message(m.data, Float64MultiArray)
            if len(msg.data) != len(OUTPUT_NAMES):
                raise RecordingError(f"{path}: {state_topic} has {len(msg.data)} values, "
                                     f"expected {len(OUTPUT_NAMES)}")
            rows.append(msg.data)
        elif m.topic == events_topic:
            st = deserialize_message(m.data, DiagnosticStatus)
            values = {kv.key: kv.value for kv in st.values}
            events.append({"t_s": float(values.pop("t", m.log_time_ns * 1e-9)), "kind": st.name,
                           "level": {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}.get(
                               ord(st.level) if isinstance(st.level, bytes) else st.level, "?"),
                           "message": st.message, "values": values})
    if not rows:
        raise RecordingError(f"{path}: {state_topic} holds no messages")
    table = np.array(rows, float)
    order = np.argsort(table[:, 0], kind="stable")
    return RecordedRun(table=table[order], events=events, topics=topics, truncated=truncated,
                       state_topic=state_topic)
