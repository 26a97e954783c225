"""Figures in the style of the report (matplotlib, Agg backend; nothing is shown on screen).

Each figure function takes a run's output columns (a dict name -> array, see
:data:`~parachute_sim.physics.model.OUTPUT_NAMES`; :func:`trajectories` a dict label -> such a run,
:func:`period_and_damping` a dict label -> :class:`~parachute_sim.analysis.oscillations.Oscillations`)
and a file name, writes one PNG and returns its path; :func:`run_figures` writes the four figures of
one run into a folder and returns their paths. The spatial model's runs (the columns of
:data:`~parachute_sim.physics.spatial.OUTPUT_NAMES`) have :func:`ground_track`, :func:`coning_path`
and :func:`gamma_and_azimuth` (each a dict label -> run) and :func:`spatial_run_figures`.
Angles are drawn in degrees, the unit a reader of the report expects; every axis names its unit.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np

from parachute_sim.physics.files import replacing
from parachute_sim.physics.inflation import OPEN


def pyplot():
    """matplotlib.pyplot with the Agg backend (imported on first use)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


#: Resolution of the PNG figures (dots per inch): the default, and the one in force
#: (:func:`resolution`).
DEFAULT_DPI = 110
_dpi = [DEFAULT_DPI]


@contextlib.contextmanager
def resolution(dpi: float | None):
    """Within the block, figures are written at ``dpi`` dots per inch (None: the default, 110)."""
    previous = _dpi[0]
    _dpi[0] = DEFAULT_DPI if dpi is None else dpi
    try:
        yield
    finally:
        _dpi[0] = previous


def save_figure(fig, filename) -> Path:
    """Write ``fig`` as a PNG (110 dpi, or that of :func:`resolution`; whole or not at all), creating
    the folder, close it and return the path."""
    path = Path(filename)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with replacing(path) as tmp:
            fig.savefig(tmp, dpi=_dpi[0], format="png")
    finally:
        pyplot().close(fig)
    return path


def time_histories(run: dict, filename, title: str = "") -> Path:
    """Fig. 5: v, v_x, v_c; v_y, v_cy (m/s) and gamma, beta, alpha, beta_c, alpha_c (deg) against t (s)."""
    plt = pyplot()
    t = run["t"]
    fig, (ax0, ax1, ax2) = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for name, label in (("v", "v (load speed)"), ("v_x", "v_x (along axis)"),
                        ("v_c", "v_c (canopy speed)")):
        ax0.plot(t, run[name], label=label)
    ax0.set_ylabel("speed [m/s]")
    ax0.legend(loc="upper right", ncol=3, fontsize=8)
    ax0.grid(alpha=0.3)
    for name, label in (("v_y", "v_y (load, normal to axis)"),
                        ("v_cy", "v_cy (canopy, normal to axis)")):
        ax1.plot(t, run[name], label=label)
    ax1.set_ylabel("normal velocity [m/s]")
    ax1.legend(loc="upper right", ncol=2, fontsize=8)
    ax1.grid(alpha=0.3)
    for name, label in (("gamma", "gamma (axis)"), ("beta", "beta (load velocity)"),
                        ("alpha", "alpha (load)"), ("beta_c", "beta_c (canopy velocity)"),
                        ("alpha_c", "alpha_c (canopy)")):
        ax2.plot(t, np.degrees(run[name]), label=label)
    ax2.set_ylabel("angle [deg]")
    ax2.set_xlabel("time t [s]")
    ax2.legend(loc="upper right", ncol=3, fontsize=8)
    ax2.grid(alpha=0.3)
    fig.suptitle(title or "Time histories (report Fig. 5)")
    fig.tight_layout()
    return save_figure(fig, filename)


