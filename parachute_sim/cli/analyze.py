"""``parachute-sim analyze RUN.mcap [--json] [--plots DIR]``: the report's figures from a recording.

Prints, per oscillation of gamma, the mean time t_m, the period T, the damping k and the amplitude;
the ratio of the velocity to the angle oscillation frequency (the report finds 2:1); the largest
|beta| and |beta_c| and their ratio; the mean lateral drift velocity; touchdown; the events.
``--json`` prints the same as one JSON object (keys carry their units: *_s, *_rad, *_mps, *_per_s).
"""

from __future__ import annotations

import json
import math
import sys

from parachute_sim.analysis.oscillations import summarize
from parachute_sim.physics.model import OUTPUT_NAMES
from parachute_sim.recording.runs import RecordingError, read_run


def add_arguments(parser) -> None:
    parser.add_argument("recording", help="MCAP file recorded by the node or by simulate --mcap")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plots", metavar="DIR", help="write PNG figures into DIR")
    parser.add_argument("--node", metavar="NAME", help="which node's topics, if several")


def _clean(obj):
    """NaN/inf -> None so that the JSON is standard."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_clean(v) for v in obj]
    return obj


def analyze_file(path, node_name=None) -> tuple[dict, object]:
    """Summary dict (see :func:`parachute_sim.analysis.oscillations.summarize`) and the run of a recording."""
    run = read_run(path, node_name)
    summary = summarize(run.table, OUTPUT_NAMES, run.events)
    summary.update({"source": str(path), "state_topic": run.state_topic,
                    "truncated": run.truncated, "message_counts": run.topics})
    return summary, run


def print_oscillations(summary: dict) -> None:
    """The per-oscillation table of a summary (t_m, T, k, amplitude), one row an oscillation."""
    print("   t_m [s]    T [s]   k [1/s]  amplitude [rad]")
    for o in summary["oscillations"]:
        print(f"  {o['t_m_s']:8.2f} {o['period_s']:8.3f} {o['damping_per_s']:9.4f} "
              f"{o['amplitude_rad']:12.4f}")


def run(args) -> int:
    try:
        summary, recorded = analyze_file(args.recording, args.node)
    except RecordingError as exc:
        print(f"parachute-sim: error: {exc}", file=sys.stderr)
        return 2
    if recorded.truncated:
        print(f"parachute-sim: warning: {args.recording} is truncated (the writer did not finish "
              f"it); analysed up to t = {recorded.table[-1, 0]:.3f} s", file=sys.stderr)
    if args.plots:
        from parachute_sim.analysis.plots import run_figures
        paths = run_figures(recorded.columns(), args.plots, label=str(args.recording))
        summary["plots"] = [str(p) for p in paths]
    if args.json:
        print(json.dumps(_clean(summary), indent=2))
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

