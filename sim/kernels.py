"""The numba kernels: Eq. 7–9 plant, motors, splitter, Eq. 10 PID, outer loop, RK4, run loop.

One implementation: every kernel works on one vehicle's rows (plain 1-D arrays), and the batch
drivers loop over a leading batch axis calling the same per-vehicle code, so a batch of one and
vehicle ``i`` of a batch of 10 000 execute the same instructions on the same numbers (bit
identical; tested). No fastmath: reassociation would break that.

The drivers take their arrays in four groups, each a :class:`typing.NamedTuple` of arrays that
numba passes as one argument: :class:`Fleet` (what the run changes), :class:`Commands` (what the
vehicles are told), :class:`WindField` (Fig. 9's perturbation) and :class:`Log`; the plant
(Table 3 + motors) and the control settings (Table 1 + outer loop) are one flat vector each,
laid out by the ``P_*`` / ``G_*`` constants of :mod:`quadavoid.sim.params`.

State layout of one vehicle (``NX = 16``)::

    0-2   x, y, z            position in the earth frame E (z up) [m]
    3-5   ẋ, ẏ, ż            velocity in E [m/s]
    6-8   φ, θ, ψ            roll, pitch, yaw; R = Rz(ψ)·Ry(θ)·Rx(φ), body to earth [rad]
    9-11  p, q, r            body angular rates [rad/s]
    12-15 ω1 … ω4            rotor speeds [rad/s]; 1 at +x, 2 at −y, 3 at −x, 4 at +y

Controller state (``NC = 9``): ∫e_z, ∫e_φ, ∫e_θ, ∫e_ψ, the shaped altitude reference z_ref,
the held yaw set-point ψ_hold, and the slew-limited attitude references φ_r, θ_r, ψ_r.

Frames: the optical-axis yaw of the camera mount is :data:`quadavoid.frames.OPTICAL_AXIS_YAW_RAD`
(numba freezes it as a compile-time constant); :func:`wrap_angle`, :func:`heading_from_yaw` and
:func:`yaw_from_heading` are jitted twins of the functions of the same names in
:mod:`quadavoid.frames`, tied to them by tests.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import prange

from quadavoid.frames import OPTICAL_AXIS_YAW_RAD
from quadavoid.jit import njit
from quadavoid.sim.params import (
    G_ABORT_TILT,
    G_CAPTURE,
    G_CLIMB,
    G_CRUISE,
    G_DECEL,
    G_KPOS,
    G_KVEL,
    G_PASS,
    G_PITCH,
    G_REACH,
    G_REACH_V,
    G_ROLL,
    G_SLEW_RP,
    G_SLEW_YAW,
    G_TILT,
    G_TOUCH,
    G_YAW,
    G_Z,
    P_B,
    P_D,
    P_FD,
    P_FDM,
    P_G,
    P_IX,
    P_IY,
    P_IZ,
    P_JR,
    P_K,
    P_KSPEED,
    P_L,
    P_M,
    P_R,
    P_VMAX,
    P_WMAX,
)

NX = 16
NC = 9
NAUX = 13  # logged per step: U1..U4, V1..V4, φ_d, θ_d, ψ_d, z_ref, waypoint index

# Exit status codes (mirrored by quadavoid.sim.simulate.ExitStatus).
RUNNING, REACHED, TIMEOUT, CRASHED, DIVERGED = 0, 1, 2, 3, 4
# Command modes, one per vehicle.
MODE_WAYPOINT = 0  # fly to the current waypoint (yaw so the camera looks at it)
MODE_HEADING = 1  # along the optical axis at ref[1] m/s, yaw to ref[0] (camera heading), hold z
MODE_ATTITUDE = 2  # Eq. 10 only: ref = (φ_d, θ_d, ψ_d, z_d)
MODE_THRUST_TORQUE = 3  # ref = (U1, U2, U3, U4) through the splitter, no feedback
MODE_VOLTAGE = 4  # ref = (V1, V2, V3, V4) straight into the limiter


class Fleet(NamedTuple):
    """What a run changes, one row per vehicle (the kernels write these in place)."""

    x: np.ndarray  # (B, NX) float64 plant state (layout above)
    ctrl: np.ndarray  # (B, NC) float64 controller state (layout above)
    waypoint: np.ndarray  # (B,) int64 index of the waypoint being flown to
    status: np.ndarray  # (B,) int64 exit status (RUNNING, REACHED, ...)
    end_step: np.ndarray  # (B,) int64 steps taken so far


class Commands(NamedTuple):
    """What the vehicles are told to do."""

    waypoints: np.ndarray  # (W, 3) float64, shared by the batch, flown in order
    mode: np.ndarray  # (B,) int64 MODE_* per vehicle
    # (B, 4) float64 the open modes' reference; in MODE_HEADING (heading [rad], speed [m/s], 0, 0)
    ref: np.ndarray


class WindField(NamedTuple):
    """Wind velocity v_w(t) = mean + Σ_k amp·sin(2π·freq·t + phase), per vehicle and axis (E)."""

    mean: np.ndarray  # (B, 3) [m/s]
    amp: np.ndarray  # (B, 3, K) [m/s]
    freq: np.ndarray  # (B, 3, K) [Hz]
    phase: np.ndarray  # (B, 3, K) [rad]


class Log(NamedTuple):
    """Rows logged before every ``every``-th step; row ``step // every − row0`` of this chunk."""

    state: np.ndarray  # (R, B, NX) float64
    aux: np.ndarray  # (R, B, NAUX) float64
    every: int  # log one row every this many steps (0 = no log)
    row0: int  # global index of the chunk's first row


