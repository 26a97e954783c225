"""``parachute-sim analyze RUN [--json] [--plots DIR] [--node NAME] [--animate OUT.gif|OUT.mp4
[--fps N] [--speed X]]``: the report's figures and an animation from a recording, or the analysis of a
table that ``simulate --csv`` wrote.

``RUN`` is an MCAP recording (:func:`parachute_sim.recording.runs.read_run`) or a CSV with the
planar model's 18 columns or the spatial model's 24 (told apart by the header). A planar run is
summarised per segment between resets and kicks by :func:`parachute_sim.analysis.segments.summarize`
(docs/analysis.md), a spatial one by
:func:`parachute_sim.analysis.coning.summarize_spatial`. ``--plots DIR`` writes the run's figures
(:mod:`parachute_sim.analysis.plots`), ``--animate OUT`` draws the planar parachute frame by frame
(:mod:`parachute_sim.analysis.animation`), ``--json`` prints the same as one JSON object (keys carry
their units: *_s, *_rad, *_deg, *_mps, *_per_s, *_m). See docs/cli.md and docs/spatial.md.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import warnings

import numpy as np

from parachute_sim.analysis import coning
from parachute_sim.analysis.descent import run_figures_of, summarize_run
from parachute_sim.cli.options import UsageError, positive
from parachute_sim.cli.output import check_folder, distinct_files, strict_json, user_path
from parachute_sim.physics import registry
from parachute_sim.physics.parameters import Parameters
from parachute_sim.recording.runs import RecordedRun, read_run


def add_arguments(parser) -> None:
    """Options of ``parachute-sim analyze``."""
    parser.add_argument("recording", help="MCAP file recorded by the node or by simulate --mcap, or a "
                        "CSV file written by simulate --csv (planar or spatial)")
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
    return write_run_animation(path, fmt, recorded.columns(), recorded.events, fps, speed)


def write_run_animation(path, fmt: str, run: dict, events: list, fps: float, speed: float) -> int:
    """Write the animation of the planar run ``run`` (its columns) to ``path`` in the format ``fmt``,
    the parameters from its ``events`` (:func:`run_parameters`); the frame count."""
    from parachute_sim.analysis.animation import frames, write_gif, write_mp4
    p = run_parameters(events)
    count_and_frames = frames(run, p["altitude"], p["canopy_radius"], p["line_length"],
                              fps=fps, speed=speed)
    with user_path("--animate", path):
        if fmt == "gif":
            return write_gif(path, count_and_frames, fps)
        return write_mp4(path, count_and_frames, fps, shutil.which("ffmpeg"))


def summarize_recording(path, node_name=None) -> tuple[dict, RecordedRun]:
    """The summary (:func:`~parachute_sim.analysis.descent.summarize_run`, with the source, the state
    topic, whether the file is truncated and the message count of each topic) and the run of the
    recording ``path``."""
    recorded = read_run(path, node_name)
    summary = summarize_run(recorded.table, recorded.output_names, recorded.events)
    summary.update({"source": str(path), "state_topic": recorded.state_topic,
                    "truncated": recorded.truncated, "message_counts": recorded.topics})
    return summary, recorded


#: The first bytes of an MCAP file.
MCAP_MAGIC = b"\x89MCAP"


def csv_header(path) -> list[str] | None:
    """The column names of ``path`` when it is a file whose first line is a CSV header starting with
    ``t`` (the output of ``simulate --csv``), else None (a recording, or no such file)."""
    try:
        with open(path, "rb") as f:
            first = f.readline(4096)
    except OSError:
        return None
    if first.startswith(MCAP_MAGIC) or not first.startswith(b"t,"):
        return None
    return first.decode("utf-8", "replace").strip().split(",")


def read_csv_run(path, header: list[str]) -> tuple[tuple, np.ndarray]:
    """(column names, table) of a CSV run with a registered model's header; another header, no
    rows or a value that is not a number raise :class:`UsageError`."""
    names = tuple(header)
    kind = registry.kind_of_columns(names)
    if kind is None:
        headers = " or ".join(f"the {k.name} model's ({','.join(k.output_names[:4])},...)"
                              for k in registry.kinds())
        raise UsageError(f"{path}: not a run table: its header must be {headers}, as simulate "
                         "--csv writes them")
    known = {names: kind.name}
    with user_path("RUN", path, "read"):
        try:
            with warnings.catch_warnings():      # no rows: told below
                warnings.simplefilter("ignore", UserWarning)
                table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        except ValueError as exc:
            what = ("a row does not have the header's values" if "number of columns" in str(exc)
                    else "a value is not a number")
            raise UsageError(f"{path}: {what} in the {known[names]} run table ({exc}); expected "
                             f"{len(names)} numbers a row") from None
    if table.shape[0] == 0 or table.shape[1] != len(names):
        raise UsageError(f"{path}: the {known[names]} run table has no rows of {len(names)} values")
    return names, table


def summarize_csv(path, header: list[str]) -> tuple[dict, dict]:
    """The summary (as :func:`summarize_recording`'s, with the source and ``format`` 'csv') and the
    columns of the CSV run ``path``."""
    names, table = read_csv_run(path, header)
    summary = summarize_run(table, names)
    summary.update({"source": str(path), "format": "csv"})
    return summary, {n: table[:, i] for i, n in enumerate(names)}


def print_oscillations(oscillation_rows: list) -> None:
    """A per-oscillation table (t_m, T, k, amplitude), one row an oscillation."""
    print("   t_m [s]    T [s]   k [1/s]  amplitude [rad]")
    for o in oscillation_rows:
        print(f"  {o['t_m_s']:8.2f} {o['period_s']:8.3f} {o['damping_per_s']:9.4f} "
              f"{o['amplitude_rad']:12.4f}")


#: How the text output names a segment's ``oscillation``.
MOTION = {"regular": "regular oscillation", "irregular": "irregular swing",
          "none": "no full oscillation"}


def print_segments(summary: dict, angle: str) -> None:
    """Each segment of a summary: its span, what began it, whether it oscillates regularly, and
    its oscillation table (regular) or RMS and peak swing and why (irregular)."""
    segments = summary["segments"]
    print(f"segments (between resets and kicks): {len(segments)}")
    for s in segments:
        began = s["began_with"] + (f" ({s['event']})" if s["event"] else "")
        linear = ("" if s["linear_period_s"] is None
                  else f", linear period {s['linear_period_s']:.3f} s")
        print(f"segment t = {s['t_start_s']:.3f} to {s['t_end_s']:.3f} s, began with {began}: "
              f"{MOTION[s['oscillation']]}{linear}; RMS gamma {s['rms_gamma_rad']:.4f} rad, "
              f"peak |gamma| {s['max_abs_gamma_rad']:.4f} rad")
        if s["oscillation"] == "regular":
            print(f"oscillations of {angle}:")
            print_oscillations(s["oscillations"])
        else:
            for reason in s["reasons"]:
                print(f"  {reason}")
        print(f"  drift {s['drift_velocity_mps']:.4f} m/s, descent {s['descent_speed_mps']:.4f} m/s")


def print_frequency_ratio(summary: dict) -> None:
    """The velocity to angle frequency ratio's line (the report finds 2), or why there is none."""
    ratio = summary["velocity_to_angle_frequency_ratio"]
    if math.isfinite(ratio):
        print(f"velocity / angle frequency ratio: {ratio:.3f}")
    else:
        print("velocity / angle frequency ratio: none (no regular segment with two maxima of gamma "
              "and of the speed)")


def print_spatial(summary: dict) -> None:
    """The text output of a spatial run's summary after its oscillation table."""
    print(f"swing direction: {np.degrees(summary['swing_direction_rad']):.1f} deg counter-clockwise "
          "from east")
    print_frequency_ratio(summary)
    print(f"max gamma = {summary['gamma_max_rad']:.4f} rad, max alpha_c = "
          f"{summary['alpha_c_max_rad']:.4f} rad")
    print(f"mean horizontal drift velocity: {summary['drift_velocity_mps']:.4f} m/s (east "
          f"{summary['drift_east_mps']:.4f}, north {summary['drift_north_mps']:.4f})")
    g = summary["ground_track"]
    print(f"ground track: ends at east {g['east_end_m']:.2f} m, north {g['north_end_m']:.2f} m, "
          f"{g['distance_m']:.2f} m from the start; {g['path_length_m']:.2f} m over the ground")
    print(coning.describe(summary["coning"]))
    td = summary["touchdown"]
    if td:
        print(f"touchdown at t = {td['t_s']:.3f} s at east {td['east_m']:.2f} m, north "
              f"{td['north_m']:.2f} m: v = ({td['v_east_mps']:.3f}, {td['v_north_mps']:.3f}, "
              f"{td['v_up_mps']:.3f}) m/s (east, north, up)")


def print_phases(summary: dict) -> None:
    """The phases of a drop and its opening (a summary with ``phases``)."""
    print("phases:")
    for p in summary["phases"]:
        print(f"  {p['phase']:<13s} t = {p['start_s']:8.3f} to {p['end_s']:8.3f} s "
              f"({p['duration_s']:7.3f} s): altitude lost {p['altitude_lost_m']:8.2f} m, peak "
              f"deceleration {p['peak_deceleration_g']:6.2f} g, peak line tension "
              f"{p['peak_line_tension_N']:10.1f} N")
    o = summary["opening"]
    where = f"{o['below_release_at_full_open_m']:.2f} m below the release"
    if math.isfinite(o["altitude_at_full_open_m"]):
        where += f", at {o['altitude_at_full_open_m']:.2f} m"
    print(f"opening: force {o['opening_force_N']:.1f} N, shock factor "
          f"{o['opening_shock_factor']:.4f}, full open {where}")


def print_descent(summary: dict) -> None:
    """The text output of the summary of a run without swing."""
    if "phases" in summary:
        print_phases(summary)
    print(f"oscillations: {summary['swing']}")
    print(f"mean horizontal drift velocity{' (open canopy)' if 'phases' in summary else ''}: "
          f"{summary['drift_velocity_mps']:.4f} m/s (east {summary['drift_east_mps']:.4f}, north "
          f"{summary['drift_north_mps']:.4f}); descent rate {summary['descent_rate_mps']:.4f} m/s "
          "at the end")
    g = summary["ground_track"]
    print(f"ground track: ends at east {g['east_end_m']:.2f} m, north {g['north_end_m']:.2f} m, "
          f"{g['distance_m']:.2f} m from the start")
    td = summary["touchdown"]
    if td:
        print(f"touchdown at t = {td['t_s']:.3f} s at east {td['east_m']:.2f} m, north "
              f"{td['north_m']:.2f} m: v = ({td['v_east_mps']:.3f}, {td['v_north_mps']:.3f}, "
              f"{td['v_up_mps']:.3f}) m/s (east, north, up)")


def print_summary(summary: dict, analysis) -> None:
    """The text output of a summary after its header line, by what the model's analysis reads
    (:class:`~parachute_sim.physics.registry.AnalysisColumns`)."""
    if analysis.swing is None:
        print_descent(summary)
        return
    print_segments(summary, "the swing angle (gamma signed in its swing plane)" if analysis.in_space
                   else "gamma")
    (print_spatial if analysis.in_space else print_planar)(summary)


def print_planar(summary: dict) -> None:
    """The text output of a planar run's summary after its oscillation table."""
    print_frequency_ratio(summary)
    print(f"max |beta| = {summary['beta_max_rad']:.4f} rad, max |beta_c| = "
          f"{summary['beta_c_max_rad']:.4f} rad, ratio {summary['beta_c_to_beta_ratio']:.3f}")
    print(f"mean lateral drift velocity: {summary['drift_velocity_mps']:.4f} m/s, mean descent speed "
          f"{summary['descent_speed_mps']:.4f} m/s (over the segments' whole oscillations)")
    td = summary["touchdown"]
    if td:
        print(f"touchdown at t = {td['t_s']:.3f} s: v = {td['v_mps']:.3f} m/s "
              f"(v_x = {td['v_x_mps']:.3f}, v_y = {td['v_y_mps']:.3f})")


def run(args) -> int:
    """``parachute-sim analyze``: print the summary (or one JSON object), write the figures; exit
    status. A recording that cannot be used raises
    :class:`~parachute_sim.recording.reader.RecordingReadError` (exit status 2), a CSV that is not a
    run table :class:`UsageError`."""
    animation_format = check_animation_output(args.animate, args.fps) if args.animate else None
    distinct_files({"the recording": args.recording}, {"--animate": args.animate})
    check_folder("--plots", args.plots)
    header = csv_header(args.recording)
    if header is None and os.path.isfile(args.recording) and os.path.getsize(args.recording) == 0:
        raise UsageError(f"{args.recording}: the file is empty; expected an MCAP recording or a run "
                         "table as simulate --csv writes it")
    truncated = False
    if header is not None:
        summary, run_columns = summarize_csv(args.recording, header)
        events = []
    else:
        summary, recorded = summarize_recording(args.recording, args.node)
        run_columns, events, truncated = recorded.columns(), recorded.events, recorded.truncated
        if truncated:
            print(f"parachute-sim: warning: {args.recording} is truncated (the writer did not finish "
                  f"it); analysed up to t = {recorded.table[-1, 0]:.3f} s", file=sys.stderr)
    names = tuple(run_columns)
    analysis = registry.kind_of_columns(names).analysis
    if args.animate and analysis.in_space:
        raise UsageError(f"--animate: the animation draws the planar model; a "
                         f"{registry.kind_of_columns(names).name} run has --plots (ground track) "
                         "instead")
    if args.plots:
        figures = run_figures_of(registry.kind_of_columns(names).name)
        with user_path("--plots", args.plots):
            paths = figures(run_columns, args.plots, label=str(args.recording),
                            segments=summary.get("segments"))
        summary["plots"] = [str(p) for p in paths]
    if args.animate:
        count = write_run_animation(args.animate, animation_format, run_columns, events, args.fps,
                                    args.speed)
        summary["animation"] = {"path": str(args.animate), "frames": count, "fps": args.fps,
                                "speed": args.speed}
    if args.json:
        print(json.dumps(strict_json(summary), indent=2))
        return 0
    kind = "table" if header is not None else "recording"
    print(f"{kind} {summary['source']}: {summary['samples']} states over "
          f"{summary['duration_s']:.2f} s" + (" (truncated)" if truncated else ""))
    print_summary(summary, analysis)
    print(f"events: {len(summary['events'])}")
    for e in summary["events"]:
        message = e["message"].removeprefix(f"{e['kind']}: ")     # not "refused: refused: ..."
        print(f"  t = {e['t_s']:10.3f} s  {e['level']:5s} {e['kind']}: {message}")
    for p in summary.get("plots", []):
        print(f"wrote {p}")
    if args.animate:
        print(f"wrote {args.animate} ({summary['animation']['frames']} frames at {args.fps:g} fps)")
    return 0
