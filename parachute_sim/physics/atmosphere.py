"""ICAO standard atmosphere (ISA), density as a function of altitude, 0 to 20 km.

Geometric altitude in, converted to geopotential altitude H = r0 h / (r0 + h); troposphere (lapse
rate 6.5 K/km up to 11 km) and the isothermal lower stratosphere (216.65 K, 11 to 20 km).
Reference: ICAO Doc 7488, Manual of the ICAO Standard Atmosphere.
"""

from __future__ import annotations

import math

import numpy as np

T0 = 288.15          # K, sea-level temperature
P0 = 101325.0        # Pa, sea-level pressure
LAPSE = 0.0065       # K/m, troposphere lapse rate
R_AIR = 287.05287    # J/(kg K), specific gas constant of dry air
G0 = 9.80665         # m/s^2, standard gravity (defines geopotential altitude)
H_TROPOPAUSE = 11000.0
H_MAX = 20000.0
R_EARTH = 6356766.0  # m, Earth radius used by the ISA for geopotential altitude
T11 = T0 - LAPSE * H_TROPOPAUSE
_EXP = G0 / (R_AIR * LAPSE)
P11 = P0 * (T11 / T0) ** _EXP


def isa_density(altitude):
    """Air density in kg/m^3 at geometric ``altitude`` in m (float or array), 0 <= h <= 20000.

    Below 0 m the troposphere formula is continued; above 20 km the isothermal layer is continued
    (the parameter ranges keep the model inside 0-20 km).
    """
    h = np.asarray(altitude, float)
    h = R_EARTH * h / (R_EARTH + h)
    t_tropo = T0 - LAPSE * np.minimum(h, H_TROPOPAUSE)
    p_tropo = P0 * (t_tropo / T0) ** _EXP
    p_strat = P11 * np.exp(-G0 * (h - H_TROPOPAUSE) / (R_AIR * T11))
    rho = np.where(h <= H_TROPOPAUSE, p_tropo / (R_AIR * t_tropo), p_strat / (R_AIR * T11))
    return float(rho) if np.ndim(rho) == 0 else rho


def isa_density_scalar(altitude: float) -> float:
    """Same as :func:`isa_density` for one float, without numpy overhead (used in the derivative)."""
    altitude = R_EARTH * altitude / (R_EARTH + altitude)
    if altitude <= H_TROPOPAUSE:
        t = T0 - LAPSE * altitude
        return P0 * (t / T0) ** _EXP / (R_AIR * t)
    return P11 * math.exp(-G0 * (altitude - H_TROPOPAUSE) / (R_AIR * T11)) / (R_AIR * T11)
