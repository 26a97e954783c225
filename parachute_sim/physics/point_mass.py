"""The point-mass model: the load and the canopy as one point with the drag area C_D0 S in the
moving air, three degrees of freedom (east, north, up) and no swing.

It is what a trajectory code flies under a canopy: a quick model of the landing dispersion. The
point's mass is m_l, on which gravity acts; the canopy's apparent mass m_c (not heavy) adds to its
inertia, and the fluid's inertial force m_c Dw/Dt acts on it as on the spatial model's canopy:

    (m_l + m_c) dv/dt = -m_l g z - rho/2 C_D0 S |u| u + m_c Dw/Dt,    u = v - w,

the air w (:func:`~parachute_sim.physics.spatial.air_at`, the spatial model's) taken at the
canopy centre one line length s above the load, the density at the load. Steady descent in still
air: |u| = v0 = sqrt(2 m_l g / (rho S C_D0)), the planar model's v0; in a uniform steady wind the
point moves with the air. :class:`PointMassModel` is the model, :class:`PointMassAirState` its
air; a point has no swing angle, so the model has no gamma kick.
"""

from __future__ import annotations

import math

import numpy as np

from parachute_sim.physics.atmosphere import isa_density_scalar
from parachute_sim.physics.drop import DropFlight, release_velocity
from parachute_sim.physics.errors import InputError
from parachute_sim.physics.integrators import rk4
from parachute_sim.physics.model import MAX_SPEED, Model, load_coefficients
from parachute_sim.physics.parameters import RHO0
from parachute_sim.physics.registry import SPACE_AXES, AnalysisColumns, ModelKind, register
from parachute_sim.physics.spatial import (
    NO_TURBULENCE,
    CanopyAir,
    SpatialAirState,
    air_at,
    wind_axes,
)
from parachute_sim.physics.wind import NO_GUSTS

#: The integrated state: the load's position relative to its start (m: east, north, depth below
#: the start) and its earth-frame velocity (m/s, ENU).
STATE_NAMES = ("east", "north", "depth", "v_east", "v_north", "v_up")
DEPTH = 2
#: The output row (the CSV and ``~/state`` columns): time, the load's position (m, up from the
#: start) and velocity (m/s), the air velocity at the canopy centre (m/s), the drop's phase (0-5,
#: :data:`~parachute_sim.physics.inflation.PHASE_NAMES`), the drag area whose force goes through
#: the lines (m^2) and the line tension (N).
OUTPUT_NAMES = ("t", "east", "north", "up", "v_east", "v_north", "v_up", "w_east", "w_north", "w_up",
                "phase", "drag_area", "line_tension")
#: The air velocity's columns.
AIR_NAMES = ("w_east", "w_north", "w_up")
#: The orientation of the load and of the canopy: none (the identity quaternion x, y, z, w).
IDENTITY = (0.0, 0.0, 0.0, 1.0)


class PointMassAirState(SpatialAirState):
    """The air of a point-mass run: the spatial model's (steady wind along ``wind_direction``,
    gusts, the turbulence's u, w and lateral v), each new turbulence sample generated from the
    point's airspeed |v - w| at the canopy centre's height."""

    def canopy_airspeed_height(self, t: float, state) -> CanopyAir:
        height = self.altitude0 - state[DEPTH] + self.s
        w = air_at(t, height, self.steady, self.gust_table, self.segment(), self.heading,
                   self.lateral)
        return CanopyAir(math.sqrt(sum((state[3 + i] - w[i]) ** 2 for i in range(3))), height)


