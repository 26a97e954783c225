"""Non-linear planar equations of motion of a parachute and its load (Ludwig & Heins, AGARD 444, App. 1).

The system: load point L with mass m_l (weight, no aerodynamic force); canopy centre C at distance s
from L on the parachute axis, with apparent mass m_c (inertial, not heavy) and moment of inertia
I_c = m_c i_c^2 about C; the canopy carries the aerodynamic force (drag D, lift L) and moment.

Body axes (report Fig. 1): x along the parachute axis from the canopy towards the load, y normal to it;
gamma is the angle of the axis from the vertical, omega = d gamma / dt. In earth axes (x' down,
y' horizontal): e_x = (cos gamma, -sin gamma), e_y = (-sin gamma, -cos gamma), so that
d e_x / dt = omega e_y and d e_y / dt = -omega e_x.

Equations (derived from Newton-Euler, checked against the report's (A.11)-(A.14); the summary form
(A.26)-(A.29) of the report has transcription errors and is not used):

    (A.11)  (m_l + m_c)(dv_x/dt - omega v_y) + m_c s omega^2 = m_l g cos gamma + F_x
    (A.12)  (m_l + m_c)(dv_y/dt + omega v_x) - m_c s domega/dt = -m_l g sin gamma + F_y
    (A.13)  m_c (i_c^2 + s^2) domega/dt - m_c s (dv_y/dt + omega v_x) = M_L
    (A.14)  dgamma/dt = omega
    (A.15)  dx'/dt = v cos beta  = v_x cos gamma - v_y sin gamma
    (A.16)  dy'/dt = -v sin beta = -v_x sin gamma - v_y cos gamma

with q = rho/2 v_c^2, F_x = -q S (C_D cos alpha_c + C_L sin alpha_c), F_y = q S (C_D sin alpha_c -
C_L cos alpha_c) (A.8, A.10) and M_L = -q S 2R C_M,L, the aerodynamic moment about L with C_M,L the
moment coefficient about the load point (:func:`~parachute_sim.physics.aerodynamics.moment_about_load_point`).
(A.12) and (A.13) are solved together for dv_y/dt and domega/dt; the determinant is m_c m_l N with
N = (1 + mu_c) i_c^2 + s^2, as in (A.29).

Symbols:

=========  ==============  =======  ===========================================================
report     code            unit     meaning
=========  ==============  =======  ===========================================================
v_x, v_y   v_x, v_y        m/s      load velocity in body axes
omega      omega           rad/s    angular velocity of the parachute axis
gamma      gamma           rad      axis angle from the vertical
x', y'     x, y            m        load position in earth axes (x' down, y' horizontal), 0 at t=0
v_cy       v_cy            m/s      canopy velocity normal to the axis, v_y - s omega (A.17)
v_c, v     v_c, v          m/s      canopy and load speed (A.18, A.19)
alpha_c    alpha_c         rad      canopy angle of attack, -arctan(v_cy / v_x) (A.20)
alpha      alpha           rad      load angle of attack, -arctan(v_y / v_x) (A.21)
beta_c     beta_c          rad      canopy velocity angle from the vertical, gamma - alpha_c (A.22)
beta       beta            rad      load velocity angle from the vertical, gamma - alpha (A.23)
x'_c, y'_c x_c, y_c        m        canopy centre position (A.24, A.25)
=========  ==============  =======  ===========================================================

The angles of attack use atan2, which equals the report's arctan while v_x > 0 and stays defined
beyond.
"""

from __future__ import annotations

import math

import numpy as np

from parachute_sim.physics.aerodynamics import CoefficientTable, CoefficientTableError
from parachute_sim.physics.atmosphere import isa_density_scalar
from parachute_sim.physics.parameters import RHO0, ParameterError, Parameters

#: Integrated state, in this order.
STATE_NAMES = ("v_x", "v_y", "omega", "gamma", "x", "y")
#: The report's 15 output quantities, preceded by time: the CSV and ROS ``~/state`` contract.
OUTPUT_NAMES = ("t", "v", "v_x", "v_y", "gamma", "omega", "beta", "alpha", "x", "y",
                "v_c", "v_cy", "alpha_c", "beta_c", "x_c", "y_c")
#: Units of :data:`OUTPUT_NAMES`.
OUTPUT_UNITS = {"t": "s", "v": "m/s", "v_x": "m/s", "v_y": "m/s", "gamma": "rad", "omega": "rad/s",
                "beta": "rad", "alpha": "rad", "x": "m", "y": "m", "v_c": "m/s", "v_cy": "m/s",
                "alpha_c": "rad", "beta_c": "rad", "x_c": "m", "y_c": "m"}


#: Beyond these the integration has diverged (no parachute gets there): m/s and rad/s.
MAX_SPEED = 1e4
MAX_OMEGA = 1e3
HALF_PI = 0.5 * math.pi


