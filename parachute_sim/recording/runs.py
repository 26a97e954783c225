"""Runs read back from recordings: the 16 output columns from ``~/state``, the events from
``~/events`` (of the node's recordings and of ``parachute-sim simulate --mcap``, which
:mod:`parachute_sim.ros.export` writes).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from parachute_sim.physics.errors import ParachuteSimError
from parachute_sim.physics.model import OUTPUT_NAMES
from parachute_sim.recording.rosbag2 import RecorderError, TruncatedRecording, read_messages


class RecordingError(ParachuteSimError, ValueError):
    """A recording that cannot be analysed: not MCAP, or without the topics the analysis needs."""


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
