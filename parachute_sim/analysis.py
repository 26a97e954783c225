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