def load_coefficients(params: Parameters) -> CoefficientTable:
    """The coefficient table selected by ``params`` (user file, or the shipped one for its porosity).

    A user table that cannot be used raises :class:`ParameterError` for ``coefficients_file``, with
    the file, line and problem.
    """
    if params.coefficients_file:
        try:
            return CoefficientTable.load(params.coefficients_file)
        except CoefficientTableError as exc:
            raise ParameterError("coefficients_file", str(exc)) from None
    return CoefficientTable.shipped(params.porosity)


def kick(state, delta_gamma: float, delta_omega: float = 0.0):
    """A gamma kick: rotate the system about the load point by ``delta_gamma`` (rad).

    The load's position and earth-frame velocity are unchanged, so the body components turn by
    -delta_gamma: v_x' = v_x cos d + v_y sin d, v_y' = -v_x sin d + v_y cos d. ``delta_omega`` (rad/s)
    is added to omega. Returns a new state tuple (same order as :data:`STATE_NAMES`).
    """
    v_x, v_y, omega, gamma, x, y = state
    c, s = math.cos(delta_gamma), math.sin(delta_gamma)
    return (v_x * c + v_y * s, -v_x * s + v_y * c, omega + delta_omega, gamma + delta_gamma, x, y)


def accelerations(v_x, v_y, omega, sin_g, cos_g, v_cy, v_c, C_D, C_L, C_M_C, rho,
                  m_l, m_c, s, S, two_R, i2, g):
    """dv_x/dt, dv_y/dt, domega/dt from (A.11)-(A.13): the one place where the equations live.

    Pure arithmetic, so it works on floats (the node's stepper) and on numpy arrays of cases (batch
    sweeps). With cos alpha_c = v_x / v_c and sin alpha_c = -v_cy / v_c the aerodynamic force is
    F_x = -rho/2 S v_c (C_D v_x - C_L v_cy), F_y = -rho/2 S v_c (C_D v_cy + C_L v_x) (no division,
    so v_c = 0 is regular); the moment about L is M_L = -rho/2 S 2R v_c^2 C_M_C - s F_y.
    """
    half_rho_S_vc = 0.5 * rho * S * v_c
    F_x = -half_rho_S_vc * (C_D * v_x - C_L * v_cy)                     # (A.8), (A.10)
    F_y = -half_rho_S_vc * (C_D * v_cy + C_L * v_x)
    M_L = -half_rho_S_vc * v_c * two_R * C_M_C - s * F_y                # moment about L
    m = m_l + m_c
    a_x = (m_l * g * cos_g + F_x - m_c * s * omega * omega) / m         # (A.11)
    b1 = -m_l * g * sin_g + F_y                                         # (A.12) right side
    j = m_c * (i2 + s * s)
    det = m * j - (m_c * s) ** 2                                        # = m_c m_l N (A.29)
    a_y = (j * b1 + m_c * s * M_L) / det                                # dv_y/dt + omega v_x
    domega = (m * M_L + m_c * s * b1) / det                             # (A.12) with (A.13)
    return a_x + omega * v_y, a_y - omega * v_x, domega


