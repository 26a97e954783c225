"""The model interface and the planar model of the report (Ludwig & Heins, AGARD 444, App. 1).

:class:`Model` names what a model gives the simulator, the node, the recorder and the analysis: the
names of its state and output columns, its initial and steady states, the derivative, the output
rows, the check of its domain and the world-frame motion of the load and the canopy.
:class:`ParachuteModel` implements it for the planar equations of :mod:`~parachute_sim.physics.equations`
with the constants of one parameter set; :meth:`ParachuteModel.make_air` (its run's air),
:meth:`ParachuteModel.fixed_step` (its RK4 step) and :meth:`ParachuteModel.kicked` (the kick) are
the parts the :class:`~parachute_sim.physics.simulator.Simulator` reaches. Another model (the
spatial one, :mod:`parachute_sim.physics.spatial`) subclasses :class:`Model`.
"""

from __future__ import annotations

import abc
import math
from typing import NamedTuple

import numpy as np

from parachute_sim.physics.aerodynamics import CoefficientTable, CoefficientTableError
from parachute_sim.physics.air import AirState
from parachute_sim.physics.atmosphere import isa_density_scalar
from parachute_sim.physics.drop import DROP_PARAMETERS
from parachute_sim.physics.equations import (
    HALF_PI,
    MAX_OMEGA,
    MAX_SPEED,
    OUTPUT_NAMES,
    OUTPUT_UNITS,
    STATE_NAMES,
    X,
    accelerations,
    canopy_height,
    canopy_kinematics,
    kick,
    on_arrays,
    output_row,
    state_derivative,
    within_limits,
    world_poses,
    world_vectors,
)
from parachute_sim.physics.integrators import rk4
from parachute_sim.physics.parameters import RHO0, ParameterError, Parameters
from parachute_sim.physics.registry import PLANE_AXES, AnalysisColumns, ModelKind, register
from parachute_sim.physics.wind import NO_GUSTS, air_velocity_scalar, profile_shear, steady_wind

__all__ = ["MAX_OMEGA", "MAX_SPEED", "OUTPUT_NAMES", "OUTPUT_UNITS", "STATE_NAMES", "Kick", "Model",
           "ParachuteModel", "accelerations", "kick", "load_coefficients"]

_output_columns = on_arrays(output_row)


def load_coefficients(params: Parameters) -> CoefficientTable:
    """The coefficient table selected by ``params`` (user file, or the shipped one for its porosity).

    A user table that cannot be used raises :class:`ParameterError` for ``coefficients_file``, with
    the file, line and problem. A drag-body canopy (``canopy`` a file with ``drag_coefficient``)
    flies its own table.
    """
    if params.canopy and not params.coefficients_file:
        from parachute_sim.physics.canopy import canopy_of
        canopy = canopy_of(params.canopy)
        if canopy.drag_coefficient is not None:
            return canopy.table()
    if params.coefficients_file:
        try:
            return CoefficientTable.load(params.coefficients_file)
        except CoefficientTableError as exc:
            raise ParameterError("coefficients_file", str(exc)) from None
    return CoefficientTable.shipped(params.porosity)


class Kick(NamedTuple):
    """A model's state after a gamma kick, and gamma after it (rad)."""

    state: tuple
    gamma: float


