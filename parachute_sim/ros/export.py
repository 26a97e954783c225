"""A batch run written as the node records one (``parachute-sim simulate --mcap``).

The node records inside itself (:mod:`parachute_sim.ros.node`, :mod:`parachute_sim.ros.run`);
this writes the same topics, types and format from a
:class:`~parachute_sim.physics.simulator.SimulationResult`, without DDS.
"""

from __future__ import annotations

from parachute_sim.physics.model import OUTPUT_NAMES, ParachuteModel
from parachute_sim.recording.rosbag2 import McapRecorder
from parachute_sim.ros.messages import StateMessages, diagnostics_message, event_message
from parachute_sim.ros.topics import TOPIC_QOS, TOPIC_TYPES

NODE_NAME = "parachute_sim"


def write_result_mcap(path, result, node_name: str = NODE_NAME, frame_id: str = "world",
                      diagnostics_period: float = 1.0) -> dict[str, int]:
    """Write a :class:`~parachute_sim.physics.simulator.SimulationResult` as the node records a run.

    Topics ``/<node>/load/pose`` etc., ``/clock``, ``/diagnostics`` (every ``diagnostics_period`` s
    of simulation time) and ``/<node>/events`` (start, ground contact, end). Returns the count of
    messages per topic.
    """

    def full(name):
        return f"/{node_name}/{name[2:]}" if name.startswith("~/") else name

    params = result.params.as_dict()
    model = ParachuteModel(result.params)
    msgs = StateMessages(frame_id)
    with McapRecorder(path) as rec:
        channels = {name: rec.add_topic(full(name), mtype, TOPIC_QOS[name])
                    for name, mtype in TOPIC_TYPES.items()}

        def event(t_ns, kind, message, level="OK", **values):
            rec.write(channels["~/events"],
                      event_message(t_ns, kind, message, level, values), t_ns)

        event(0, "start", "batch run started", **params, method=result.method)
        next_diag = 0
        for row in result.table:
            t_ns = int(round(row[0] * 1e9))
            for name, data, stamp_ns in msgs.fill(t_ns, row, model):
                rec.write(channels[name], data, stamp_ns)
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
                  **{n: float(row[model.output_names.index(n)]) for n in ("v", "v_x", "v_y", "y")})
        event(t_end, "end", "run ended", reason="ground_contact" if result.ground_contact
              is not None else "duration")
        counts = dict(rec.counts)
    return counts