class ParachuteModel:
    """The equations of motion for one parameter set: derivative, outputs, equilibrium.

    Everything that does not change during a run is computed here once, so that :meth:`rhs` only
    does the arithmetic of the equations.
    """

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
                self._compiled.advance(state, 0.02, 0)
                self._compiled.run_ahead(0.0, state, 0.02, 1, 1, 1.0, 1.0)
        return self._compiled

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
        """Build :meth:`rhs` as a closure over this model's constants (no attribute look-ups in
        the integrator's inner loop; the node calls it 200,000 times a second)."""
        s, S, two_R, i2, g, m_l = self.s, self.S, self.two_R, self.i2, self.g, self.m_l
        table, isa = self.table, self.isa
        rho_const, altitude0 = self.params.air_density, self.altitude0
        m_c_per_rho = self.params.apparent_mass / RHO0
        sqrt, atan2, sin, cos = math.sqrt, math.atan2, math.sin, math.cos

        def rhs(state) -> tuple:
            """Time derivative of the state (v_x, v_y, omega, gamma, x, y); floats in, tuple out."""
            v_x, v_y, omega, gamma, x, _ = state
            rho = isa_density_scalar(altitude0 - x) if isa else rho_const
            v_cy = v_y - s * omega                                   # (A.17)
            v_c = sqrt(v_x * v_x + v_cy * v_cy)                      # (A.18)
            C_D, C_L, C_M_C = table(atan2(-v_cy, v_x))               # alpha_c (A.20)
            sin_g, cos_g = sin(gamma), cos(gamma)
            dv_x, dv_y, domega = accelerations(
                v_x, v_y, omega, sin_g, cos_g, v_cy, v_c, C_D, C_L, C_M_C, rho,
                m_l, m_c_per_rho * rho, s, S, two_R, i2, g)
            return (dv_x, dv_y, domega, omega,
                    v_x * cos_g - v_y * sin_g, -v_x * sin_g - v_y * cos_g)   # (A.14)-(A.16)
        return rhs

    def derivatives(self, t: float, y: np.ndarray) -> np.ndarray:
        """``rhs`` in the form scipy's ``solve_ivp`` expects."""
        return np.array(self.rhs(y.tolist()))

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

    #: Names of the integrated state and of the output row (the CSV and ``~/state`` columns).
    state_names = STATE_NAMES
    output_names = OUTPUT_NAMES

    def domain_problem(self, state) -> str | None:
        """Why ``state`` is outside what the model can represent, or None: non-finite, diverged
        (speeds beyond :data:`MAX_SPEED` m/s, omega beyond :data:`MAX_OMEGA` rad/s), |gamma| >=
        pi/2, or the relative wind from behind the canopy beyond the coefficient table."""
        v_x, v_y, omega, gamma, x, y = state
        # fast path, every tick: all finite (NaN fails every comparison) and inside the limits
        if (0.0 < v_x <= MAX_SPEED and -MAX_SPEED <= v_y <= MAX_SPEED
                and -MAX_OMEGA <= omega <= MAX_OMEGA and -HALF_PI < gamma < HALF_PI
                and -math.inf < x + y < math.inf):
            return None
        if not all(math.isfinite(v) for v in state):
            return "the state became non-finite"
        if max(abs(v_x), abs(v_y)) > MAX_SPEED or abs(omega) > MAX_OMEGA:
            return (f"the integration diverged (v_x = {v_x:.6g} m/s, v_y = {v_y:.6g} m/s, omega = "
                    f"{omega:.6g} rad/s; limits {MAX_SPEED:g} m/s, {MAX_OMEGA:g} rad/s)")
        if abs(gamma) >= HALF_PI:
            return (f"gamma = {gamma:.6g} rad reached |gamma| >= pi/2 (the canopy is level with "
                    "or below the load; the model does not apply)")
        alpha_c = math.atan2(-(v_y - self.s * omega), v_x)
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
        to the canopy); the twists are earth-frame velocities (A.15, A.16), angular y = omega.
        """
        (_, v, _, _, gamma, omega, beta, _, x, y, v_c, _, _, beta_c, x_c, y_c) = row
        altitude0 = self.altitude0
        qy, qw = math.sin(0.5 * gamma), math.cos(0.5 * gamma)
        # dx'/dt = v cos beta, dy'/dt = -v sin beta (A.15, A.16); the same for the canopy
        return ((y, 0.0, altitude0 - x, 0.0, qy, 0.0, qw),
                (-v * math.sin(beta), 0.0, -v * math.cos(beta), 0.0, omega, 0.0),
                (y_c, 0.0, altitude0 - x_c, 0.0, qy, 0.0, qw),
                (-v_c * math.sin(beta_c), 0.0, -v_c * math.cos(beta_c), 0.0, omega, 0.0))

    # -- the 15 quantities ------------------------------------------------------------------------

    def outputs(self, t, states) -> np.ndarray:
        """The 16 columns of :data:`OUTPUT_NAMES` for times ``t`` (n,) and states (n, 6)."""
        t = np.atleast_1d(np.asarray(t, float))
        y = np.atleast_2d(np.asarray(states, float))
        v_x, v_y, omega, gamma, x, yy = y.T
        s = self.s
        v = np.hypot(v_x, v_y)                                   # (A.19)
        v_cy = v_y - s * omega                                   # (A.17)
        v_c = np.hypot(v_x, v_cy)                                # (A.18)
        alpha_c = np.arctan2(-v_cy, v_x)                         # (A.20)
        alpha = np.arctan2(-v_y, v_x)                            # (A.21)
        beta_c = gamma - alpha_c                                 # (A.22)
        beta = gamma - alpha                                     # (A.23)
        x_c = x - s * np.cos(gamma)                              # (A.24)
        y_c = yy + s * np.sin(gamma)                             # (A.25)
        return np.column_stack([t, v, v_x, v_y, gamma, omega, beta, alpha, x, yy,
                                v_c, v_cy, alpha_c, beta_c, x_c, y_c])

    def output_row(self, t: float, state) -> tuple:
        """The 16 values of :data:`OUTPUT_NAMES` for one state (floats, no numpy; for the node)."""
        v_x, v_y, omega, gamma, x, y = state
        s = self.s
        v_cy = v_y - s * omega
        alpha = math.atan2(-v_y, v_x)
        alpha_c = math.atan2(-v_cy, v_x)
        # sqrt of the sum of squares (not math.hypot): the compiled look-ahead computes the same
        # operations, so both give the same bits
        return (t, math.sqrt(v_x * v_x + v_y * v_y), v_x, v_y, gamma, omega, gamma - alpha, alpha,
                x, y, math.sqrt(v_x * v_x + v_cy * v_cy), v_cy, alpha_c, gamma - alpha_c,
                x - s * math.cos(gamma), y + s * math.sin(gamma))