class Model(abc.ABC):
    """What a model of the descent provides to the simulator, the node, the recorder and the analysis.

    A state is a tuple of floats in the order of ``state_names``; an output row is a tuple of
    floats in the order of ``output_names``, time first (s). ``altitude0`` (m) is the altitude of
    the load at x = 0, so that the load's altitude is ``altitude0 - state[depth_index]``.
    """

    #: Names of the integrated state and of the output row (the CSV and ``~/state`` columns).
    state_names: tuple[str, ...]
    output_names: tuple[str, ...]
    #: Index in the state of the load's depth below its start (m): the ground is at ``altitude0``.
    depth_index: int
    #: Altitude of the start (m).
    altitude0: float

    @property
    @abc.abstractmethod
    def compiled(self):
        """A compiled integrator (``advance``, ``run_ahead``) or None: the Simulator then uses ``rhs``."""

    #: Time derivative of a state: ``rhs(state, args=None, t=0.0)``, floats in, tuple out (a callable
    #: attribute, so that a model can build it as a closure over its constants; ``args`` is
    #: passed through by :func:`~parachute_sim.physics.integrators.rk4`).
    rhs: object

    def derivatives(self, t: float, y: np.ndarray, args=None) -> np.ndarray:
        """``rhs`` in the form scipy's ``solve_ivp`` expects (``args``: passed on to ``rhs``)."""
        return np.array(self.rhs(y.tolist(), args, t))

    @abc.abstractmethod
    def initial_state(self) -> tuple:
        """The state at the start of a run."""

    @abc.abstractmethod
    def steady_state(self) -> tuple:
        """An equilibrium of the model (steady descent)."""

    @abc.abstractmethod
    def outputs(self, t, states) -> np.ndarray:
        """Output rows (n, len(output_names)) for times ``t`` (n,) and states (n, len(state_names))."""

    @abc.abstractmethod
    def output_row(self, t: float, state) -> tuple:
        """One output row (floats) for one state at time ``t``."""

    @abc.abstractmethod
    def domain_problem(self, state) -> str | None:
        """Why ``state`` is outside what the model can represent, or None."""

    @abc.abstractmethod
    def world_motion(self, row) -> tuple:
        """(load_pose, load_twist, canopy_pose, canopy_twist) in the world frame from an output row:
        a pose is (x, y, z, qx, qy, qz, qw) in m, a twist (v_x, v_y, v_z, w_x, w_y, w_z) in m/s
        and rad/s (REP 103, ENU)."""

    def world_block(self, rows) -> np.ndarray:
        """For output rows ``rows`` (n, len(output_names)): (n, 32) of the load's and the canopy's
        pose (7 each, :meth:`world_motion`: x, y, z in m, the quaternion) and the six vectors of
        :meth:`world_vectors` (18: m, m, m/s, m/s, m/s, N), the same numbers row by row (a model
        may compute them in one compiled call)."""
        out = np.empty((len(rows), 32))
        for k, row in enumerate(rows.tolist() if isinstance(rows, np.ndarray) else rows):
            load_pose, _, canopy_pose, _ = self.world_motion(row)
            out[k] = (*load_pose, *canopy_pose, *(c for vector in self.world_vectors(row)
                                                  for c in vector))
        return out

    @abc.abstractmethod
    def world_vectors(self, row) -> tuple:
        """(load position, canopy position, the load's velocity relative to the air, the canopy
        centre's velocity relative to the air, the air velocity at the canopy centre, the
        aerodynamic force on the canopy (drag and lift)) from an output row: six (x, y, z) in the
        world frame (REP 103, ENU, z the altitude), in m, m/s and N, by the model's own equations."""