@njit(error_model="numpy")
def wrap_angle(a):
    """Jitted twin of :func:`quadavoid.frames.wrap_angle`: wrap to [−π, π) (the short way)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(error_model="numpy")
def heading_from_yaw(psi):
    """Jitted twin of :func:`quadavoid.frames.heading_from_yaw`: optical-axis heading of yaw ψ."""
    return wrap_angle(psi + OPTICAL_AXIS_YAW_RAD)


@njit(error_model="numpy")
def yaw_from_heading(heading):
    """Jitted twin of :func:`quadavoid.frames.yaw_from_heading`: the yaw ψ that looks along it."""
    return wrap_angle(heading - OPTICAL_AXIS_YAW_RAD)


@njit(error_model="numpy")
def euler_rates(sphi, cphi, sth, cth, p, q, r):
    """Eq. 7: (φ̇, θ̇, ψ̇) from the body rates (p, q, r), given sin/cos of φ and θ."""
    tth = sth / cth
    return (
        p + sphi * tth * q + cphi * tth * r,
        cphi * q - sphi * r,
        (sphi * q + cphi * r) / cth,
    )


@njit(error_model="numpy")
def deriv(x, volt, fw, P, out):
    """ẋ = f(x, V) for one vehicle: Eq. 9 (translation, rotation), Eq. 7 (Euler rates), motors."""
    m = P[P_M]
    b = P[P_B]
    d = P[P_D]
    jr = P[P_JR]
    arm = P[P_L]
    ix = P[P_IX]
    iy = P[P_IY]
    iz = P[P_IZ]
    phi = x[6]
    th = x[7]
    psi = x[8]
    p = x[9]
    q = x[10]
    r = x[11]
    w1 = x[12]
    w2 = x[13]
    w3 = x[14]
    w4 = x[15]
    sphi = math.sin(phi)
    cphi = math.cos(phi)
    sth = math.sin(th)
    cth = math.cos(th)
    spsi = math.sin(psi)
    cpsi = math.cos(psi)
    s1 = w1 * w1
    s2 = w2 * w2
    s3 = w3 * w3
    s4 = w4 * w4
    thrust_over_m = b * (s1 + s2 + s3 + s4) / m
    # Eq. 9 rows 1-3 (accelerations, erratum 4): thrust along R·e3, linear drag f_d, gravity;
    # fw is the wind force (Fig. 9's external perturbation).
    out[0] = x[3]
    out[1] = x[4]
    out[2] = x[5]
    out[3] = (cphi * cpsi * sth + sphi * spsi) * thrust_over_m - P[P_FD] * x[3] / m + fw[0] / m
    out[4] = (cphi * spsi * sth - sphi * cpsi) * thrust_over_m - P[P_FD + 1] * x[4] / m + fw[1] / m
    out[5] = cphi * cth * thrust_over_m - P[P_FD + 2] * x[5] / m - P[P_G] + fw[2] / m
    out[6], out[7], out[8] = euler_rates(sphi, cphi, sth, cth, p, q, r)
    # Eq. 9 rows 4-6: gyroscopic ω×Jω, arm torques, rotational drag f_dm, rotor gyroscopic J_r·Ω_r.
    omega_r = w1 + w3 - w2 - w4
    out[9] = (q * r * (iy - iz) + arm * b * (s4 - s2) - P[P_FDM] * p + jr * q * omega_r) / ix
    out[10] = (p * r * (iz - ix) + arm * b * (s3 - s1) - P[P_FDM + 1] * q - jr * p * omega_r) / iy
    # Yaw torque U4 = d·(ω1² + ω3² − ω2² − ω4²), without the l of the paper's ṙ row: DESIGN.md
    # erratum 8 (d already has a length in it, d/b ≈ 11 mm).
    out[11] = (p * q * (ix - iy) + d * (s1 + s3 - s2 - s4) - P[P_FDM + 2] * r) / iz
    # Fig. 9 block 7: DC motor J_r ω̇ = K (V − K ω)/R − d ω² (armature inductance neglected).
    kk = P[P_K]
    res = P[P_R]
    for j in range(4):
        w = x[12 + j]
        out[12 + j] = (kk * (volt[j] - kk * w) / res - d * w * w) / jr


@njit(error_model="numpy")
def rk4(x, volt, fw, dt, P, xn, k1, k2, k3, k4, xt):
    """One classical RK4 step with the voltages and wind held over the step (zero-order hold)."""
    deriv(x, volt, fw, P, k1)
    h = 0.5 * dt
    for j in range(NX):
        xt[j] = x[j] + h * k1[j]
    deriv(xt, volt, fw, P, k2)
    for j in range(NX):
        xt[j] = x[j] + h * k2[j]
    deriv(xt, volt, fw, P, k3)
    for j in range(NX):
        xt[j] = x[j] + dt * k3[j]
    deriv(xt, volt, fw, P, k4)
    s = dt / 6.0
    for j in range(NX):
        xn[j] = x[j] + s * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@njit(error_model="numpy")
def split(u, P, w2, u_ach):
    """Fig. 9 block 5: invert the thrust/torque map of Eq. 9.

    U1 = bΣω², U2 = lb(ω4²−ω2²), U3 = lb(ω3²−ω1²), U4 = d(ω1²+ω3²−ω2²−ω4²) (U4 without the
    paper's l: DESIGN.md erratum 8).

    Writes the commanded ω² (clipped to [0, ω_max²]) into ``w2`` and the (U1..U4) actually
    produced into ``u_ach``. Priority when saturated: thrust, then roll/pitch (kept symmetric so
    no thrust is lost), then yaw with whatever margin is left — yaw authority (d/b ≈ 1 cm of
    lever) is the weakest and the least urgent.
    """
    b = P[P_B]
    d = P[P_D]
    lb = P[P_L] * b
    wmax2 = P[P_WMAX] * P[P_WMAX]
    base = min(max(u[0] / (4.0 * b), 0.0), wmax2)
    margin = min(base, wmax2 - base)
    roll = min(max(u[1] / (2.0 * lb), -margin), margin)
    pitch = min(max(u[2] / (2.0 * lb), -margin), margin)
    a1 = base - pitch
    a3 = base + pitch
    a2 = base - roll
    a4 = base + roll
    hi = min(wmax2 - max(a1, a3), min(a2, a4))
    lo = max(-min(a1, a3), max(a2, a4) - wmax2)
    yaw = min(max(u[3] / (4.0 * d), lo), hi)
    w2[0] = a1 + yaw
    w2[1] = a2 - yaw
    w2[2] = a3 + yaw
    w2[3] = a4 - yaw
    u_ach[0] = 4.0 * b * base
    u_ach[1] = 2.0 * lb * roll
    u_ach[2] = 2.0 * lb * pitch
    u_ach[3] = 4.0 * d * yaw


@njit(error_model="numpy")
def motor_voltage(w2, x, P, volt):
    """Block 6: steady-state motor inverse (+ optional ESC speed loop), limiter [0, V_max]."""
    kk = P[P_K]
    for j in range(4):
        wc = math.sqrt(max(w2[j], 0.0))
        v = kk * wc + P[P_R] * P[P_D] * wc * wc / kk + P[P_KSPEED] * (wc - x[12 + j])
        volt[j] = min(max(v, 0.0), P[P_VMAX])


@njit(error_model="numpy")
def _integrate(c, j, err, dt, limit, u_cmd, u_ach):
    """Anti-windup: clamp ∫e to ±limit and freeze it while saturation opposes the error."""
    excess = u_cmd - u_ach
    if abs(excess) > 1e-12 * (1.0 + abs(u_cmd)) and excess * err > 0.0:
        return
    c[j] = min(max(c[j] + err * dt, -limit), limit)


@njit(error_model="numpy")
def control(x, c, mode, ref, wp, dt, P, G, u, volt, aux, w2, u_ach):
    """Blocks 2, 4, 5, 6: outer loop → desired attitude → Eq. 10 → splitter → voltages.

    Fills ``u`` (U1..U4 commanded), ``volt`` (limited voltages) and ``aux`` (φ_d, θ_d, ψ_d,
    z_ref); updates the controller state ``c`` in place.
    """
    if mode == MODE_VOLTAGE:
        for j in range(4):
            volt[j] = min(max(ref[j], 0.0), P[P_VMAX])
            u[j] = 0.0
        aux[0] = 0.0
        aux[1] = 0.0
        aux[2] = 0.0
        aux[3] = 0.0
        return
    if mode == MODE_THRUST_TORQUE:
        for j in range(4):
            u[j] = ref[j]
        split(u, P, w2, u_ach)
        motor_voltage(w2, x, P, volt)
        aux[0] = 0.0
        aux[1] = 0.0
        aux[2] = 0.0
        aux[3] = 0.0
        return

    m = P[P_M]
    g = P[P_G]
    phi = x[6]
    th = x[7]
    psi = x[8]
    sphi = math.sin(phi)
    cphi = math.cos(phi)
    sth = math.sin(th)
    cth = math.cos(th)

    if mode == MODE_ATTITUDE:
        phi_d = ref[0]
        th_d = ref[1]
        psi_d = ref[2]
        z_target = ref[3]
    else:
        z_target = wp[2]
        # Block 2, horizontal: a desired velocity, then a desired acceleration.
        if mode == MODE_HEADING:
            # ref[0] is the camera (optical-axis) heading; the vehicle cruises along the optical
            # axis, which the camera mount of Eq. 6 turns away from the body x arm.
            # ref[1] is the speed along it, held to [0, cruise] (a controller may brake).
            c[5] = yaw_from_heading(ref[0])
            heading = heading_from_yaw(psi)
            v_cmd = min(max(ref[1], 0.0), G[G_CRUISE])
            vdx = v_cmd * math.cos(heading)
            vdy = v_cmd * math.sin(heading)
        else:
            ex = wp[0] - x[0]
            ey = wp[1] - x[1]
            dist = math.sqrt(ex * ex + ey * ey)
            # Speed: cruise, braking profile √(2 a s), and a linear law at the very end.
            speed = min(G[G_CRUISE], math.sqrt(2.0 * G[G_DECEL] * dist), G[G_KPOS] * dist)
            if dist > 1e-12:
                vdx = speed * ex / dist
                vdy = speed * ey / dist
            else:
                vdx = 0.0
                vdy = 0.0
            # Point the camera at the target: optical-axis heading = bearing. Inside the capture
            # radius the bearing swings wildly, so the last set-point is kept.
            if dist > G[G_CAPTURE]:
                c[5] = yaw_from_heading(math.atan2(ey, ex))
        psi_d = c[5]
        kv = G[G_KVEL]
        # + f_d·v/m cancels Eq. 9's drag so the velocity loop needs no integral at cruise.
        adx = kv * (vdx - x[3]) + P[P_FD] * x[3] / m
        ady = kv * (vdy - x[4]) + P[P_FD + 1] * x[4] / m
        amax = g * math.tan(G[G_TILT])
        an = math.sqrt(adx * adx + ady * ady)
        if an > amax:
            adx *= amax / an
            ady *= amax / an
        # Rotate into the yaw frame; thrust axis R·e3 there is (cφ sθ, −sφ, cφ cθ) ∝ (a_f, a_l, g).
        spsi = math.sin(psi)
        cpsi = math.cos(psi)
        a_f = adx * cpsi + ady * spsi
        a_l = -adx * spsi + ady * cpsi
        th_d = math.atan(a_f / g)
        phi_d = math.atan(-a_l * math.cos(th_d) / g)
    tilt = G[G_TILT]
    phi_d = min(max(phi_d, -tilt), tilt)
    th_d = min(max(th_d, -tilt), tilt)
    # Set-point shaping: the references φ_r, θ_r, ψ_r follow the desired angles at a bounded
    # slew rate, so that Eq. 10's K_d(φ̇_d − φ̇) gets a finite, exact φ̇_d. Without it (φ̇_d = 0)
    # the Table 1 gains leave a slow closed-loop pole at K_p/K_d ≈ 1.6 rad/s; with it the
    # (K_d s + K_p)/(I s² + K_d s + K_p) loop tracks up to ~200 rad/s.
    lim = G[G_SLEW_RP] * dt
    d_phi = min(max(phi_d - c[6], -lim), lim)
    d_th = min(max(th_d - c[7], -lim), lim)
    d_psi = min(max(wrap_angle(psi_d - c[8]), -G[G_SLEW_YAW] * dt), G[G_SLEW_YAW] * dt)
    c[6] += d_phi
    c[7] += d_th
    c[8] = wrap_angle(c[8] + d_psi)
    phi_r_dot = d_phi / dt
    th_r_dot = d_th / dt
    psi_r_dot = d_psi / dt

    # Altitude reference moves at the climb rate; its slope is ż_d of the erratum-5 D term.
    # The rate tapers as √(2·a·gap) (a = 1 m/s²) so ż_d has no jump when the climb ends: the
    # altitude PID sees no acceleration impulse and the take-off overshoot stays at a few mm.
    gap = z_target - c[4]
    rate = min(G[G_CLIMB], math.sqrt(2.0 * abs(gap)))
    step = rate * dt
    if abs(gap) <= step or abs(gap) < 1e-9:
        c[4] = z_target
        zdot_d = 0.0
    else:
        c[4] += math.copysign(step, gap)
        zdot_d = math.copysign(rate, gap)

    # Eq. 7 Euler rates for the D terms (Eq. 10 differentiates the angles, not p, q, r).
    phi_dot, th_dot, psi_dot = euler_rates(sphi, cphi, sth, cth, x[9], x[10], x[11])

    # Eq. 10 with erratum 5: U1 = m(Kp e + Ki ∫e + Kd(ż_d − ż) + g)/(cθ cφ).
    e_z = c[4] - x[2]
    e_phi = c[6] - phi
    e_th = c[7] - th
    e_psi = wrap_angle(c[8] - psi)
    u[0] = m * (G[G_Z] * e_z + G[G_Z + 1] * c[0] + G[G_Z + 2] * (zdot_d - x[5]) + g) / (cphi * cth)
    u[1] = G[G_ROLL] * e_phi + G[G_ROLL + 1] * c[1] + G[G_ROLL + 2] * (phi_r_dot - phi_dot)
    u[2] = G[G_PITCH] * e_th + G[G_PITCH + 1] * c[2] + G[G_PITCH + 2] * (th_r_dot - th_dot)
    u[3] = G[G_YAW] * e_psi + G[G_YAW + 1] * c[3] + G[G_YAW + 2] * (psi_r_dot - psi_dot)
    split(u, P, w2, u_ach)
    motor_voltage(w2, x, P, volt)
    if x[2] > 0.0:  # resting on the ground is not an error the integrator should fight
        _integrate(c, 0, e_z, dt, G[G_Z + 3], u[0], u_ach[0])
    _integrate(c, 1, e_phi, dt, G[G_ROLL + 3], u[1], u_ach[1])
    _integrate(c, 2, e_th, dt, G[G_PITCH + 3], u[2], u_ach[2])
    _integrate(c, 3, e_psi, dt, G[G_YAW + 3], u[3], u_ach[3])
    aux[0] = phi_d
    aux[1] = th_d
    aux[2] = psi_d
    aux[3] = c[4]


@njit(error_model="numpy")
def wind_force(i, t, P, wind, fw):
    """Vehicle ``i``'s wind velocity at ``t`` turned into the drag force f_d ⊙ v_w [N] (E)."""
    nk = wind.amp.shape[2]
    for a in range(3):
        v = wind.mean[i, a]
        for k in range(nk):
            v += wind.amp[i, a, k] * math.sin(
                2.0 * math.pi * wind.freq[i, a, k] * t + wind.phase[i, a, k]
            )
        fw[a] = P[P_FD + a] * v


@njit(error_model="numpy")
def run_vehicle(i, fleet, cmd, wind, log, P, G, step0, n_steps, dt):
    """Advance vehicle ``i`` up to ``n_steps`` steps from ``step0`` (stops on any exit status).

    ``fleet`` :class:`Fleet`, ``cmd`` :class:`Commands`, ``wind`` :class:`WindField`, ``log``
    :class:`Log`; ``P`` the plant vector (``P_*``), ``G`` the control vector (``G_*``).
    """
    x = fleet.x[i]
    c = fleet.ctrl[i]
    xn = np.empty(NX)
    k1 = np.empty(NX)
    k2 = np.empty(NX)
    k3 = np.empty(NX)
    k4 = np.empty(NX)
    xt = np.empty(NX)
    u = np.empty(4)
    volt = np.empty(4)
    aux = np.empty(4)
    w2 = np.empty(4)
    u_ach = np.empty(4)
    fw = np.zeros(3)
    WP = cmd.waypoints
    n_wp = WP.shape[0]
    mode = cmd.mode[i]
    ref = cmd.ref[i]
    touch = G[G_TOUCH]
    cos_abort = math.cos(G[G_ABORT_TILT])
    wm = wind.mean[i]
    has_wind = wind.amp.shape[2] > 0 or wm[0] != 0.0 or wm[1] != 0.0 or wm[2] != 0.0
    every = log.every
    for k in range(n_steps):
        if fleet.status[i] != RUNNING:
            break
        step = step0 + k
        t = step * dt
        if has_wind:
            wind_force(i, t, P, wind, fw)
        wpi = fleet.waypoint[i]
        control(x, c, mode, ref, WP[wpi], dt, P, G, u, volt, aux, w2, u_ach)
        if every > 0 and step % every == 0:
            row = step // every - log.row0
            for j in range(NX):
                log.state[row, i, j] = x[j]
            for j in range(4):
                log.aux[row, i, j] = u[j]
                log.aux[row, i, 4 + j] = volt[j]
                log.aux[row, i, 8 + j] = aux[j]
            log.aux[row, i, 12] = wpi
        rk4(x, volt, fw, dt, P, xn, k1, k2, k3, k4, xt)
        fleet.end_step[i] = step + 1
        finite = True
        for j in range(NX):
            if not math.isfinite(xn[j]):
                finite = False
        if not finite or math.cos(xn[6]) * math.cos(xn[7]) < cos_abort:
            fleet.status[i] = DIVERGED  # keep the last finite state for the report
            break
        for j in range(NX):
            x[j] = xn[j]
        if x[2] < 0.0:
            if x[5] >= -touch:
                # Resting on the ground: the ground holds the vehicle up (and stops it sliding).
                x[2] = 0.0
                for j in range(3, 6):
                    x[j] = 0.0
                for j in range(9, 12):
                    x[j] = 0.0
            else:
                fleet.status[i] = CRASHED
                break
        if mode == MODE_WAYPOINT or mode == MODE_HEADING:
            w = WP[wpi]
            dx = x[0] - w[0]
            dy = x[1] - w[1]
            dz = x[2] - w[2]
            dist = math.sqrt(dx * dx + dy * dy + dz * dz)
            if wpi < n_wp - 1:
                if dist < G[G_PASS]:
                    fleet.waypoint[i] = wpi + 1
            else:
                speed = math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5])
                if dist < G[G_REACH] and speed < G[G_REACH_V]:
                    fleet.status[i] = REACHED


