"""``parachute-sim analyze RUN.mcap [--json] [--plots DIR] [--node NAME]``: the report's figures from
a recording.

Reads the run from the recording (:func:`parachute_sim.recording.runs.read_run`), summarises it
(:func:`parachute_sim.analysis.oscillations.summarize`) and prints, per oscillation of gamma, the
mean time t_m, the period T, the damping k and the amplitude; the ratio of the velocity to the angle
oscillation frequency (the report finds 2:1); the largest |beta| and |beta_c| and their ratio; the
mean lateral drift velocity; touchdown; the events. ``--plots DIR`` writes the run's figures
(:func:`parachute_sim.analysis.plots.run_figures`).
``--json`` prints the same as one JSON object (keys carry their units: *_s, *_rad, *_mps, *_per_s).
"""

from __future__ import annotations

import json
import sys

from parachute_sim.analysis.oscillations import summarize
from parachute_sim.cli.output import strict_json, user_path
from parachute_sim.physics.model import OUTPUT_NAMES
from parachute_sim.recording.runs import RecordedRun, read_run


def add_arguments(parser) -> None:
    """Options of ``parachute-sim analyze``."""
    parser.add_argument("recording", help="MCAP file recorded by the node or by simulate --mcap")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plots", metavar="DIR", help="write PNG figures into DIR")
    parser.add_argument("--node", metavar="NAME", help="which node's topics, if several")


def summarize_recording(path, node_name=None) -> tuple[dict, RecordedRun]:
    """The summary (see :func:`parachute_sim.analysis.oscillations.summarize`, with the source, the
    state topic, whether the file is truncated and the message count of each topic) and the run of
    the recording ``path``."""
    recorded = read_run(path, node_name)
    summary = summarize(recorded.table, OUTPUT_NAMES, recorded.events)
    summary.update({"source": str(path), "state_topic": recorded.state_topic,
                    "truncated": recorded.truncated, "message_counts": recorded.topics})
    return summary, recorded


def print_oscillations(summary: dict) -> None:
    """The per-oscillation table of a summary (t_m, T, k, amplitude), one row an oscillation."""
    print("   t_m [s]    T [s]   k [1/s]  amplitude [rad]")
    for o in summary["oscillations"]:
        print(f"  {o['t_m_s']:8.2f} {o['period_s']:8.3f} {o['damping_per_s']:9.4f} "
              f"{o['amplitude_rad']:12.4f}")


def run(args) -> int:
    """``parachute-sim analyze``: print the summary (or one JSON object), write the figures; exit
    status. A recording that cannot be used raises
    :class:`~parachute_sim.recording.reader.RecordingReadError` (exit status 2)."""
    summary, recorded = summarize_recording(args.recording, args.node)
    if recorded.truncated:
        print(f"parachute-sim: warning: {args.recording} is truncated (the writer did not finish "
              f"it); analysed up to t = {recorded.table[-1, 0]:.3f} s", file=sys.stderr)
    if args.plots:
        from parachute_sim.analysis.plots import run_figures
        with user_path("--plots", args.plots):
            paths = run_figures(recorded.columns(), args.plots, label=str(args.recording))
        summary["plots"] = [str(p) for p in paths]
    if args.json:
        print(json.dumps(strict_json(summary), indent=2))
        return 0
    print(f"recording {summary['source']}: {summary['samples']} states over "
          f"{summary['duration_s']:.2f} s" + (" (truncated)" if recorded.truncated else ""))
    print("oscillations of gamma:")
    print_oscillations(summary)
    print(f"velocity / angle frequency ratio: {summary['velocity_to_angle_frequency_ratio']:.3f}")
    print(f"max |beta| = {summary['beta_max_rad']:.4f} rad, max |beta_c| = "
          f"{summary['beta_c_max_rad']:.4f} rad, ratio {summary['beta_c_to_beta_ratio']:.3f}")
    print(f"mean lateral drift velocity: {summary['drift_velocity_mps']:.4f} m/s")
    td = summary["touchdown"]
    if td:
        print(f"touchdown at t = {td['t_s']:.3f} s: v = {td['v_mps']:.3f} m/s "
              f"(v_x = {td['v_x_mps']:.3f}, v_y = {td['v_y_mps']:.3f})")
    print(f"events: {len(summary['events'])}")
    for e in summary["events"]:
        print(f"  t = {e['t_s']:10.3f} s  {e['level']:5s} {e['kind']}: {e['message']}")
    for p in summary.get("plots", []):
        print(f"wrote {p}")
    return 0