def phase_plane(run: dict, filename, title: str = "", mark_every: float = 1.0) -> Path:
    """Fig. 7: omega (deg/s) against gamma (deg), with a time mark every ``mark_every`` s."""
    plt = pyplot()
    t, g, w = run["t"], np.degrees(run["gamma"]), np.degrees(run["omega"])
    fig, ax = plt.subplots(figsize=(7, 6))
    ax.plot(g, w, lw=1)
    marks = np.searchsorted(t, np.arange(t[0], t[-1] + 1e-9, mark_every))
    marks = marks[marks < len(t)]
    ax.plot(g[marks], w[marks], "k.", ms=4, label=f"every {mark_every:g} s")
    for k in marks[:: max(1, int(round(5 / mark_every)))]:
        ax.annotate(f"{t[k]:.0f} s", (g[k], w[k]), fontsize=7, xytext=(3, 3),
                    textcoords="offset points")
    ax.axhline(0, color="0.6", lw=0.5)
    ax.axvline(0, color="0.6", lw=0.5)
    ax.set_xlabel("gamma [deg]")
    ax.set_ylabel("omega = d gamma/dt [deg/s]")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(title or "Phase plane (report Fig. 7)")
    fig.tight_layout()
    return save_figure(fig, filename)


def trajectories(runs: dict, filename, title: str = "", every: float = 1.0) -> Path:
    """Fig. 9: trajectories of load and canopy (y' horizontal, x' down) with the parachute drawn
    every ``every`` s. ``runs`` maps a label to a run's columns."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(runs), figsize=(3.2 * len(runs) + 1, 7), squeeze=False,
                             sharey=True)
    for ax, (label, run) in zip(axes[0], runs.items()):
        t = run["t"]
        ax.plot(run["y"], run["x"], lw=1, label="load")
        ax.plot(run["y_c"], run["x_c"], lw=1, label="canopy centre")
        idx = np.searchsorted(t, np.arange(t[0], t[-1] + 1e-9, every))
        idx = idx[idx < len(t)]
        for k in idx:
            ax.plot([run["y"][k], run["y_c"][k]], [run["x"][k], run["x_c"][k]], color="0.5", lw=0.5)
        ax.plot(run["y_c"][idx], run["x_c"][idx], "o", ms=3, mfc="none", color="C1")
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("y' (horizontal) [m]")
        half = max(15.0, 1.1 * float(np.max(np.abs(np.concatenate([run["y"], run["y_c"]])))))
        ax.set_xlim(-half, half)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("x' (down) [m]")
    axes[0][0].invert_yaxis()
    axes[0][0].legend(loc="lower left", fontsize=8)
    fig.suptitle(title or f"Trajectories (Fig. 9); parachute every {every:g} s;\n"
                 "horizontal scale exaggerated", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, filename)


def period_and_damping(series: dict, filename, title: str = "") -> Path:
    """Fig. 8 / 11: oscillation period T (s) and damping k (1/s) against the mean time t_m (s).

    ``series`` maps a label to an :class:`~parachute_sim.analysis.oscillations.Oscillations`.
    """
    plt = pyplot()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for label, osc in series.items():
        ax1.plot(osc.t_m, osc.period, "o-", ms=3, label=label)
        ax2.plot(osc.t_m, osc.damping, "o-", ms=3, label=label)
    ax1.set_ylabel("period T [s]")
    ax2.set_ylabel("damping k [1/s]")
    ax2.set_xlabel("mean time of the oscillation t_m [s]")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        if series:
            ax.legend(fontsize=8)
    if not series:
        ax1.text(0.5, 0.5, "no regular oscillation", ha="center", va="center", transform=ax1.transAxes)
    fig.suptitle(title or "Period and damping per oscillation (report Fig. 8)")
    fig.tight_layout()
    return save_figure(fig, filename)


def segment_series(segments: list, label: str) -> dict:
    """T and k of the regular segments of an analysis (its ``segments``, see
    :func:`parachute_sim.analysis.segments.summarize`), one series a segment, for
    :func:`period_and_damping`."""
    from parachute_sim.analysis.oscillations import Oscillations
    series = {}
    for s in segments:
        if s["oscillation"] != "regular":
            continue
        rows = {k: np.array([o[k] for o in s["oscillations"]], float)
                for k in ("t_m_s", "period_s", "damping_per_s", "amplitude_rad")}
        name = label if len(segments) == 1 else f"{label}, t = {s['t_start_s']:g}-{s['t_end_s']:g} s"
        series[name] = Oscillations(rows["t_m_s"], rows["period_s"], rows["damping_per_s"],
                                    rows["amplitude_rad"], np.array([]), np.array([]))
    return series


def run_figures(run: dict, out_dir, label: str = "run", segments: list | None = None) -> list[Path]:
    """The four figures of one run: time histories, phase plane, trajectory, T and k (of each
    regular segment of ``segments``, an analysis's list; None: of the whole run)."""
    from parachute_sim.analysis.oscillations import oscillations
    out_dir = Path(out_dir)
    series = ({label: oscillations(run["t"], run["gamma"])} if segments is None
              else segment_series(segments, label))
    paths = [time_histories(run, out_dir / "time_histories.png", f"Time histories: {label}"),
             phase_plane(run, out_dir / "phase_plane.png", f"Phase plane: {label}"),
             trajectories({label: run}, out_dir / "trajectory.png"),
             period_and_damping(series, out_dir / "period_damping.png")]
    return paths



# -- spatial runs: the columns of the spatial model's OUTPUT_NAMES --------------------------

def ground_track(runs: dict, filename, title: str = "", canopy: bool = True) -> Path:
    """The ground track: north against east (m) of the load (and, dotted, of the canopy centre;
    ``canopy`` False: a model without one apart from the load), equal scales, the start marked.
    ``runs`` maps a label to a spatial run's columns."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 6.5))
    for k, (label, run) in enumerate(runs.items()):
        ax.plot(run["east"], run["north"], lw=1, color=f"C{k}", label=f"{label}: load")
        if canopy:
            ax.plot(run["east_c"], run["north_c"], ":", lw=0.7, color=f"C{k}",
                    label=f"{label}: canopy centre")
        ax.plot(run["east"][:1], run["north"][:1], "o", ms=4, color=f"C{k}")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.legend(loc="upper right", fontsize=7)
    ax.grid(alpha=0.3)
    ax.set_title(title or "Ground track (seen from above; o: start)", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, filename)


def coning_path(runs: dict, filename, title: str = "") -> Path:
    """The coning plot: the tip of the unit body axis seen from above, (sin gamma cos azimuth,
    sin gamma sin azimuth) (1, from the quaternion), with circles of constant gamma every 5 deg; one
    panel per run, on the same scale. ``runs`` maps a label to a spatial run's columns."""
    from parachute_sim.analysis.coning import axis_tip
    plt = pyplot()
    fig, axes = plt.subplots(1, len(runs), figsize=(5.2 * len(runs) + 0.5, 5.6), squeeze=False)
    largest = max(float(np.max(run["gamma"])) for run in runs.values())
    half = 1.1 * np.sin(min(largest, 0.5 * np.pi))
    phi = np.linspace(0.0, 2.0 * np.pi, 181)
    for ax, (label, run) in zip(axes[0], runs.items()):
        east, north = axis_tip(run)
        ax.plot(east, north, lw=0.8)
        ax.plot(east[:1], north[:1], "o", ms=4, color="C0")
        for g in np.radians(np.arange(5.0, np.degrees(largest) + 5.0, 5.0)):
            ax.plot(np.sin(g) * np.cos(phi), np.sin(g) * np.sin(phi), color="0.7", lw=0.5)
            corner = np.sin(g) * np.sqrt(0.5)          # the circle at 45 deg
            ax.annotate(f"{np.degrees(g):.0f} deg", (corner, corner), fontsize=7, color="0.4")
        ax.plot([0], [0], "k+")
        ax.set_xlim(-half, half)
        ax.set_ylim(-half, half)
        ax.set_aspect("equal")
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("east part of e3: sin gamma cos azimuth [1]")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("north part of e3: sin gamma sin azimuth [1]")
    fig.suptitle(title or "Coning: the axis tip seen from above (grey: gamma every 5 deg; o: start)",
                 fontsize=10)
    fig.tight_layout()
    return save_figure(fig, filename)


def gamma_and_azimuth(runs: dict, filename, title: str = "") -> Path:
    """gamma (deg) and the azimuth of the axis (deg, counter-clockwise from east, unwrapped) against
    t (s). ``runs`` maps a label to a spatial run's columns."""
    from parachute_sim.analysis.coning import unwrapped_azimuth
    plt = pyplot()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for label, run in runs.items():
        ax1.plot(run["t"], np.degrees(run["gamma"]), lw=1, label=label)
        ax2.plot(run["t"], np.degrees(unwrapped_azimuth(run)), lw=1, label=label)
    ax1.set_ylabel("gamma (axis from vertical) [deg]")
    ax2.set_ylabel("azimuth of the tilt (unwrapped) [deg]")
    ax2.set_xlabel("time t [s]")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=7)
    fig.suptitle(title or "Axis angle from the vertical and direction of its tilt", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, filename)


