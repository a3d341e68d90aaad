"""Airframe (Table 3), motor/battery, PID gains (Table 1) and outer-loop settings.

Each group is one frozen dataclass, validated on construction; the numba kernels receive them
packed into flat float64 vectors (:func:`pack_plant`, :func:`pack_control`) whose layouts are
the ``P_*`` / ``G_*`` index constants below — the one place that layout is written down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from quadavoid.errors import QuadavoidError


class SimulationError(QuadavoidError):
    """Bad simulator input (parameters, time step, targets, shapes), caught before anything runs."""


def _check_finite_positive(owner: object, names: tuple[str, ...], *, allow_zero: bool) -> None:
    for name in names:
        value = np.asarray(getattr(owner, name), dtype=float)
        if not np.all(np.isfinite(value)):
            raise SimulationError(f"{type(owner).__name__}.{name} must be finite, got {value}")
        bad = value < 0 if allow_zero else value <= 0
        if np.any(bad):
            kind = "non-negative" if allow_zero else "positive"
            raise SimulationError(f"{type(owner).__name__}.{name} must be {kind}, got {value}")


@dataclass(frozen=True)
class QuadParams:
    """The airframe of Table 3 (SI units; the paper's symbol after each field).

    Erratum 6 — which drag is translational. Table 3 labels the small coefficients
    diag(5.537, 5.567, 6.354)e-4 "translational f_dm" and diag(0.032, 0.032, 0.048) "rotational
    f_d", while Eq. 9 divides f_dx by m in the ẍ row and f_dmx by I_x in the ṗ row. We follow
    Eq. 9: ``f_d = diag(0.032, 0.032, 0.048)`` N·s/m is translational and
    ``f_dm = diag(5.537, 5.567, 6.354)e-4`` N·m·s/rad is rotational. Reasons: (1) the equations
    are what the paper simulated, the table's labels are prose; (2) the subscript "m" reads as
    "moment" and sits on the rows of the moment equation; (3) magnitudes: 0.032 N·s/m on 1.017 kg
    is a translational time constant of 32 s (a small but visible drag at a few m/s, comparable
    to the linear drag fitted to small quadrotors), and 5.5e-4 N·m·s/rad on I_x = 0.0217 kg·m²
    a weak rotational damping (39 s); the swapped reading would make translational drag
    negligible (1800 s) while damping body rates in 0.7 s, i.e. a vehicle that coasts forever yet
    barely rotates on its own.
    The test ``test_erratum6_drag_reading`` pins this choice.
    """

    m: float = 1.017  # m, total mass [kg]
    g: float = 9.81  # g, gravitational acceleration [m/s²]
    b: float = 2.984e-5  # b, thrust coefficient: F_i = b·ω_i² [N·s²/rad²]
    d: float = 3.232e-7  # d, rotor drag (yaw) coefficient: M_i = d·ω_i² [N·m·s²/rad²]
    J_r: float = 2.838e-5  # J_r, rotor + propeller inertia about its spin axis [kg·m²]
    l: float = 0.182  # noqa: E741 — l, arm length, centre to rotor axis [m]
    inertia: tuple[float, float, float] = (0.0217, 0.022, 0.0397)  # J = diag(I_x, I_y, I_z) [kg·m²]
    # f_d (Eq. 9 rows ẍ, ÿ, z̈): translational drag, earth axes [N·s/m]; see erratum 6 above.
    drag_trans: tuple[float, float, float] = (0.032, 0.032, 0.048)
    # f_dm (Eq. 9 rows ṗ, q̇, ṙ): rotational drag, body axes [N·m·s/rad]; see erratum 6 above.
    drag_rot: tuple[float, float, float] = (5.537e-4, 5.567e-4, 6.354e-4)

    def __post_init__(self) -> None:
        for name in ("inertia", "drag_trans", "drag_rot"):
            if np.shape(getattr(self, name)) != (3,):
                raise SimulationError(f"QuadParams.{name} must have 3 entries")
        _check_finite_positive(self, ("m", "g", "b", "d", "J_r", "l", "inertia"), allow_zero=False)
        _check_finite_positive(self, ("drag_trans", "drag_rot"), allow_zero=True)

    @property
    def hover_omega(self) -> float:
        """ω_h = √(m g / 4 b): each rotor's speed in hover [rad/s] (289.11 for Table 3)."""
        return math.sqrt(self.m * self.g / (4.0 * self.b))


@dataclass(frozen=True)
class MotorParams:
    """DC motor + battery of Fig. 9 blocks 6–7 (the paper gives none of these numbers).

    Model (armature inductance neglected: its L/R ≈ 0.1 ms is far below the mechanical time
    constant): ``J_r ω̇ = K_t·i − d·ω²`` with ``i = (V − K_e·ω)/R`` and ``K_t = K_e = K`` in SI
    units; the voltage limiter clips ``V`` to ``[0, V_max]``.

    Values — a 380 KV outrunner of the T-Motor MN3508 class on a 4S LiPo, the usual propulsion
    for a ~1 kg quadrotor with 12–13" propellers (the thrust b·ω² = 2.5 N per rotor at
    ω_h = 289 rad/s = 2762 rpm is a 12–13" propeller's hover point):

    * ``K = 60 / (2π·380) = 0.02513 V·s/rad`` — the motor's rated KV of 380 rpm/V;
    * ``V_max = 14.8 V`` — a 4S LiPo at its nominal 3.7 V per cell;
    * ``R = 0.17 Ω`` — phase resistance typical of 35xx-class 380 KV motors (manufacturers list
      0.1–0.2 Ω); not taken from one verified datasheet, and it barely matters: the I·R drop at
      hover is 0.18 V of 7.45 V.

    Consequences (checked in tests): hover needs V_h = K·ω_h + R·d·ω_h²/K = 7.45 V = 50 % of
    V_max; full voltage spins a rotor to ω_max = 561.5 rad/s (3.77× the hover thrust per rotor,
    thrust-to-weight 3.77);
    the linearised motor time constant ``τ = J_r / (K²/R + 2 d ω)`` is 7.3 ms at hover and 7.0 ms
    at full speed.
    """

    K: float = 60.0 / (2.0 * math.pi * 380.0)  # K_e = K_t, back-EMF / torque constant [V·s/rad]
    R: float = 0.17  # R, phase resistance [Ω]
    V_max: float = 14.8  # V_max, battery voltage, the limiter's upper bound [V]
    # ESC speed-loop gain: V = V_ss(ω_cmd) + k_speed·(ω_cmd − ω). 0 = open-loop voltage command
    # (the steady-state inverse of the motor), as a plain ESC driven by duty cycle does.
    k_speed: float = 0.0  # [V·s/rad]

    def __post_init__(self) -> None:
        _check_finite_positive(self, ("K", "R", "V_max"), allow_zero=False)
        _check_finite_positive(self, ("k_speed",), allow_zero=True)

    def steady_voltage(self, omega: float, quad: QuadParams) -> float:
        """The voltage that holds a rotor at ``omega``: ``K ω + R d ω² / K`` [V]."""
        return self.K * omega + self.R * quad.d * omega * omega / self.K

    def max_omega(self, quad: QuadParams) -> float:
        """Steady rotor speed at V_max: root of ``d ω² + (K²/R) ω − K V_max / R = 0`` [rad/s]."""
        a, bb, c = quad.d, self.K * self.K / self.R, -self.K * self.V_max / self.R
        return (-bb + math.sqrt(bb * bb - 4.0 * a * c)) / (2.0 * a)

    def time_constant(self, omega: float, quad: QuadParams) -> float:
        """Linearised motor time constant at ``omega`` [s] (a speed-loop gain shortens it)."""
        damping = self.K * self.K / self.R + 2.0 * quad.d * omega + self.K * self.k_speed / self.R
        return quad.J_r / damping


@dataclass(frozen=True)
class AxisGains:
    """One PID channel of Eq. 10."""

    kp: float
    ki: float
    kd: float
    # Anti-windup clamp on the integral ∫e dt (units of the error × s); the integrator also stops
    # while the mixer saturates in the direction the error pushes (conditional integration).
    i_limit: float

    def __post_init__(self) -> None:
        _check_finite_positive(self, ("kp", "ki", "kd", "i_limit"), allow_zero=True)


@dataclass(frozen=True)
class Gains:
    """Table 1 (Eq. 10 coefficients) and the outer loop (Fig. 9 block 2) that feeds it.

    Eq. 10 is used with the erratum-5 fixes: ``U1 = m (K_pz e_z + K_iz ∫e_z + K_dz (ż_d − ż) + g)
    / (cos θ cos φ)``, where z_d is the altitude reference moving toward the target at
    ``climb_rate`` and ż_d its slope. For the attitude channels φ_d, θ_d, ψ_d in Eq. 10 are
    slew-shaped references: they follow the desired angles of the outer loop (which jump when a
    waypoint or a heading changes) at no more than ``slew_roll_pitch`` / ``slew_yaw``, and
    φ̇_d, θ̇_d, ψ̇_d are their exact slopes over the step — finite, so the D term never sees the
    derivative of a jump, yet not zero, so the closed loop tracks a moving reference without the
    lag of derivative-on-measurement.
    """

    # Table 1 row z; U1 in N after × m. |K_iz ∫e| ≤ 1 m/s²: gravity is fed forward, so the
    # integral only trims model error and wind, never the weight.
    z: AxisGains = AxisGains(25.0, 10.0, 30.0, 0.1)
    roll: AxisGains = AxisGains(8.0, 0.02, 5.0, 0.5)  # Table 1 row φ; U2 in N·m
    pitch: AxisGains = AxisGains(10.0, 0.1, 8.0, 0.5)  # Table 1 row θ; U3 in N·m
    yaw: AxisGains = AxisGains(20.0, 0.1, 15.0, 0.5)  # Table 1 row ψ; U4 in N·m
    # --- outer loop (block 2): target point or heading → desired roll and pitch ---
    k_pos: float = 0.8  # position error → desired velocity [1/s]
    k_vel: float = 2.5  # velocity error → desired acceleration [1/s]
    cruise_speed: float = 1.5  # horizontal speed along the optical axis [m/s]
    decel: float = 0.6  # braking deceleration used to shape the approach speed √(2 a s) [m/s²]
    climb_rate: float = 1.0  # the altitude reference moves toward the target at this rate [m/s]
    max_tilt: float = math.radians(25.0)  # desired roll/pitch limit [rad]
    # Set-point shaping for Eq. 10's φ̇_d, θ̇_d, ψ̇_d: the attitude references move toward the
    # desired angles no faster than this. K_d × slew must stay within the torque the rotors can
    # give (roll/pitch ≈ 0.9 N·m, yaw ≈ 0.1 N·m around hover) or the D term saturates.
    slew_roll_pitch: float = 1.0  # [rad/s]
    slew_yaw: float = 0.5  # [rad/s]
    capture_radius: float = 1.0  # inside it the yaw set-point is frozen (bearing ill-defined) [m]
    # --- waypoint logic ---
    pass_tol: float = 0.3  # an intermediate waypoint counts as passed inside this distance [m]
    reach_tol: float = 0.1  # the final waypoint counts as reached inside this distance... [m]
    reach_speed: float = 0.1  # ... at a speed below this [m/s]

    def __post_init__(self) -> None:
        for f in fields(self):
            if isinstance(getattr(self, f.name), float):
                _check_finite_positive(self, (f.name,), allow_zero=False)
        if not 0.0 < self.max_tilt < math.radians(80.0):
            raise SimulationError("Gains.max_tilt must be in (0, 80°)")


@dataclass(frozen=True)
class SimOptions:
    """Integrator and run settings.

    ``dt`` = 1 ms: the fastest dynamics are the motors (τ ≈ 7 ms, :class:`MotorParams`) and the
    yaw loop's derivative pole (K_dψ/I_z ≈ 380 rad/s, 2.6 ms); at dt = 1 ms RK4's local error on
    ``exp(−dt/τ)`` is (dt/τ)⁵/120 ≈ 1e-7 and |λ·dt| ≤ 0.4 is far inside RK4's stability limit
    (2.78). ``dt`` above ``τ_min / 4`` is refused (:func:`validate_dt`).
    """

    dt: float = 1e-3  # integration and control step [s]
    timeout: float = 60.0  # a run stops with TIMEOUT after this much simulated time [s]
    touch_speed: float = 0.5  # ground contact slower than this is resting, faster is a crash [m/s]
    max_tilt_abort: float = math.radians(80.0)  # beyond this tilt the run stops as DIVERGED [rad]
    log_every: int = 1  # log one row every this many steps (0 = no log)
    decision_period: float = 1.0 / 30.0  # heading_source is asked once per camera frame [s]

    def __post_init__(self) -> None:
        _check_finite_positive(
            self, ("dt", "timeout", "touch_speed", "decision_period"), allow_zero=False
        )
        if self.log_every < 0:
            raise SimulationError("SimOptions.log_every must be >= 0")


def validate_dt(dt: float, quad: QuadParams, motor: MotorParams) -> None:
    """Refuse a step that RK4 cannot resolve: dt must be ≤ a quarter of the fastest motor τ."""
    if not (np.isfinite(dt) and dt > 0.0):
        raise SimulationError(f"dt must be a positive finite number of seconds, got {dt}")
    tau_min = motor.time_constant(motor.max_omega(quad), quad)
    if dt > tau_min / 4.0:
        raise SimulationError(
            f"dt = {dt * 1e3:.3g} ms is too large for the motor time constant "
            f"τ = {tau_min * 1e3:.3g} ms: use dt <= {tau_min / 4.0 * 1e3:.3g} ms"
        )


# --- flat layouts the numba kernels read --------------------------------------------------------
P_M, P_G, P_B, P_D, P_JR, P_L = 0, 1, 2, 3, 4, 5
P_IX, P_IY, P_IZ = 6, 7, 8
P_FD = 9  # 9, 10, 11: f_dx, f_dy, f_dz
P_FDM = 12  # 12, 13, 14: f_dmx, f_dmy, f_dmz
P_K, P_R, P_VMAX, P_WMAX, P_KSPEED = 15, 16, 17, 18, 19
P_SIZE = 20

G_Z, G_ROLL, G_PITCH, G_YAW = 0, 4, 8, 12  # each: kp, ki, kd, i_limit
G_KPOS, G_KVEL, G_CRUISE, G_DECEL, G_CLIMB, G_TILT, G_CAPTURE = 16, 17, 18, 19, 20, 21, 22
G_PASS, G_REACH, G_REACH_V, G_TOUCH, G_ABORT_TILT = 23, 24, 25, 26, 27
G_SLEW_RP, G_SLEW_YAW = 28, 29
G_SIZE = 30


def pack_plant(quad: QuadParams, motor: MotorParams) -> np.ndarray:
    """Table 3 + motor as the kernels' flat vector (layout ``P_*``)."""
    p = np.zeros(P_SIZE)
    p[[P_M, P_G, P_B, P_D, P_JR, P_L]] = quad.m, quad.g, quad.b, quad.d, quad.J_r, quad.l
    p[P_IX : P_IX + 3] = quad.inertia
    p[P_FD : P_FD + 3] = quad.drag_trans
    p[P_FDM : P_FDM + 3] = quad.drag_rot
    p[[P_K, P_R, P_VMAX, P_KSPEED]] = motor.K, motor.R, motor.V_max, motor.k_speed
    p[P_WMAX] = motor.max_omega(quad)
    return p


def pack_control(gains: Gains, options: SimOptions) -> np.ndarray:
    """Table 1 + outer loop + stop rules as the kernels' flat vector (layout ``G_*``)."""
    g = np.zeros(G_SIZE)
    for base, axis in (
        (G_Z, gains.z),
        (G_ROLL, gains.roll),
        (G_PITCH, gains.pitch),
        (G_YAW, gains.yaw),
    ):
        g[base : base + 4] = axis.kp, axis.ki, axis.kd, axis.i_limit
    g[G_KPOS], g[G_KVEL], g[G_CRUISE], g[G_DECEL] = (
        gains.k_pos,
        gains.k_vel,
        gains.cruise_speed,
        gains.decel,
    )
    g[G_CLIMB], g[G_TILT], g[G_CAPTURE] = gains.climb_rate, gains.max_tilt, gains.capture_radius
    g[G_PASS], g[G_REACH], g[G_REACH_V] = gains.pass_tol, gains.reach_tol, gains.reach_speed
    g[G_TOUCH], g[G_ABORT_TILT] = options.touch_speed, options.max_tilt_abort
    g[G_SLEW_RP], g[G_SLEW_YAW] = gains.slew_roll_pitch, gains.slew_yaw
    return g