class ParachuteModel(Model):
    """The planar model of the report for one parameter set: derivative, outputs, equilibrium.

    Everything that does not change during a run is computed here once, so that :attr:`rhs` only
    does the arithmetic of the equations (:mod:`~parachute_sim.physics.equations`).
    """

    state_names = STATE_NAMES
    output_names = OUTPUT_NAMES
    depth_index = X
    #: The air velocity's components that :meth:`wind` starts with: (w_y, w_up).
    air_components = 2

    def __init__(self, params: Parameters, table: CoefficientTable | None = None):
        self.params = params
        self.table = table if table is not None else load_coefficients(params)
        p = params
        self.m_l = p.load_mass
        self.s = p.line_length
        self.S = p.reference_area
        self.two_R = 2.0 * p.canopy_radius
        self.i2 = p.inertia_radius_sq
        self.g = p.gravity
        self.isa = p.atmosphere == "isa"
        self.altitude0 = p.altitude
        #: The steady wind of the parameters: (wind_speed m/s, reference height m, exponent,
        #: power_law 1.0/0.0, wind_vertical m/s), the first arguments of the air velocity.
        self.steady_wind = (p.wind_speed, p.wind_reference_height, p.wind_exponent,
                            1.0 if p.wind_profile == "power_law" else 0.0, p.wind_vertical)
        #: The run's air (:class:`~parachute_sim.physics.air.AirState`, set by the Simulator) or
        #: None: the steady wind of the parameters only.
        self.air = None
        #: Time derivative of the state (v_x, v_y, omega, gamma, x, y): floats in, tuple out.
        self.rhs = self._make_rhs()
        self._compiled = False

    @property
    def compiled(self):
        """The compiled integrator (:class:`~parachute_sim.physics.compiled.CompiledModel`: RK4 steps and
        look-ahead), or None when numba is not installed or ``PARACHUTE_SIM_COMPILED=0``."""
        if self._compiled is False:
            import os

            from parachute_sim.physics import compiled
            enabled = os.environ.get("PARACHUTE_SIM_COMPILED", "1") != "0"
            self._compiled = compiled.make_compiled(self) if enabled else None
            if self._compiled is not None:   # compile (or load from numba's cache) now, not
                state = self.steady_state()  # in the first step of a run
                self._compiled.advance(0.0, state, 0.02, 0)
                rows = self._compiled.run_ahead(0.0, state, 0.02, 1, 1, 1.0, 1.0)[2]
                self._compiled.world_block(rows)
        return self._compiled

    def make_air(self, dt: float) -> AirState:
        """The air of a run of this model with the turbulence sampled every ``dt`` s."""
        return AirState(self.params, dt, self.altitude0, self.s)

    def fixed_step(self):
        """The fixed step ``step(y, h, args, t)`` of the Simulator: classic RK4
        (:func:`~parachute_sim.physics.integrators.rk4`) on :attr:`rhs`."""
        return rk4(self.rhs)

    def kicked(self, state, delta_gamma: float, delta_omega: float = 0.0,
               azimuth: float = 0.0) -> tuple:
        """The :class:`Kick`: the gamma kick of :func:`~parachute_sim.physics.equations.kick` and
        gamma after it (rad). ``azimuth`` is ignored: the planar kick turns the system in its plane."""
        return Kick(kick(state, delta_gamma, delta_omega), state[3] + delta_gamma)

    # -- atmosphere -------------------------------------------------------------------------------

    def density(self, x: float) -> float:
        """Air density rho in kg/m^3 with the load at depth x' (m) below its start."""
        if self.isa:
            return isa_density_scalar(self.altitude0 - x)
        return self.params.air_density

    def apparent_mass(self, rho: float) -> float:
        """Apparent mass m_c in kg at density rho: constant apparent volume, m_c = (rho/rho0) m_c0."""
        return self.params.apparent_mass * rho / RHO0

    # -- the equations ----------------------------------------------------------------------------

    def _make_rhs(self):
        """Build :attr:`rhs` as a closure over this model's constants (no attribute look-ups in
        the integrator's inner loop; the node calls it 200,000 times a second)."""
        s, S, two_R, i2, g, m_l = self.s, self.S, self.two_R, self.i2, self.g, self.m_l
        table, isa = self.table, self.isa
        rho_const, altitude0 = self.params.air_density, self.altitude0
        m_c_per_rho = self.params.apparent_mass / RHO0
        kinematics, derivative, height, air_velocity, shear = (
            canopy_kinematics, state_derivative, canopy_height, air_velocity_scalar, profile_shear)
        steady0 = self.steady_wind
        no_turbulence = (0.0, 1.0, 0.0, 0.0, 0.0, 0.0)

        def rhs(state, args=None, t=0.0) -> tuple:
            """Time derivative of the state (v_x, v_y, omega, gamma, x, y) at time ``t`` (s); floats
            in, tuple out. ``args``: the air, (steady wind, gust table, turbulence interval) as
            :func:`~parachute_sim.physics.wind.air_velocity_scalar` takes them, or None: the
            parameters' steady wind only."""
            v_x, v_y, omega, gamma, x, _ = state
            rho = isa_density_scalar(altitude0 - x) if isa else rho_const
            v_cy, v_c, alpha_c, sin_g, cos_g = kinematics(v_x, v_y, omega, gamma, s)
            C_D, C_L, C_M_C = table(alpha_c)
            steady, gusts, turbulence = (steady0, NO_GUSTS, no_turbulence) if args is None else args
            h = height(altitude0, x, s, cos_g)
            w_y, w_up, dw_y, dw_up = air_velocity(t, h, *steady, gusts, *turbulence)
            return derivative(v_x, v_y, omega, sin_g, cos_g, v_cy, v_c, C_D, C_L, C_M_C, rho,
                              m_l, m_c_per_rho * rho, s, S, two_R, i2, g, w_y, w_up, dw_y, dw_up,
                              shear(h, *steady))
        return rhs

    def air_args(self) -> tuple:
        """The :attr:`rhs` argument of the air as it is now: (steady, gust table, turbulence)."""
        air = self.air
        if air is None:
            return (self.steady_wind, NO_GUSTS, (0.0, 1.0, 0.0, 0.0, 0.0, 0.0))
        return (air.steady, air.gust_table, air.segment())

    def wind(self, t: float, state) -> tuple:
        """(w_y, w_up, dw_y/dt, dw_up/dt) in m/s and m/s^2: the air at the canopy centre at time
        ``t`` (s) for ``state``, with the run's air (:attr:`air`) as it is now."""
        steady, gusts, turbulence = self.air_args()
        return air_velocity_scalar(t, canopy_height(self.altitude0, state[X], self.s, math.cos(state[3])),
                                   *steady, gusts, *turbulence)

    # -- equilibrium and initial state ------------------------------------------------------------

    def steady_descent_velocity(self) -> float:
        """v0 = sqrt(2 W_l / (rho S C_D0)) in m/s at the initial density."""
        rho = self.density(0.0)
        return math.sqrt(2.0 * self.m_l * self.g / (rho * self.S * self.table.C_D0))

    def steady_state(self) -> tuple:
        """Steady vertical descent at v0 with gamma = omega = 0 (an exact equilibrium of (A.11)-(A.14))."""
        return (self.steady_descent_velocity(), 0.0, 0.0, 0.0, 0.0, 0.0)

    def initial_state(self) -> tuple:
        """The report's initial state: steady descent deflected by gamma0 (v = v0, gamma = gamma0,
        beta = 0, so alpha = gamma0), with omega = omega0."""
        return kick(self.steady_state(), self.params.gamma0, self.params.omega0)

    # -- the model's domain ----------------------------------------------------------------------

    def domain_problem(self, state) -> str | None:
        """Why ``state`` is outside what the model can represent, or None: non-finite, diverged
        (speeds beyond :data:`MAX_SPEED` m/s, omega beyond :data:`MAX_OMEGA` rad/s), |gamma| >=
        pi/2, or the relative wind from behind the canopy beyond the coefficient table."""
        v_x, v_y, omega, gamma, x, y = state
        # fast path, every tick: all finite and inside the limits
        if within_limits(v_x, v_y, omega, gamma, x, y, MAX_SPEED, MAX_OMEGA):
            return None
        if not all(math.isfinite(v) for v in state):
            return "the state became non-finite"
        if max(abs(v_x), abs(v_y)) > MAX_SPEED or abs(omega) > MAX_OMEGA:
            return (f"the integration diverged (v_x = {v_x:.6g} m/s, v_y = {v_y:.6g} m/s, omega = "
                    f"{omega:.6g} rad/s; limits {MAX_SPEED:g} m/s, {MAX_OMEGA:g} rad/s)")
        if abs(gamma) >= HALF_PI:
            return (f"gamma = {gamma:.6g} rad reached |gamma| >= pi/2 (the canopy is level with "
                    "or below the load; the model does not apply)")
        alpha_c = canopy_kinematics(v_x, v_y, omega, gamma, self.s)[2]
        table = self.table
        if abs(alpha_c) > HALF_PI and not table.in_range(alpha_c):
            return (f"alpha_c = {alpha_c:.6g} rad left the coefficient table (|alpha_c| <= "
                    f"{table.alpha_max:.6g} rad): the relative wind comes from behind the canopy")
        return None

    def world_motion(self, row) -> tuple:
        """The load's and the canopy's pose and twist in the world frame from an output row.

        Returns (load_pose, load_twist, canopy_pose, canopy_twist): a pose is (x, y, z, qx, qy,
        qz, qw) in m, a twist (v_x, v_y, v_z, w_x, w_y, w_z) in m/s and rad/s. World frame (REP
        103, ENU), the motion in its x-z plane: world x = the report's y', world z = altitude =
        ``altitude`` - x'; the orientation is a rotation about +y by gamma (body +z from the load
        to the canopy); the twists are earth-frame velocities, the velocities relative to the air
        (A.15, A.16) plus the air velocity (w_y, w_up) of the row (uniform: the same at both
        points), angular y = omega.
        """
        (_, v, _, _, gamma, omega, beta, _, x, y, v_c, _, _, beta_c, x_c, y_c, w_y, w_up) = row
        load_pose, canopy_pose = world_poses(gamma, x, y, x_c, y_c, self.altitude0)
        # dx'/dt = v cos beta - w_up, dy'/dt = -v sin beta + w_y (A.15, A.16); the same for the canopy
        return (load_pose,
                (-v * math.sin(beta) + w_y, 0.0, -v * math.cos(beta) + w_up, 0.0, omega, 0.0),
                canopy_pose,
                (-v_c * math.sin(beta_c) + w_y, 0.0, -v_c * math.cos(beta_c) + w_up, 0.0, omega,
                 0.0))

    def world_vectors(self, row) -> tuple:
        """The world-frame vectors of :meth:`Model.world_vectors` from an output row, in the x-z
        plane (y = 0) as :meth:`world_motion`: :func:`~parachute_sim.physics.equations.world_vectors`
        at the row's alpha_c's coefficients and the density at the load's depth."""
        (_, v, v_x, _, gamma, _, beta, _, x, y, v_c, v_cy, alpha_c, beta_c, x_c, y_c, w_y,
         w_up) = row
        C_D, C_L, _ = self.table(alpha_c)
        return world_vectors(v, v_x, gamma, beta, x, y, v_c, v_cy, beta_c, x_c, y_c, w_y, w_up,
                             self.altitude0, C_D, C_L, self.density(x), self.S)

    def world_block(self, rows) -> np.ndarray:
        """:meth:`Model.world_block`, by the compiled backend when there is one (the same
        functions: :func:`~parachute_sim.physics.equations.world_vectors`)."""
        compiled = self.compiled
        if compiled is None:
            return super().world_block(rows)
        return compiled.world_block(rows)

    # -- the 15 quantities and the wind ---------------------------------------------------------------

    def outputs(self, t, states, wind=None) -> np.ndarray:
        """The 18 columns of :data:`OUTPUT_NAMES` for times ``t`` (n,) and states (n, 6); ``wind``
        (n, 2): (w_y, w_up) at each row in m/s (default: the parameters' steady wind there)."""
        t = np.atleast_1d(np.asarray(t, float))
        y = np.atleast_2d(np.asarray(states, float))
        v_x, v_y, omega, gamma, x, yy = y.T
        if wind is None:
            wind = np.column_stack(steady_wind(canopy_height(self.altitude0, x, self.s, np.cos(gamma)),
                                               *self.steady_wind))
        wind = np.asarray(wind, float).reshape(-1, 2)
        return np.column_stack(_output_columns(t, v_x, v_y, omega, gamma, x, yy, self.s,
                                               wind[:, 0], wind[:, 1]))

    def output_row(self, t: float, state) -> tuple:
        """The 18 values of :data:`OUTPUT_NAMES` for one state (floats, no numpy; for the node),
        the air velocity being that of the run's air (:attr:`air`) as it is now."""
        v_x, v_y, omega, gamma, x, y = state
        w_y, w_up = self.wind(t, state)[:2]
        return output_row(t, v_x, v_y, omega, gamma, x, y, self.s, w_y, w_up)


register(ModelKind(
    name="planar", description="the report's: the motion in one vertical plane (world x-z)",
    model=ParachuteModel, contact_values=("v", "v_x", "v_y", "y"), world_axes=PLANE_AXES,
    kicks=True, kick_azimuth=False, batch_kernels=True,
    analysis=AnalysisColumns(position=("y",), velocity=("v", "v_x", "v_y"), swing="gamma",
                             in_space=False),
    identifiable=True,
    ignored_parameters=frozenset({"wind_direction", "axial_inertia_radius_sq", "azimuth0",
                                  "omega0_vertical", "gust.azimuth", *DROP_PARAMETERS})))