class PointMassModel(Model):
    """The point-mass model for one parameter set (see the module docstring)."""

    state_names = STATE_NAMES
    output_names = OUTPUT_NAMES
    air_names = AIR_NAMES
    depth_index = DEPTH
    air_components = 3

    def __init__(self, params, table=None):
        self.params = params
        self.table = table if table is not None else load_coefficients(params)
        self.m_l, self.s, self.S, self.g = (params.load_mass, params.line_length,
                                            params.reference_area, params.gravity)
        self.C_D0 = self.table.C_D0
        self.altitude0 = params.altitude
        self.isa = params.atmosphere == "isa"
        self.heading, self.lateral = wind_axes(params.wind_direction)
        #: The steady wind of the parameters, as the planar model's ``steady_wind``.
        self.steady_wind = (params.wind_speed, params.wind_reference_height, params.wind_exponent,
                            1.0 if params.wind_profile == "power_law" else 0.0, params.wind_vertical)
        #: The run's air (:class:`PointMassAirState`, set by the Simulator) or None.
        self.air = None
        #: The flight's drop (:class:`~parachute_sim.physics.drop.DropFlight`; the Simulator puts
        #: its own in): the drag area, the apparent mass and the phase at a time.
        self.drop = DropFlight(params, self.C_D0)
        self.released = params.start == "release"
        self.rhs = self._make_rhs()

    @property
    def compiled(self):
        """None: the point-mass model has no compiled kernels (the Simulator steps ``rhs``)."""
        return None

    def make_air(self, dt: float) -> PointMassAirState:
        """The air of a run of this model with the turbulence sampled every ``dt`` s."""
        return PointMassAirState(self.params, dt, self.altitude0, self.s)

    def fixed_step(self):
        """The Simulator's fixed step: classic RK4 on :attr:`rhs`."""
        return rk4(self.rhs)

    def kicked(self, state, delta_gamma: float, delta_omega: float = 0.0, azimuth: float = 0.0):
        """A point has no swing angle: every gamma kick is refused (InputError)."""
        raise InputError("model 'point_mass' has no swing angle: a gamma kick does not apply to it")

    def density(self, depth: float) -> float:
        """Air density (kg/m^3) with the load ``depth`` m below its start."""
        return isa_density_scalar(self.altitude0 - depth) if self.isa else self.params.air_density

    def _make_rhs(self):
        m_l, g, s = self.m_l, self.g, self.s
        altitude0, heading, lateral = self.altitude0, self.heading, self.lateral
        steady0, density, released = self.steady_wind, self.density, self.released
        open_drag_area, open_apparent_mass = self.C_D0 * self.S, self.params.apparent_mass

        def rhs(state, args=None, t=0.0) -> tuple:
            """Time derivative of the state (:data:`STATE_NAMES`) at time ``t`` (s); ``args``: the
            air (steady wind, gust table, turbulence interval), or None: the steady wind only. The
            drag area (C_D0 S open; the canopy's and the body's in a drop, m^2) and the canopy's
            apparent mass (kg at sea level) are the drop's at ``t``."""
            steady, gusts, turbulence = (steady0, NO_GUSTS, NO_TURBULENCE) if args is None else args
            depth, ve, vn, vu = state[2], state[3], state[4], state[5]
            w_e, w_n, w_u, dw_e, dw_n, dw_u = air_at(t, altitude0 - depth + s, steady, gusts,
                                                     turbulence, heading, lateral)
            rho = density(depth)
            drag_area, apparent_mass = (self.drop.inputs(t) if released
                                        else (open_drag_area, open_apparent_mass))
            ue, un, uu = ve - w_e, vn - w_n, vu - w_u
            k = 0.5 * drag_area * rho * math.sqrt(ue * ue + un * un + uu * uu)
            m_c = apparent_mass / RHO0 * rho
            mass = m_l + m_c
            return (ve, vn, -vu, (m_c * dw_e - k * ue) / mass, (m_c * dw_n - k * un) / mass,
                    (m_c * dw_u - k * uu - m_l * g) / mass)
        return rhs

    def airspeed(self, t: float, state) -> float:
        """|v - w| (m/s): the point's speed relative to the air at the canopy centre."""
        w = self.wind(t, state)
        return math.sqrt(sum((state[3 + i] - w[i]) ** 2 for i in range(3)))

    def line_tension(self, t: float, state) -> float:
        """The force in the lines (N) on the load, along the line from the load to the canopy
        (against the relative wind): T = (m_l (a - g) - F_body) . e_LC, a the point's acceleration
        and F_body the load's own drag (free fall and deployment). 0 in free fall; m_l g in a
        steady descent."""
        steady, gusts, turbulence = self.air_args()
        w = air_at(t, self.altitude0 - state[DEPTH] + self.s, steady, gusts, turbulence,
                   self.heading, self.lateral)
        u = [state[3 + i] - w[i] for i in range(3)]
        speed = math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
        if speed == 0.0:
            return 0.0
        a = self.rhs(state, (steady, gusts, turbulence), t)[3:6]
        body = self.drop.drop.at(t).body_drag_area if self.released else 0.0
        k_body = 0.5 * self.density(state[DEPTH]) * body * speed
        force = [self.m_l * a[i] + k_body * u[i] for i in range(3)]
        force[2] += self.m_l * self.g
        return 0.0 - (force[0] * u[0] + force[1] * u[1] + force[2] * u[2]) / speed

    def air_args(self) -> tuple:
        """The :attr:`rhs` argument of the air as it is now: (steady, gust table, turbulence)."""
        air = self.air
        if air is None:
            return (self.steady_wind, NO_GUSTS, NO_TURBULENCE)
        return (air.steady, air.gust_table, air.segment())

    def wind(self, t: float, state) -> tuple:
        """(w_east, w_north, w_up) in m/s at the canopy centre of ``state`` at ``t`` (s)."""
        steady, gusts, turbulence = self.air_args()
        return air_at(t, self.altitude0 - state[DEPTH] + self.s, steady, gusts, turbulence,
                      self.heading, self.lateral)[:3]

    def steady_descent_velocity(self) -> float:
        """v0 = sqrt(2 m_l g / (rho S C_D0)) in m/s at the start's density."""
        return math.sqrt(2.0 * self.m_l * self.g / (self.density(0.0) * self.S * self.C_D0))

    def steady_state(self) -> tuple:
        """Steady descent: the point at v0 straight down relative to the air at the canopy centre."""
        v0 = self.steady_descent_velocity()
        w = self.wind(0.0, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        return (0.0, 0.0, 0.0, w[0], w[1], w[2] - v0)

    def initial_state(self) -> tuple:
        """The steady descent (:meth:`steady_state`; a point has no initial deflection), or with
        ``start: release`` the release: the aircraft's velocity relative to the air
        (:func:`~parachute_sim.physics.drop.release_velocity`) plus the wind."""
        if not self.released:
            return self.steady_state()
        w = self.wind(0.0, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        v = release_velocity(self.params)
        return (0.0, 0.0, 0.0, v[0] + w[0], v[1] + w[1], v[2] + w[2])

    def domain_problem(self, state) -> str | None:
        """Why ``state`` is outside the model, or None: non-finite, or a speed beyond
        :data:`~parachute_sim.physics.model.MAX_SPEED` m/s."""
        if not all(math.isfinite(v) for v in state):
            return "the state became non-finite"
        speed = max(abs(v) for v in state[3:6])
        if speed > MAX_SPEED:
            return f"the integration diverged (speed {speed:.6g} m/s; limit {MAX_SPEED:g} m/s)"
        return None

    def output_row(self, t: float, state) -> tuple:
        """The values of :data:`OUTPUT_NAMES` for one state, in the run's air as it is now."""
        return (t, state[0], state[1], 0.0 - state[2], state[3], state[4], state[5]) + tuple(
            self.wind(t, state)) + self.drop.row_values(t) + (self.line_tension(t, state),)

    def outputs(self, t, states, wind=None) -> np.ndarray:
        """The rows of :meth:`output_row` for times ``t`` (n,) and states (n, 6), in the run's air
        as it is now; ``wind`` (n, 3) in m/s replaces their air columns."""
        t = np.atleast_1d(np.asarray(t, float)).tolist()
        rows = np.array([self.output_row(ti, tuple(y)) for ti, y in
                         zip(t, np.atleast_2d(np.asarray(states, float)).tolist(), strict=True)])
        if wind is not None:
            rows[:, 7:10] = wind
        return rows

    def world_motion(self, row) -> tuple:
        """(load_pose, load_twist, canopy_pose, canopy_twist) in the world frame (ENU): the load at
        the point, the canopy centre one line length above it, both with the identity orientation
        and the point's velocity, no rotation."""
        _, east, north, up, ve, vn, vu = row[:7]
        twist = (ve, vn, vu, 0.0, 0.0, 0.0)
        z = self.altitude0 + up
        return (east, north, z) + IDENTITY, twist, (east, north, z + self.s) + IDENTITY, twist

    def world_vectors(self, row) -> tuple:
        """The vectors of :meth:`~parachute_sim.physics.model.Model.world_vectors`: the load's and
        the canopy centre's positions, their velocity relative to the air (the same), the air
        velocity and the drag -rho/2 (C_D S) |u| u (N) of the row's drag area (C_D0 S open), the
        density at the load."""
        load, twist, canopy, _ = self.world_motion(row)
        w = tuple(row[7:10])
        u = tuple(twist[i] - w[i] for i in range(3))
        k = 0.5 * self.density(-row[3]) * row[11] * math.sqrt(sum(x * x for x in u))
        return load[:3], canopy[:3], u, u, w, tuple(-k * x for x in u)


register(ModelKind(
    name="point_mass", description="the load and the canopy as one point with the drag area C_D0 S",
    model=PointMassModel, contact_values=("v_east", "v_north", "v_up", "east", "north"),
    world_axes=SPACE_AXES, kicks=False, kick_azimuth=False, batch_kernels=False,
    analysis=AnalysisColumns(position=("east", "north"), velocity=("v_east", "v_north", "v_up"),
                             swing=None, in_space=True),
    identifiable=False,
    ignored_parameters=frozenset({"canopy_radius", "inertia_radius_sq", "axial_inertia_radius_sq",
                                  "gamma0", "omega0", "azimuth0", "omega0_vertical",
                                  "gust.delta_gamma", "gust.delta_omega", "gust.azimuth"}),
    releases=True))
