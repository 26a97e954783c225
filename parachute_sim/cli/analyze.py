"""``parachute-sim analyze RUN.mcap [--json] [--plots DIR] [--node NAME] [--animate OUT.gif|OUT.mp4
[--fps N] [--speed X]]``: the report's figures and an animation from a recording.

Reads the run from the recording (:func:`parachute_sim.recording.runs.read_run`), summarises it
(:func:`parachute_sim.analysis.oscillations.summarize`) and prints, per oscillation of gamma, the
mean time t_m, the period T, the damping k and the amplitude; the ratio of the velocity to the angle
oscillation frequency (the report finds 2:1); the largest |beta| and |beta_c| and their ratio; the
mean lateral drift velocity; touchdown; the events. ``--plots DIR`` writes the run's figures
(:func:`parachute_sim.analysis.plots.run_figures`). ``--animate OUT`` draws the parachute to scale,
frame by frame (:mod:`parachute_sim.analysis.animation`), ``--fps`` frames per video second, ``--speed``
simulation seconds per video second, as a GIF (pillow) or an MP4 (through ``ffmpeg``, which must be
on PATH); the altitude, canopy radius and line length come from the recording's start event.
``--json`` prints the same as one JSON object (keys carry their units: *_s, *_rad, *_mps, *_per_s).
"""

from __future__ import annotations

import json
import shutil
import sys

from parachute_sim.analysis.oscillations import summarize
from parachute_sim.cli.options import UsageError, positive
from parachute_sim.cli.output import strict_json, user_path
from parachute_sim.physics.model import OUTPUT_NAMES
from parachute_sim.physics.parameters import Parameters
from parachute_sim.recording.runs import RecordedRun, read_run


def add_arguments(parser) -> None:
    """Options of ``parachute-sim analyze``."""
    parser.add_argument("recording", help="MCAP file recorded by the node or by simulate --mcap")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plots", metavar="DIR", help="write PNG figures into DIR")
    parser.add_argument("--node", metavar="NAME", help="which node's topics, if several")
    parser.add_argument("--animate", metavar="OUT", help="write an animation: OUT.gif, or OUT.mp4 "
                        "(needs ffmpeg)")
    parser.add_argument("--fps", type=positive(1e3), default=10.0,
                        help="animation frames per second of video (default 10; a GIF at most 50)")
    parser.add_argument("--speed", type=positive(1e6), default=1.0,
                        help="simulation seconds per second of video (default 1)")


#: The parameters the animation takes from the recording's start event.
ANIMATION_PARAMETERS = ("altitude", "canopy_radius", "line_length")


def run_parameters(events: list) -> dict[str, float]:
    """Altitude, canopy radius and line length (m) of a run from its start event (the defaults for
    any it does not carry)."""
    defaults = Parameters.create()
    values = next((e["values"] for e in events if e["kind"] == "start"), {})
    return {name: float(values.get(name, getattr(defaults, name))) for name in ANIMATION_PARAMETERS}


def check_animation_output(path, fps: float) -> str:
    """The format (``'gif'``, ``'mp4'``) of ``--animate path``; an unknown extension, a GIF faster
    than it can play or an MP4 without ffmpeg on PATH raises :class:`UsageError`."""
    from parachute_sim.analysis.animation import output_format
    fmt = output_format(path, fps)
    if fmt == "mp4" and shutil.which("ffmpeg") is None:
        raise UsageError("--animate: MP4 needs ffmpeg, which is not installed (not found on PATH); "
                         "GIF works without it (--animate OUT.gif)")
    return fmt


def write_animation(path, fmt: str, recorded: RecordedRun, fps: float, speed: float) -> int:
    """Write the animation of ``recorded`` to ``path`` in the format ``fmt``; the frame count."""
    from parachute_sim.analysis.animation import frames, write_gif, write_mp4
    p = run_parameters(recorded.events)
    count_and_frames = frames(recorded.columns(), p["altitude"], p["canopy_radius"], p["line_length"],
                              fps=fps, speed=speed)
    with user_path("--animate", path):
        if fmt == "gif":
            return write_gif(path, count_and_frames, fps)
        return write_mp4(path, count_and_frames, fps, shutil.which("ffmpeg"))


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
    animation_format = check_animation_output(args.animate, args.fps) if args.animate else None
    summary, recorded = summarize_recording(args.recording, args.node)
    if recorded.truncated:
        print(f"parachute-sim: warning: {args.recording} is truncated (the writer did not finish "
              f"it); analysed up to t = {recorded.table[-1, 0]:.3f} s", file=sys.stderr)
    if args.plots:
        from parachute_sim.analysis.plots import run_figures
        with user_path("--plots", args.plots):
            paths = run_figures(recorded.columns(), args.plots, label=str(args.recording))
        summary["plots"] = [str(p) for p in paths]
    if args.animate:
        count = write_animation(args.animate, animation_format, recorded, args.fps, args.speed)
        summary["animation"] = {"path": str(args.animate), "frames": count, "fps": args.fps,
                                "speed": args.speed}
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
    if args.animate:
        print(f"wrote {args.animate} ({summary['animation']['frames']} frames at {args.fps:g} fps)")
    return 0

