"""Analysis of a run: period and damping per oscillation, and the other figures of the report.

Definitions (report Sections 4, Fig. 7, 8, 11): the oscillation between two successive maxima
gamma_n and gamma_n+1 of gamma(t) has the period T = t_n+1 - t_n, the damping
k = ln(gamma_n / gamma_n+1) / T (1/s) and is referred to its mean time t_m = (t_n + t_n+1) / 2;
its amplitude is (gamma_n + gamma_n+1) / 2. Maxima are located to sub-sample accuracy by a parabola
through the three samples around each discrete maximum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Oscillations:
    """Per-oscillation figures; arrays of equal length, one entry per oscillation."""

    t_m: np.ndarray        # s, mean time
    period: np.ndarray     # s, T
    damping: np.ndarray    # 1/s, k
    amplitude: np.ndarray  # rad, mean of the two maxima
    peak_times: np.ndarray   # s, times of the maxima
    peak_values: np.ndarray  # rad, gamma at the maxima

    def __len__(self):
        return len(self.period)


def local_maxima(t, y, min_value: float = 0.0):
    """Times and values of the strict local maxima of samples ``y(t)`` above ``min_value``,
    refined by parabolic interpolation."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if len(y) < 3:
        return np.array([]), np.array([])
    i = np.where((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:]) & (y[1:-1] > min_value))[0] + 1
    y0, y1, y2 = y[i - 1], y[i], y[i + 1]
    h = t[i + 1] - t[i]
    denom = y0 - 2 * y1 + y2
    with np.errstate(divide="ignore", invalid="ignore"):
        offset = np.where(denom != 0, 0.5 * (y0 - y2) / denom, 0.0)
    offset = np.clip(offset, -1.0, 1.0)
    peak_t = t[i] + offset * h
    peak_y = y1 - 0.25 * (y0 - y2) * offset
    return peak_t, peak_y


def oscillations(t, gamma) -> Oscillations:
    """Period T, damping k, mean time t_m and amplitude of each oscillation of ``gamma(t)``."""
    pt, pv = local_maxima(t, gamma)
    T = np.diff(pt)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.log(pv[:-1] / pv[1:]) / T
    return Oscillations(t_m=0.5 * (pt[:-1] + pt[1:]), period=T, damping=k,
                        amplitude=0.5 * (pv[:-1] + pv[1:]), peak_times=pt, peak_values=pv)


def frequency_ratio(t, v, gamma) -> float:
    """Ratio of the oscillation frequency of the speed v to that of gamma (the report finds 2).

    Both from the mean interval between maxima, v's taken over the span of gamma's maxima.
    """
    pt, _ = local_maxima(t, gamma)
    vt, _ = local_maxima(t, v, min_value=-np.inf)
    if len(pt) < 2:
        return float("nan")
    vt = vt[(vt >= pt[0]) & (vt <= pt[-1])]
    if len(vt) < 2:
        return float("nan")
    return float(np.mean(np.diff(pt)) / np.mean(np.diff(vt)))


def summarize(table, names, events=()) -> dict:
    """The report's figures of one run from its 16-column output table (see OUTPUT_NAMES).

    Keys carry their units. ``events`` is a sequence of dicts (t_s, kind, level, message, values).
    """
    col = {n: np.asarray(table)[:, i] for i, n in enumerate(names)}
    t, gamma = col["t"], col["gamma"]
    osc = oscillations(t, gamma)
    pt = osc.peak_times
    if len(pt) >= 2:                          # drift over whole oscillations
        i0, i1 = np.searchsorted(t, [pt[0], pt[-1]])
        i1 = min(i1, len(t) - 1)
    else:
        i0, i1 = 0, len(t) - 1
    span = t[i1] - t[i0]
    drift = float((col["y"][i1] - col["y"][i0]) / span) if span > 0 else float("nan")
    beta_max = float(np.max(np.abs(col["beta"])))
    beta_c_max = float(np.max(np.abs(col["beta_c"])))
    touchdown = None
    for e in events:
        if e.get("kind") == "ground_contact":
            k = int(np.searchsorted(t, e["t_s"] - 1e-9))
            k = min(k, len(t) - 1)
            touchdown = {"t_s": float(t[k]), "v_mps": float(col["v"][k]),
                         "v_x_mps": float(col["v_x"][k]), "v_y_mps": float(col["v_y"][k]),
                         "y_m": float(col["y"][k])}
    return {
        "duration_s": float(t[-1] - t[0]) if len(t) else 0.0,
        "samples": int(len(t)),
        "oscillations": [
            {"t_m_s": float(a), "period_s": float(b), "damping_per_s": float(c),
             "amplitude_rad": float(d)}
            for a, b, c, d in zip(osc.t_m, osc.period, osc.damping, osc.amplitude)],
        "velocity_to_angle_frequency_ratio": float(frequency_ratio(t, col["v"], gamma)),
        "beta_max_rad": beta_max,
        "beta_c_max_rad": beta_c_max,
        "beta_c_to_beta_ratio": beta_c_max / beta_max if beta_max > 0 else float("nan"),
        "drift_velocity_mps": drift,
        "touchdown": touchdown,
        "events": list(events),
    }
