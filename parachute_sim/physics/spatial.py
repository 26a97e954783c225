"""The spatial model: the report's parachute-load system in three dimensions.

The same rigid system as the planar model (:mod:`~parachute_sim.physics.equations`), free in space:
the load point L (mass m_l), the canopy centre C = L + s e3 with the apparent mass m_c and the
apparent inertia m_c diag(i_c^2, i_c^2, i_a^2) about C, the aerodynamic force and moment at C on the
canopy's velocity relative to the air at the total angle of attack alpha_c in [0, pi]. World frame
ENU; the attitude a unit quaternion (x, y, z, w), body to world, renormalised after every step. The
state is :data:`STATE_NAMES` (earth-frame position and velocity of the load, the quaternion, the
world angular velocity), the output row :data:`OUTPUT_NAMES`. :class:`SpatialModel` implements the
model interface; :func:`canopy_air` and :func:`motion` are the derivative (Newton-Euler about L),
:func:`output_row` the row, :func:`wind_axes` the wind's heading, :class:`SpatialAirState` the run's
air (the planar samples plus the lateral turbulence). The derivation is in docs/physics.md.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from parachute_sim.physics.air import AirState
from parachute_sim.physics.atmosphere import isa_density_scalar
from parachute_sim.physics.drop import DROP_PARAMETERS
from parachute_sim.physics.equations import HALF_PI, MAX_OMEGA, MAX_SPEED
from parachute_sim.physics.model import Kick, Model, ParachuteModel
from parachute_sim.physics.parameters import RHO0
from parachute_sim.physics.registry import SPACE_AXES, AnalysisColumns, ModelKind, register
from parachute_sim.physics.turbulence import DrydenLateral, advance_to_kernel, lateral_advance_to_kernel
from parachute_sim.physics.wind import NO_GUSTS, air_velocity_scalar

sqrt, atan2, sin, cos = math.sqrt, math.atan2, math.sin, math.cos

#: Integrated state, in this order: the load's position relative to its start (m: east, north,
#: depth below the start), its earth-frame velocity (m/s, ENU), the attitude quaternion (body to
#: world, x, y, z, w) and the angular velocity in the world frame (rad/s).
STATE_NAMES = ("east", "north", "depth", "v_east", "v_north", "v_up",
               "q_x", "q_y", "q_z", "q_w", "omega_x", "omega_y", "omega_z")
DEPTH = 2

#: The output row (the CSV columns of ``simulate -p model=spatial``).
OUTPUT_NAMES = ("t", "east", "north", "up", "v_east", "v_north", "v_up", "q_x", "q_y", "q_z", "q_w",
                "omega_x", "omega_y", "omega_z", "gamma", "azimuth", "alpha_c", "v_c",
                "east_c", "north_c", "up_c", "w_east", "w_north", "w_up")
#: Units of :data:`OUTPUT_NAMES`.
OUTPUT_UNITS = {"t": "s", "east": "m", "north": "m", "up": "m", "v_east": "m/s", "v_north": "m/s",
                "v_up": "m/s", "q_x": "1", "q_y": "1", "q_z": "1", "q_w": "1", "omega_x": "rad/s",
                "omega_y": "rad/s", "omega_z": "rad/s", "gamma": "rad", "azimuth": "rad",
                "alpha_c": "rad", "v_c": "m/s", "east_c": "m", "north_c": "m", "up_c": "m",
                "w_east": "m/s", "w_north": "m/s", "w_up": "m/s"}
#: Index of each output column by name.
COL = {name: i for i, name in enumerate(OUTPUT_NAMES)}

#: The still-air turbulence arguments of the spatial model: (t0, dt, u0, u1, w0, w1, v0, v1), the
#: planar model's six (:data:`~parachute_sim.physics.air.NO_TURBULENCE`) and the lateral v0, v1.
NO_TURBULENCE = (0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
_QUARTERS = ((0.0, 1.0), (1.0, 0.0), (0.0, -1.0), (-1.0, 0.0))


def wind_axes(direction_deg: float) -> tuple:
    """((east, north) of the heading, (east, north) of the lateral axis): the unit vectors of the
    wind blowing toward ``direction_deg`` (degrees clockwise from north: east = sin psi, north =
    cos psi) and of up x heading (90 deg counter-clockwise from it). Exact for multiples of 90 deg
    (90: toward east, (1, 0) and (0, 1))."""
    quarter, rest = divmod(float(direction_deg), 90.0)
    if rest == 0.0:
        e, n = _QUARTERS[int(quarter) % 4]
    else:
        psi = math.radians(direction_deg)
        e, n = sin(psi), cos(psi)
    return (e, n), (-n, e)


def air_at(t, h, steady, gusts, turbulence, heading, lateral) -> tuple:
    """(w_east, w_north, w_up, Dw_east/Dt, Dw_north/Dt, Dw_up/Dt) in m/s and m/s^2 at time ``t``
    (s) and canopy height ``h`` (m): the planar air (steady wind, gust table, the turbulence
    interval's u and w) along ``heading``, plus the interval's lateral v along ``lateral``
    (:func:`wind_axes`); ``turbulence`` = (t0, dt, u0, u1, w0, w1, v0, v1)."""
    t0, dt, u0, u1, w0, w1, v0, v1 = turbulence
    w_h, w_up, dw_h, dw_up = air_velocity_scalar(t, h, steady[0], steady[1], steady[2], steady[3],
                                                 steady[4], gusts, t0, dt, u0, u1, w0, w1)
    dv = (v1 - v0) / dt
    v = v0 + (t - t0) * dv
    return (w_h * heading[0] + v * lateral[0], w_h * heading[1] + v * lateral[1], w_up,
            dw_h * heading[0] + dv * lateral[0], dw_h * heading[1] + dv * lateral[1], dw_up)


def body_axis(qx, qy, qz, qw):
    """e3, the body +z axis in the world frame, of the unit quaternion (x, y, z, w) (body to world)."""
    return (2.0 * (qx * qz + qw * qy), 2.0 * (qy * qz - qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy))


def to_body(qx, qy, qz, qw, x, y, z):
    """The world vector (x, y, z) in body axes: R^T v for the unit quaternion (x, y, z, w)."""
    # v' = v + 2 w (v x q) ... with the conjugate (-q, w): t = 2 (v x q_vec), v' = v + w t + t x q_vec
    tx, ty, tz = 2.0 * (y * qz - z * qy), 2.0 * (z * qx - x * qz), 2.0 * (x * qy - y * qx)
    return (x + qw * tx + (ty * qz - tz * qy), y + qw * ty + (tz * qx - tx * qz),
            z + qw * tz + (tx * qy - ty * qx))


def to_world(qx, qy, qz, qw, x, y, z):
    """The body vector (x, y, z) in the world frame: R v for the unit quaternion (x, y, z, w)."""
    return to_body(-qx, -qy, -qz, qw, x, y, z)


def deflection(gamma, azimuth):
    """The unit quaternion (x, y, z, w) that tilts the vertical axis by ``gamma`` (rad) toward the
    horizontal direction ``azimuth`` (rad, counter-clockwise from east): a rotation about the
    horizontal axis (-sin azimuth, cos azimuth, 0)."""
    h = 0.5 * gamma
    return (-sin(azimuth) * sin(h), cos(azimuth) * sin(h), 0.0, cos(h))


def kinematics(state, s):
    """The canopy's kinematics of a state: (unit quaternion, e3, r = s e3 (m), v_C (m/s), omega
    (rad/s)); the quaternion is renormalised."""
    (_, _, _, ve, vn, vu, qx, qy, qz, qw, wx, wy, wz) = state
    n = 1.0 / sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    qx, qy, qz, qw = qx * n, qy * n, qz * n, qw * n
    e3 = body_axis(qx, qy, qz, qw)
    rx, ry, rz = s * e3[0], s * e3[1], s * e3[2]
    v_c = (ve + wy * rz - wz * ry, vn + wz * rx - wx * rz, vu + wx * ry - wy * rx)
    return (qx, qy, qz, qw), e3, (rx, ry, rz), v_c, (wx, wy, wz)


def angle_of_attack(ux, uy, uz, e3):
    """(alpha_c (rad, in [0, pi]), |u| (m/s), u x e3, |u x e3|) for the canopy's velocity relative
    to the air u and the body axis e3: alpha_c is the angle between u and e_x = -e3."""
    px, py, pz = uy * e3[2] - uz * e3[1], uz * e3[0] - ux * e3[2], ux * e3[1] - uy * e3[0]
    p = sqrt(px * px + py * py + pz * pz)
    return atan2(p, -(ux * e3[0] + uy * e3[1] + uz * e3[2])), sqrt(ux * ux + uy * uy + uz * uz), \
        (px, py, pz), p


#: The constants of the derivative, in the order of :meth:`SpatialModel.constants`: s (m), S (m^2),
#: 2R (m), g (m/s^2), m_l (kg), i_c^2, i_a^2 (m^2), m_c0 / rho0 (m^3), the constant density (kg/m^3),
#: the start's altitude (m) and 1.0 for the ISA density (else 0.0).
CONSTANT_NAMES = ("s", "S", "two_R", "g", "m_l", "i_c2", "i_a2", "m_c_per_rho", "rho", "altitude0",
                  "isa")


def canopy_air(state, t, c, steady, gusts, turbulence, heading, lateral) -> tuple:
    """What the aerodynamics of ``state`` at time ``t`` (s) need, for the constants ``c``
    (:data:`CONSTANT_NAMES`) and the air (steady wind, gust table, turbulence interval, the wind's
    axes): (alpha_c (rad), the kinematics of :func:`kinematics`, u = v_C - w (m/s), |u|, u x e3,
    |u x e3|, rho (kg/m^3), m_c (kg), Dw/Dt (m/s^2)). Plain arithmetic on floats (numba)."""
    q, e3, r, v_c, omega = kinematics(state, c[0])
    depth = state[2]
    rho = isa_density_scalar(c[9] - depth) if c[10] != 0.0 else c[8]
    w_e, w_n, w_up, dw_e, dw_n, dw_up = air_at(t, c[9] - depth + r[2], steady, gusts, turbulence,
                                               heading, lateral)
    u = (v_c[0] - w_e, v_c[1] - w_n, v_c[2] - w_up)
    alpha_c, speed, p_vec, p = angle_of_attack(u[0], u[1], u[2], e3)
    return (alpha_c, q, r, omega, u, speed, p_vec, p, rho, c[7] * rho, (dw_e, dw_n, dw_up))


def motion(state, air, coefficients, c) -> tuple:
    """The time derivative of ``state`` (:data:`STATE_NAMES`): Newton-Euler about L (the module
    docstring) with the canopy's air ``air`` (:func:`canopy_air`), the coefficients (C_D, C_L,
    C_M_C) at its alpha_c and the constants ``c`` (:data:`CONSTANT_NAMES`). Plain arithmetic."""
    (_, (qx, qy, qz, qw), (rx, ry, rz), (wx, wy, wz), (ux, uy, uz), u, (px, py, pz), p, rho, m_c,
     (dw_e, dw_n, dw_up)) = air
    C_D, C_L, C_M_C = coefficients
    s, S, two_R, g, m_l, i_c2, i_a2 = c[0], c[1], c[2], c[3], c[4], c[5], c[6]
    k_L = C_L * u / p if p > 0.0 else 0.0           # C / sin(alpha_c)
    k_M = C_M_C * u / p if p > 0.0 else 0.0
    half_rho_S = 0.5 * rho * S
    # (u x e3) x u
    lx, ly, lz = py * uz - pz * uy, pz * ux - px * uz, px * uy - py * ux
    # the force at C: drag, lift, the fluid's inertia m_c Dw/Dt
    Fx = -half_rho_S * (C_D * u * ux - k_L * lx) + m_c * dw_e
    Fy = -half_rho_S * (C_D * u * uy - k_L * ly) + m_c * dw_n
    Fz = -half_rho_S * (C_D * u * uz - k_L * lz) + m_c * dw_up
    c_M = half_rho_S * two_R * u * k_M
    M = m_l + m_c
    f_l, f_c = m_l / M, m_c / M
    mu = m_c * f_l
    # the moments about L: r x ((m_l/M) F_C - (m_c/M) G) + M_C - mu (omega.r)(r x omega)
    ax, ay, az = f_l * Fx, f_l * Fy, f_l * Fz + f_c * m_l * g
    w_r = mu * (wx * rx + wy * ry + wz * rz)
    tx = ry * az - rz * ay + c_M * px - w_r * (ry * wz - rz * wy)
    ty = rz * ax - rx * az + c_M * py - w_r * (rz * wx - rx * wz)
    tz = rx * ay - ry * ax + c_M * pz - w_r * (rx * wy - ry * wx)
    # in body axes, minus omega x J_C omega, divided by the diagonal inertia
    bx, by, bz = to_body(qx, qy, qz, qw, tx, ty, tz)
    ox, oy, oz = to_body(qx, qy, qz, qw, wx, wy, wz)
    j_t, j_a = m_c * i_c2, m_c * i_a2
    bx -= (j_a - j_t) * oy * oz
    by -= (j_t - j_a) * oz * ox
    j_tL = j_t + mu * s * s
    dox, doy, doz = to_world(qx, qy, qz, qw, bx / j_tL, by / j_tL, bz / j_a if j_a > 0.0 else 0.0)
    # linear momentum: M a_L = G + F_C - m_c (domega x r + omega x (omega x r))
    w_r = wx * rx + wy * ry + wz * rz
    w2 = wx * wx + wy * wy + wz * wz
    a_e = (Fx - m_c * (doy * rz - doz * ry + wx * w_r - rx * w2)) / M
    a_n = (Fy - m_c * (doz * rx - dox * rz + wy * w_r - ry * w2)) / M
    a_u = (Fz - m_l * g - m_c * (dox * ry - doy * rx + wz * w_r - rz * w2)) / M
    # dq/dt = 1/2 (omega, 0) (x) q, omega in the world frame
    qx_, qy_, qz_, qw_ = state[6], state[7], state[8], state[9]
    return (state[3], state[4], -state[5], a_e, a_n, a_u,
            0.5 * (qw_ * wx + wy * qz_ - wz * qy_), 0.5 * (qw_ * wy + wz * qx_ - wx * qz_),
            0.5 * (qw_ * wz + wx * qy_ - wy * qx_), -0.5 * (wx * qx_ + wy * qy_ + wz * qz_),
            dox, doy, doz)


def output_row(t, state, w, s) -> tuple:
    """The values of :data:`OUTPUT_NAMES` for ``state`` at time ``t`` (s) with the air velocity
    ``w`` = (w_east, w_north, w_up) (m/s) at the canopy centre and the line length ``s`` (m).
    Plain arithmetic on floats (numba)."""
    q, e3, r, v_c, omega = kinematics(state, s)
    east, north, depth, ve, vn, vu = state[0], state[1], state[2], state[3], state[4], state[5]
    alpha_c, u, _, _ = angle_of_attack(v_c[0] - w[0], v_c[1] - w[1], v_c[2] - w[2], e3)
    up = 0.0 - depth
    # azimuth in (-pi, pi]: + 0.0 turns a north part of -0.0 into +0.0 (west is +pi)
    return ((t, east, north, up, ve, vn, vu) + q + omega
            + (atan2(sqrt(e3[0] * e3[0] + e3[1] * e3[1]), e3[2]), atan2(e3[1] + 0.0, e3[0]), alpha_c,
               u, east + r[0], north + r[1], up + r[2], w[0], w[1], w[2]))


class SpatialModel(ParachuteModel):
    """The spatial model for one parameter set (see the module docstring): derivative, outputs,
    initial and steady states, domain and world motion.

    It is the planar model's system, so it takes the planar model's constants of the parameters
    (``m_l``, ``s``, ``S``, ``two_R``, ``g``, ``altitude0``, ``steady_wind``, the table), its
    density, steady descent velocity v0 and air arguments (:meth:`ParachuteModel.air_args`);
    everything else (state, derivative, outputs, states, domain, world motion) is its own.
    """

    state_names = STATE_NAMES
    output_names = OUTPUT_NAMES
    depth_index = DEPTH
    air_components = 3

    def __init__(self, params, table=None):
        #: (east, north) unit vectors of the wind's heading and lateral axis (:func:`wind_axes`).
        self.heading, self.lateral = wind_axes(params.wind_direction)
        super().__init__(params, table)

    @property
    def compiled(self):
        """The compiled integrator (:class:`~parachute_sim.physics.compiled_spatial.CompiledSpatial`:
        its RK4 steps and look-ahead, the turbulence's samples generated in its loop), or None
        without numba or with ``PARACHUTE_SIM_COMPILED=0``: ``rhs`` then runs in Python."""
        if self._compiled is False:
            import os

            from parachute_sim.physics import compiled_spatial
            enabled = os.environ.get("PARACHUTE_SIM_COMPILED", "1") != "0"
            self._compiled = compiled_spatial.make_compiled(self) if enabled else None
            if self._compiled is not None:   # compile (or load from numba's cache) now
                self._compiled.compile_now(self.steady_state())
        return self._compiled

    #: Whether the run's turbulence has its lateral component (False: u and w only, the planar
    #: model's turbulence; :attr:`SpatialAirState.lateral_turbulence`).
    lateral_turbulence = True

    def make_air(self, dt: float) -> SpatialAirState:
        """The air of a run of this model with the turbulence sampled every ``dt`` s."""
        return SpatialAirState(self.params, dt, self.altitude0, self.s, self.lateral_turbulence)

    def air_args(self) -> tuple:
        """The :attr:`rhs` argument of the air as it is now: (steady, gust table, turbulence as
        :data:`NO_TURBULENCE`)."""
        air = self.air
        if air is None:
            return (self.steady_wind, NO_GUSTS, NO_TURBULENCE)
        return (air.steady, air.gust_table, air.segment())

    def fixed_step(self):
        """The fixed step ``step(y, h, args, t)``: classic RK4 (:func:`rk4`) with the quaternion
        renormalised (:func:`normalised`)."""
        step = rk4(self.rhs)

        def normalised_step(y, h, args=None, t=0.0):
            return normalised(step(y, h, args, t))
        return normalised_step

    def kicked(self, state, delta_gamma: float, delta_omega: float = 0.0,
               azimuth: float = 0.0) -> tuple:
        """The :class:`~parachute_sim.physics.model.Kick`: the state after the kick and the axis'
        angle from the vertical (rad) after it. The
        system turns about the load point by ``delta_gamma`` (rad) around the horizontal axis
        a = (-sin azimuth, cos azimuth, 0), perpendicular to ``azimuth`` (rad, counter-clockwise
        from east), which tilts the axis toward ``azimuth`` for delta_gamma > 0; the load's
        position and earth-frame velocity and the angular velocity are kept, and ``delta_omega``
        (rad/s) is added about a (the planar kick of :func:`~parachute_sim.physics.equations.kick`
        for azimuth 0)."""
        rx, ry, rz, rw = deflection(delta_gamma, azimuth)
        qx, qy, qz, qw = kinematics(state, self.s)[0]
        # r (x) q: w = rw qw - r.q, vector = rw q + qw r + r x q (rz = 0)
        q = (rw * qx + qw * rx + ry * qz, rw * qy + qw * ry - rx * qz,
             rw * qz + rx * qy - ry * qx, rw * qw - rx * qx - ry * qy)
        ax, ay = -sin(azimuth), cos(azimuth)
        kicked = (tuple(state[:6]) + q
                  + (state[10] + delta_omega * ax, state[11] + delta_omega * ay, state[12]))
        e3 = body_axis(*q)
        return Kick(kicked, atan2(sqrt(e3[0] * e3[0] + e3[1] * e3[1]), e3[2]))

    # -- the equations ----------------------------------------------------------------------------

    def _make_rhs(self):
        """Build :attr:`rhs` as a closure over this model's constants (:meth:`constants`)."""
        c, table, heading, lateral = self.constants(), self.table, self.heading, self.lateral
        steady0 = self.steady_wind

        def rhs(state, args=None, t=0.0) -> tuple:
            """Time derivative of the state (:data:`STATE_NAMES`) at time ``t`` (s); ``args``: the
            air (steady wind, gust table, turbulence interval as :data:`NO_TURBULENCE`), or None:
            the parameters' steady wind only."""
            steady, gusts, turbulence = (steady0, NO_GUSTS, NO_TURBULENCE) if args is None else args
            air = canopy_air(state, t, c, steady, gusts, turbulence, heading, lateral)
            return motion(state, air, table(air[0]), c)
        return rhs

    def constants(self) -> tuple:
        """The constants of the derivative (:data:`CONSTANT_NAMES`, floats)."""
        p = self.params
        return (self.s, self.S, self.two_R, self.g, self.m_l, p.inertia_radius_sq,
                p.axial_inertia_radius_sq, p.apparent_mass / RHO0, p.air_density, self.altitude0,
                1.0 if self.isa else 0.0)

    def wind(self, t: float, state) -> tuple:
        """(w_east, w_north, w_up) in m/s: the air at the canopy centre at time ``t`` (s) for
        ``state``, with the run's air (:attr:`air`) as it is now."""
        return self._air_velocity(t, state, *self.air_args())

    def _air_velocity(self, t: float, state, steady, gusts, turbulence) -> tuple:
        """(w_east, w_north, w_up) in m/s at the canopy centre of ``state`` at time ``t`` (s) in
        the air (steady, gust table, turbulence interval)."""
        e3z = body_axis(*kinematics(state, self.s)[0])[2]
        return air_at(t, self.altitude0 - state[DEPTH] + self.s * e3z, steady, gusts, turbulence,
                      self.heading, self.lateral)[:3]

    # -- equilibrium and initial state ------------------------------------------------------------

    def _descending(self, quaternion, omega) -> tuple:
        """The state at the start: the load descending at v0 relative to the air at the canopy."""
        relative = (0.0, 0.0, 0.0, 0.0, 0.0, -self.steady_descent_velocity()) + quaternion + omega
        w = self.wind(0.0, relative)
        return relative[:3] + (w[0], w[1], w[2] - self.steady_descent_velocity()) + relative[6:]

    def steady_state(self) -> tuple:
        """Steady vertical descent at v0 relative to the air, axis vertical, no rotation (an
        equilibrium in a uniform steady wind)."""
        return self._descending((0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0))

    def initial_state(self) -> tuple:
        """The planar model's initial state in space: steady descent (the load at v0 straight down
        relative to the air) with the axis deflected by gamma0 toward ``azimuth0``, the angular
        velocity omega0 about the deflection's horizontal axis plus ``omega0_vertical`` about the
        world's vertical."""
        p = self.params
        az = p.azimuth0
        return self._descending(deflection(p.gamma0, az),
                                (-sin(az) * p.omega0, cos(az) * p.omega0, p.omega0_vertical))

    # -- the model's domain ----------------------------------------------------------------------

    def domain_problem(self, state) -> str | None:
        """Why ``state`` is outside what the model can represent, or None: non-finite, diverged
        (speeds beyond :data:`MAX_SPEED` m/s, angular speed beyond :data:`MAX_OMEGA` rad/s), the
        axis at gamma >= pi/2 from the vertical, or the relative wind from behind the canopy beyond
        the coefficient table (alpha_c relative to the steady wind, without gusts)."""
        if not all(math.isfinite(v) for v in state):
            return "the state became non-finite"
        speed = max(abs(v) for v in state[3:6])
        omega = sqrt(sum(v * v for v in state[10:13]))
        if speed > MAX_SPEED or omega > MAX_OMEGA:
            return (f"the integration diverged (speed {speed:.6g} m/s, |omega| = {omega:.6g} rad/s; "
                    f"limits {MAX_SPEED:g} m/s, {MAX_OMEGA:g} rad/s)")
        steady = self.steady_wind if self.air is None else self.air.steady
        row = self._row(0.0, state, self._air_velocity(0.0, state, steady, NO_GUSTS, NO_TURBULENCE))
        gamma, alpha_c = row[COL["gamma"]], row[COL["alpha_c"]]
        if gamma >= HALF_PI:
            return (f"gamma = {gamma:.6g} rad reached pi/2 (the canopy is level with or below the "
                    "load; the model does not apply)")
        if alpha_c > HALF_PI and not self.table.in_range(alpha_c):
            return (f"alpha_c = {alpha_c:.6g} rad left the coefficient table (alpha_c <= "
                    f"{self.table.alpha_max:.6g} rad): the relative wind comes from behind the canopy")
        return None

    # -- outputs ------------------------------------------------------------------------------------

    def _row(self, t: float, state, w) -> tuple:
        """The values of :data:`OUTPUT_NAMES` for one state at time ``t`` (s) with the air velocity
        ``w`` = (w_east, w_north, w_up) (m/s) at the canopy centre."""
        return output_row(t, state, w, self.s)

    def output_row(self, t: float, state) -> tuple:
        """The values of :data:`OUTPUT_NAMES` for one state (floats), the air velocity being that of
        the run's air (:attr:`air`) as it is now."""
        return self._row(t, state, self.wind(t, state))

    def outputs(self, t, states, wind=None) -> np.ndarray:
        """The columns of :data:`OUTPUT_NAMES` for times ``t`` (n,) and states (n, 13); ``wind``
        (n, 3): (w_east, w_north, w_up) at each row in m/s (default: the parameters' steady wind)."""
        t = np.atleast_1d(np.asarray(t, float))
        y = np.atleast_2d(np.asarray(states, float))
        if wind is None:
            wind = [self._air_velocity(0.0, tuple(row), self.steady_wind, NO_GUSTS, NO_TURBULENCE)
                    for row in y.tolist()]
        wind = np.asarray(wind, float).reshape(-1, 3)
        return np.array([self._row(float(ti), tuple(row), tuple(w))
                         for ti, row, w in zip(t, y.tolist(), wind.tolist(), strict=True)])

    def world_motion(self, row) -> tuple:
        """The load's and the canopy's pose and twist in the world frame (ENU) from an output row:
        poses (x, y, z, qx, qy, qz, qw) in m with z the altitude, twists (v_x, v_y, v_z, w_x, w_y,
        w_z) in m/s and rad/s, earth-frame velocities (the canopy's v_L + omega x r)."""
        c = COL
        q = tuple(row[c["q_x"]:c["q_w"] + 1])
        wx, wy, wz = omega = tuple(row[c["omega_x"]:c["omega_z"] + 1])
        v = tuple(row[c["v_east"]:c["v_up"] + 1])
        east, north, up = row[c["east"]], row[c["north"]], row[c["up"]]
        rx, ry, rz = row[c["east_c"]] - east, row[c["north_c"]] - north, row[c["up_c"]] - up
        v_c = (v[0] + wy * rz - wz * ry, v[1] + wz * rx - wx * rz, v[2] + wx * ry - wy * rx)
        a0 = self.altitude0
        return ((east, north, a0 + up) + q, v + omega,
                (row[c["east_c"]], row[c["north_c"]], a0 + row[c["up_c"]]) + q, v_c + omega)

    def world_block(self, rows) -> np.ndarray:
        """:meth:`~parachute_sim.physics.model.Model.world_block`: the rows one by one (the spatial
        model has no compiled kernel of it)."""
        return Model.world_block(self, rows)

    def world_vectors(self, row) -> tuple:
        """The world-frame vectors of :meth:`~parachute_sim.physics.model.Model.world_vectors` from
        an output row: the positions and earth-frame velocities of :meth:`world_motion` less the
        row's air velocity w at the canopy centre, and the aerodynamic force of :func:`motion`
        without the fluid's inertia: D + L = -rho/2 S (C_D |u| u - k_L (u x e3) x u) on
        u = v_C - w, k_L = C_L / sin alpha_c, the density at the load's depth."""
        load, load_twist, canopy, canopy_twist = self.world_motion(row)
        c = COL
        w = tuple(row[c["w_east"]:c["w_up"] + 1])
        ux, uy, uz = (canopy_twist[i] - w[i] for i in range(3))
        alpha_c, speed, (px, py, pz), p = angle_of_attack(ux, uy, uz, body_axis(*load[3:]))
        C_D, C_L, _ = self.table(alpha_c)
        k_L = C_L * speed / p if p > 0.0 else 0.0
        half_rho_S = 0.5 * self.density(-row[c["up"]]) * self.S
        lx, ly, lz = py * uz - pz * uy, pz * ux - px * uz, px * uy - py * ux      # (u x e3) x u
        force = (-half_rho_S * (C_D * speed * ux - k_L * lx), -half_rho_S * (C_D * speed * uy - k_L * ly),
                 -half_rho_S * (C_D * speed * uz - k_L * lz))
        return (load[:3], canopy[:3], tuple(load_twist[i] - w[i] for i in range(3)), (ux, uy, uz), w,
                force)


def rk4(rhs):
    """The classic Runge-Kutta step for ``dy/dt = rhs(y, args, t)`` on a state of any length:
    ``step(y, h, args=None, t=0.0)`` -> the state (tuple) after ``h`` s from time ``t`` (s)."""
    def step(y, h, args=None, t=0.0):
        h2 = 0.5 * h
        a = rhs(y, args, t)
        b = rhs(tuple(yi + h2 * ai for yi, ai in zip(y, a)), args, t + h2)
        c = rhs(tuple(yi + h2 * bi for yi, bi in zip(y, b)), args, t + h2)
        d = rhs(tuple(yi + h * ci for yi, ci in zip(y, c)), args, t + h)
        h6 = h / 6.0
        return tuple(yi + h6 * (ai + 2.0 * (bi + ci) + di)
                     for yi, ai, bi, ci, di in zip(y, a, b, c, d))
    return step


def normalised(state) -> tuple:
    """``state`` with its quaternion renormalised to unit length."""
    q = state[6:10]
    n = 1.0 / sqrt(sum(v * v for v in q))
    return tuple(state[:6]) + tuple(v * n for v in q) + tuple(state[10:])


class CanopyAir(NamedTuple):
    """The canopy centre's airspeed (m/s) and height (m): what a turbulence sample is made from."""

    airspeed: float
    height: float


class SpatialAirState(AirState):
    """The air of a spatial run: :class:`~parachute_sim.physics.air.AirState` (steady wind, wind
    input, gusts, the turbulence's u and w on the same grid and from the same stream) plus the
    lateral component v (:class:`~parachute_sim.physics.turbulence.DrydenLateral`), each new
    sample generated from the spatial state: V = |v_C - w| the canopy's airspeed, h its height.
    The horizontal parts blow along the axes of ``wind_direction`` (:func:`wind_axes`).

    ``lateral_turbulence`` False leaves v out (v = 0: the planar model's turbulence, u and w only).
    """

    def __init__(self, params, dt: float, altitude0: float, s: float, lateral_turbulence: bool = True):
        self.lateral_turbulence = lateral_turbulence
        super().__init__(params, dt, altitude0, s)

    def set_params(self, params, t: float, altitude0: float, s: float) -> None:
        """As :meth:`AirState.set_params`, and the wind's axes of ``params.wind_direction``."""
        self.heading, self.lateral = wind_axes(params.wind_direction)
        super().set_params(params, t, altitude0, s)

    def _start_turbulence(self, t: float, h: float) -> None:
        super()._start_turbulence(t, h)
        if self.turbulence is None:
            self.lateral_stream, self.run_v = None, np.zeros(3)
            return
        level, seed = self._level_seed
        self.lateral_stream = DrydenLateral(level, seed, self.dt, h)
        v = self.lateral_stream.sample if self.lateral_turbulence else 0.0
        #: The lateral run array (turbulence.LATERAL_ROW, ...): next noise row, v0, v1 (m/s).
        self.run_v = np.array([float(self.lateral_stream.row), v, v])

    def lateral_kernel_args(self, extra_samples: int) -> tuple:
        """The lateral component's kernel arguments (run array, filter state, coefficients, noise,
        1.0 with v else 0.0; :func:`~parachute_sim.physics.turbulence.lateral_advance_to_kernel`)
        with noise rows for ``extra_samples`` more samples; with turbulence only."""
        stream = self.lateral_stream
        noise, row = stream.reserve(int(self.run_v[0]), max(extra_samples, 1))
        self.run_v[0] = row
        return (self.run_v, stream.state, stream.coef, noise,
                1.0 if self.lateral_turbulence else 0.0)

    def prepare_step(self, t: float, h: float, state) -> tuple:
        """Generate the samples the step from ``t`` over ``h`` s needs, each new one from the
        spatial ``state`` at ``t`` (airspeed and height of its canopy, in the air as it is at
        ``t``), and return that step's turbulence arguments (:data:`NO_TURBULENCE`'s form)."""
        if self.turbulence is None:
            return NO_TURBULENCE
        j = max(self.segment_index(t, h), 0)
        count = int(j + 1 - self.run[0])
        if count > 0:
            airspeed, height = self.canopy_airspeed_height(t, state)
            run, z, coef, noise, dt, w20, poe, table = self.kernel_args(count)
            advance_to_kernel(run, z, coef, noise, float(j + 1), airspeed, height, dt, w20, poe,
                              table, np.zeros((2, 1)))
            run_v, z_v, coef_v, noise_v, on = self.lateral_kernel_args(count)
            lateral_advance_to_kernel(run_v, z_v, coef_v, noise_v, count, airspeed, height, dt, w20,
                                      poe, table, on)
        return self.segment()

    def canopy_airspeed_height(self, t: float, state) -> CanopyAir:
        """The :class:`CanopyAir` of the spatial ``state`` at ``t`` (s), in the air as it is now:
        what a new turbulence sample is generated from."""
        _, e3, r, v_c, _ = kinematics(state, self.s)
        height = self.altitude0 - state[DEPTH] + r[2]
        w = air_at(t, height, self.steady, self.gust_table, self.segment(), self.heading,
                   self.lateral)
        return CanopyAir(angle_of_attack(v_c[0] - w[0], v_c[1] - w[1], v_c[2] - w[2], e3)[1],
                         height)

    def segment(self) -> tuple:
        """(t0, dt, u0, u1, w0, w1, v0, v1): the newest interval of the turbulence
        (:data:`NO_TURBULENCE` without)."""
        if self.turbulence is None:
            return NO_TURBULENCE
        return super().segment() + (float(self.run_v[1]), float(self.run_v[2]))

    def restore(self, snapshot) -> None:
        """As :meth:`AirState.restore` (``snapshot[:9]``), and the lateral component's run array and
        filter state from ``snapshot[9:14]``, as recorded after a period of the compiled look-ahead."""
        super().restore(snapshot[:9])
        if self.turbulence is not None:
            self.run_v[:] = snapshot[9:12]
            self.lateral_stream.state[:] = snapshot[12:14]


register(ModelKind(
    name="spatial", description="the report's system in three dimensions (attitude quaternion)",
    model=SpatialModel, contact_values=("v_east", "v_north", "v_up", "east", "north"),
    world_axes=SPACE_AXES, kicks=True, kick_azimuth=True, batch_kernels=False,
    analysis=AnalysisColumns(position=("east", "north"), velocity=("v_east", "v_north", "v_up"),
                             swing="gamma", in_space=True),
    identifiable=True, ignored_parameters=frozenset(DROP_PARAMETERS)))