@njit(error_model="numpy")
def run_batch(fleet, cmd, wind, log, P, G, step0, n_steps, dt):
    """Serial driver over the batch axis (arguments as :func:`run_vehicle`)."""
    for i in range(fleet.x.shape[0]):
        run_vehicle(i, fleet, cmd, wind, log, P, G, step0, n_steps, dt)


@njit(parallel=True, error_model="numpy")
def run_batch_parallel(fleet, cmd, wind, log, P, G, step0, n_steps, dt):
    """Threaded driver: the same per-vehicle code, vehicles spread over cores (no coupling)."""
    for i in prange(fleet.x.shape[0]):
        run_vehicle(i, fleet, cmd, wind, log, P, G, step0, n_steps, dt)


@njit(error_model="numpy")
def deriv_batch(X, V, FW, P, OUT):
    """Batched :func:`deriv` (rows of X, V, FW)."""
    for i in range(X.shape[0]):
        deriv(X[i], V[i], FW[i], P, OUT[i])


@njit(error_model="numpy")
def rk4_batch(X, V, FW, dt, P, OUT):
    """Batched :func:`rk4`."""
    k1 = np.empty(NX)
    k2 = np.empty(NX)
    k3 = np.empty(NX)
    k4 = np.empty(NX)
    xt = np.empty(NX)
    for i in range(X.shape[0]):
        rk4(X[i], V[i], FW[i], dt, P, OUT[i], k1, k2, k3, k4, xt)


@njit(error_model="numpy")
def split_batch(U, P, W2, UACH):
    """Batched :func:`split`."""
    for i in range(U.shape[0]):
        split(U[i], P, W2[i], UACH[i])