def spatial_run_figures(run: dict, out_dir, label: str = "run", segments: list | None = None) -> list[Path]:
    """The four figures of one spatial run: ground track, coning plot, gamma and azimuth against
    time, T and k per oscillation of the swing angle (of each regular segment of ``segments``, an
    analysis's list; None: of the whole run, :func:`~parachute_sim.analysis.coning.swing_oscillations`)."""
    from parachute_sim.analysis.coning import swing_oscillations
    out_dir = Path(out_dir)
    runs = {label: run}
    series = ({label: swing_oscillations(run)} if segments is None
              else segment_series(segments, label))
    return [ground_track(runs, out_dir / "ground_track.png", f"Ground track: {label}"),
            coning_path(runs, out_dir / "coning.png"),
            gamma_and_azimuth(runs, out_dir / "gamma_azimuth.png", f"gamma and azimuth: {label}"),
            period_and_damping(series, out_dir / "period_damping.png",
                               "Period and damping per oscillation of the swing angle")]


def drop_histories(run: dict, filename, title: str = "") -> Path:
    """A drop's drag area (m^2), line tension (kN) and speed (m/s) against t (s), its phases
    shaded and named, from release to twice the time of full open plus 5 s."""
    from parachute_sim.physics.inflation import PHASE_NAMES
    plt = pyplot()
    t, phase = run["t"], run["phase"]
    speed = np.sqrt(run["v_east"] ** 2 + run["v_north"] ** 2 + run["v_up"] ** 2)
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for ax, values, label in zip(axes, (run["drag_area"], run["line_tension"] / 1000.0, speed),
                                 ("drag area [m^2]", "line tension [kN]", "speed [m/s]"),
                                 strict=True):
        ax.plot(t, values, color="C0")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    from matplotlib.patches import Patch
    bounds = np.r_[0, np.flatnonzero(np.diff(phase) != 0) + 1, len(t) - 1]
    shown = {}
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        color = f"C{int(phase[lo]) + 1}"
        for ax in axes:
            ax.axvspan(t[lo], t[hi], color=color, alpha=0.15, lw=0)
        shown.setdefault(PHASE_NAMES[int(phase[lo])], color)
    axes[0].legend(handles=[Patch(color=c, alpha=0.3, label=n) for n, c in shown.items()],
                   loc="upper right", fontsize=8, ncol=len(shown))
    opened = np.flatnonzero(phase >= OPEN)
    if len(opened):                              # the opening, and as long again of the descent
        axes[-1].set_xlim(t[0], min(t[-1], 2.0 * t[opened[0]] + 5.0))
    axes[-1].set_xlabel("time t [s]")
    fig.suptitle(title or "The drop: drag area, line tension and speed")
    fig.tight_layout()
    return save_figure(fig, filename)


def descent_figures(run: dict, out_dir, label: str = "run", segments: list | None = None) -> list[Path]:
    """The figures of one run of a model without swing: its ground track (``segments``: unused, a
    run without swing has none) and, for a drop from release, drop.png (:func:`drop_histories`)."""
    out = [ground_track({label: run}, Path(out_dir) / "ground_track.png", f"Ground track: {label}",
                        canopy=False)]
    if "phase" in run and np.any(run["phase"] < OPEN):
        out.append(drop_histories(run, Path(out_dir) / "drop.png", f"The drop: {label}"))
    return out
