"""Eq. 7–10, Table 1, Table 3, the motors and the limiter against independent references.

References: the paper's text (numbers written out here as the paper prints them), a
first-principles Newton–Euler model (``conftest.newton_euler_rhs``), RotorPy's rigid body, the
closed-form roots of the thrust/torque map, and a linear discrete-time model of the Eq. 10 loops
derived below. None of them calls the simulator's kernels or its parameter packing.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

from quadavoid import frames, sim
from quadavoid.sim import kernels

PAPER = Path(__file__).resolve().parents[3] / "shared" / "paper" / "000_5a2524bd34ac6a45.txt"

# Table 1 as printed: (K_p, K_i, K_d) per row.
TABLE_1 = {"z": (25.0, 10.0, 30.0), "roll": (8.0, 0.02, 5.0), "pitch": (10.0, 0.1, 8.0),
           "yaw": (20.0, 0.1, 15.0)}  # fmt: skip
# Table 3 as printed. Erratum 6: the table calls diag(5.537 5.567 6.354)e-4 "translational f_dm"
# and diag(0.032 0.032 0.048) "rotational f_d"; Eq. 9 (which we follow) uses f_d in the
# translational rows and f_dm in the rotational ones.
TABLE_3 = {"m": 1.017, "g": 9.810, "b": 2.984e-5, "d": 3.232e-7, "J_r": 2.838e-5, "l": 0.182,
           "inertia": (0.0217, 0.022, 0.0397)}  # fmt: skip
F_D_EQ9 = (0.032, 0.032, 0.048)  # Eq. 9's f_dx, f_dy, f_dz [N·s/m]
F_DM_EQ9 = (5.537e-4, 5.567e-4, 6.354e-4)  # Eq. 9's f_dmx, f_dmy, f_dmz [N·m·s/rad]
# Motor and battery (MotorParams; the paper gives none): 380 KV, 0.17 Ω, 4S LiPo.
MOTOR_K = 60.0 / (2.0 * math.pi * 380.0)  # V·s/rad
MOTOR_R = 0.17  # Ω
V_MAX = 14.8  # V


# --- Tables 1 and 3, the motor ------------------------------------------------------------------


def test_table_1_gains_are_the_papers():
    gains = sim.Gains()
    for axis, (kp, ki, kd) in TABLE_1.items():
        a = getattr(gains, axis)
        assert (a.kp, a.ki, a.kd) == (kp, ki, kd), axis


def test_table_3_parameters_are_the_papers():
    quad = sim.QuadParams()
    for name, value in TABLE_3.items():
        assert getattr(quad, name) == value, name
    assert quad.drag_trans == F_D_EQ9 and quad.drag_rot == F_DM_EQ9


@pytest.mark.skipif(not PAPER.is_file(), reason=f"the paper's text is not at {PAPER}")
def test_the_tables_above_are_copied_from_the_papers_text():
    text = PAPER.read_text(encoding="utf-8")
    rows = dict(re.findall(r"^(z|φ|θ|ψ)\t([\d.]+\t[\d.]+\t[\d.]+)\s*$", text, re.M))
    printed = {k: tuple(float(v) for v in row.split("\t")) for k, row in rows.items()}
    assert printed == {"z": TABLE_1["z"], "φ": TABLE_1["roll"], "θ": TABLE_1["pitch"],
                       "ψ": TABLE_1["yaw"]}  # fmt: skip
    assert "Total weight m (kg)\t1.017" in text
    assert "Gravitational acceleration g (m/s ²)\t9.810" in text
    assert "Thrust coefficient b\t$2.984 \\cdot 10^{-5}$" in text
    assert "Drag coefficient d\t$3.232 \\cdot 10^{-7}$" in text
    assert "(kg*m ²)\t$2.838 \\cdot 10^{-5}$" in text  # J_r
    assert "arm length l (m)\t0.182" in text
    assert "diag(0.0217,0.022,0.0397)" in text
    assert "f_{dm}\tdiag(5.537 5.567 6.354)* 10^{-4}" in text
    assert "f_d\tdiag(0.032 0.032 0.048)" in text


def test_hover_speed_and_full_speed_from_table_3_and_the_motor():
    # ω_h: four rotors carry the weight, 4·b·ω_h² = m·g.
    omega_h = math.sqrt(1.017 * 9.81 / (4 * 2.984e-5))
    assert omega_h == pytest.approx(289.1116, abs=1e-4)
    # ω_max: steady state of the motor at V_max, K·(V − K·ω)/R = d·ω² (the positive root).
    a, b, c = 3.232e-7, MOTOR_K**2 / MOTOR_R, -MOTOR_K * V_MAX / MOTOR_R
    omega_max = (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a)
    assert omega_max == pytest.approx(561.5116, abs=1e-4)
    quad, motor = sim.QuadParams(), sim.MotorParams()
    assert (motor.K, motor.R, motor.V_max, motor.k_speed) == (MOTOR_K, MOTOR_R, V_MAX, 0.0)
    assert quad.hover_omega == pytest.approx(omega_h, rel=1e-14)
    assert motor.max_omega(quad) == pytest.approx(omega_max, rel=1e-12)
    # Hover voltage K·ω + R·d·ω²/K and the linearised time constant J_r / (K²/R + 2·d·ω).
    v_h = MOTOR_K * omega_h + MOTOR_R * 3.232e-7 * omega_h**2 / MOTOR_K
    assert v_h == pytest.approx(7.4480, abs=1e-4)
    assert motor.steady_voltage(omega_h, quad) == pytest.approx(v_h, rel=1e-14)
    tau_h = 2.838e-5 / (MOTOR_K**2 / MOTOR_R + 2 * 3.232e-7 * omega_h)
    assert motor.time_constant(omega_h, quad) == pytest.approx(tau_h, rel=1e-14)


def test_full_voltage_spins_the_rotors_to_omega_max_and_the_limiter_clips():
    quad = sim.QuadParams()
    omega_max = sim.MotorParams().max_omega(quad)
    x0 = sim.hover_state((0.0, 0.0, 500.0))
    # 0.3 s is 40 motor time constants: the rotor speed is at its steady state. 20 V and −3 V
    # asked: the limiter of Fig. 9 block 6 passes [0, 14.8 V].
    r = sim.simulate(x0, mode="voltage", ref=(20.0, 20.0, 20.0, 20.0), duration=0.3)
    np.testing.assert_allclose(r.aux[:-1, 4:8], V_MAX, rtol=0, atol=0)
    np.testing.assert_allclose(r.final_state[12:16], 561.5116, atol=1e-3)
    assert omega_max == pytest.approx(561.5116, abs=1e-4)
    r = sim.simulate(x0, mode="voltage", ref=(-3.0, 0.0, -3.0, 0.0), duration=0.01)
    np.testing.assert_array_equal(r.aux[:-1, 4:8], 0.0)
    # The splitter clips ω² to ω_max²: a thrust far beyond 4·b·ω_max² gives every rotor ω_max.
    w, ach = sim.split_commands([1e3, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(w, 561.5116, atol=1e-3)
    assert ach[0] == pytest.approx(4 * 2.984e-5 * 561.5116**2, rel=1e-6)


# --- Eq. 7–9: the right-hand side -------------------------------------------------------------


def _random_states(n: int, seed: int = 11) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = np.empty((n, 16))
    x[:, 0:3] = rng.uniform(-20, 20, (n, 3))
    x[:, 3:6] = rng.uniform(-5, 5, (n, 3))
    x[:, 6:8] = rng.uniform(-1.2, 1.2, (n, 2))  # roll, pitch well inside ±90°
    x[:, 8] = rng.uniform(-math.pi, math.pi, n)
    x[:, 9:12] = rng.uniform(-6, 6, (n, 3))
    x[:, 12:16] = rng.uniform(100, 560, (n, 4))  # unequal rotor speeds: Ω_r ≠ 0
    volt = rng.uniform(0, V_MAX, (n, 4))
    wind = rng.uniform(-1, 1, (n, 3))
    return x, volt, wind


def test_derivative_matches_newton_euler_at_random_states(reference_rhs):
    quad, motor = sim.QuadParams(), sim.MotorParams()
    x, volt, wind = _random_states(300)
    got = sim.derivative(x, volt, quad=quad, motor=motor, wind_force=wind)
    for i in range(len(x)):
        want = reference_rhs(x[i], volt[i], quad=quad, motor=motor, wind_force=wind[i])
        np.testing.assert_allclose(got[i], want, rtol=1e-10, atol=1e-9)


def test_the_random_states_exercise_every_term(reference_rhs):
    """The comparison above would notice a dropped term: each one moves ẋ by far more than the
    tolerance at these states (J_r gyroscopic, both drags, the wind force)."""
    quad, motor = sim.QuadParams(), sim.MotorParams()
    x, volt, wind = _random_states(300)
    full = np.array([reference_rhs(*a, quad=quad, motor=motor, wind_force=w)
                     for *a, w in zip(x, volt, wind, strict=True)])  # fmt: skip
    for changed in (
        sim.QuadParams(J_r=1e-30),  # gyroscopic rotor terms off (and the motors, ignored here)
        sim.QuadParams(drag_trans=(0.0, 0.0, 0.0)),
        sim.QuadParams(drag_rot=(0.0, 0.0, 0.0)),
    ):
        other = np.array([reference_rhs(*a, quad=changed, motor=motor, wind_force=w)
                          for *a, w in zip(x, volt, wind, strict=True)])  # fmt: skip
        assert np.median(np.abs(other - full)[:, 3:12].max(axis=1)) > 1e-3
    no_wind = sim.derivative(x, volt, quad=quad, motor=motor)
    assert np.median(np.abs(no_wind - full)[:, 3:6].max(axis=1)) > 1e-2


def test_euler_rates_satisfy_the_inverse_rows_printed_in_eq_9():
    # Eq. 9's last three rows: p = φ̇ − sθ·ψ̇, q = cφ·θ̇ + sφ·cθ·ψ̇, r = −sφ·θ̇ + cφ·cθ·ψ̇.
    x, volt, _ = _random_states(200, seed=5)
    dx = sim.derivative(x, volt)
    phi, th = x[:, 6], x[:, 7]
    dphi, dth, dpsi = dx[:, 6], dx[:, 7], dx[:, 8]
    np.testing.assert_allclose(dphi - np.sin(th) * dpsi, x[:, 9], atol=1e-10)
    np.testing.assert_allclose(
        np.cos(phi) * dth + np.sin(phi) * np.cos(th) * dpsi, x[:, 10], atol=1e-10
    )
    np.testing.assert_allclose(
        -np.sin(phi) * dth + np.cos(phi) * np.cos(th) * dpsi, x[:, 11], atol=1e-10
    )


def test_rigid_body_matches_rotorpy():
    """RotorPy's Multirotor (quaternion attitude, body-frame wrench) with Table 3's mass, inertia,
    arm, b and d, its rotors placed and spun as ours; its aerodynamics off and our drag and J_r
    set to zero, since RotorPy models neither the same way."""
    pytest.importorskip("rotorpy")
    from rotorpy.vehicles.multirotor import Multirotor
    from scipy.spatial.transform import Rotation

    base = sim.QuadParams()
    quad = sim.QuadParams(J_r=1e-30, drag_trans=(0.0, 0.0, 0.0), drag_rot=(0.0, 0.0, 0.0))
    arm = base.l
    params = {
        "mass": base.m, "Ixx": base.inertia[0], "Iyy": base.inertia[1], "Izz": base.inertia[2],
        "Ixy": 0.0, "Iyz": 0.0, "Ixz": 0.0, "num_rotors": 4,
        "rotor_pos": {"r1": np.array([arm, 0, 0]), "r2": np.array([0, -arm, 0]),
                      "r3": np.array([-arm, 0, 0]), "r4": np.array([0, arm, 0])},
        # RotorPy's yaw moment of rotor i is rotor_directions[i]·k_m·ω_i² on the body.
        "rotor_directions": np.array([1, -1, 1, -1]), "rI": np.zeros(3),
        "c_Dx": 0.0, "c_Dy": 0.0, "c_Dz": 0.0, "k_eta": base.b, "k_m": base.d,
        "k_d": 0.0, "k_z": 0.0, "k_h": 0.0, "k_flap": 0.0, "tau_m": 0.01,
        "rotor_speed_min": 0.0, "rotor_speed_max": 1e4, "motor_noise_std": 0.0,
        "motor_noise_std_ratio": 0.0,
    }  # fmt: skip
    vehicle = Multirotor(params, aero=False)
    x, volt, _ = _random_states(50, seed=3)
    ours = sim.derivative(x, volt, quad=quad)
    for i in range(len(x)):
        q = Rotation.from_euler("ZYX", [x[i, 8], x[i, 7], x[i, 6]]).as_quat()  # Rz·Ry·Rx
        state = {"x": x[i, 0:3], "v": x[i, 3:6], "q": q, "w": x[i, 9:12], "wind": np.zeros(3),
                 "rotor_speeds": x[i, 12:16]}  # fmt: skip
        theirs = vehicle.statedot(state, {"cmd_motor_speeds": x[i, 12:16]}, 1e-3)
        np.testing.assert_allclose(ours[i, 3:6], theirs["vdot"], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(ours[i, 9:12], theirs["wdot"], rtol=1e-9, atol=1e-9)


# --- the splitter (Fig. 9 block 5) ------------------------------------------------------------


def test_splitter_inverts_the_rotor_wrench_of_first_principles():
    quad = sim.QuadParams()
    arm, b, d = quad.l, quad.b, quad.d
    # Wrench per unit ω² of each rotor: thrust b, torque r_i × (b e_z) − s_i·d·e_z.
    pos = arm * np.array([[1.0, 0, 0], [0, -1.0, 0], [-1.0, 0, 0], [0, 1.0, 0]])
    spin = np.array([-1.0, 1.0, -1.0, 1.0])
    A = np.empty((4, 4))
    for i in range(4):
        torque = np.cross(pos[i], [0.0, 0.0, b]) - spin[i] * d * np.array([0.0, 0.0, 1.0])
        A[:, i] = (b, *torque)
    # DESIGN.md's map, literally: U1 = bΣω², U2 = l·b(ω4² − ω2²), U3 = l·b(ω3² − ω1²),
    # U4 = d(ω1² + ω3² − ω2² − ω4²).
    design = np.array([[b, b, b, b], [0, -arm * b, 0, arm * b], [-arm * b, 0, arm * b, 0],
                       [d, -d, d, -d]])  # fmt: skip
    np.testing.assert_allclose(A, design, rtol=1e-15, atol=1e-20)
    rng = np.random.default_rng(2)
    w_true = rng.uniform(150, 450, (100, 4))
    u = (w_true**2) @ A.T
    w, ach = sim.split_commands(u, quad=quad)
    np.testing.assert_allclose(w, w_true, rtol=1e-10)
    np.testing.assert_allclose(ach, u, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(w**2, np.linalg.solve(A, u.T).T, rtol=1e-9)


# --- Eq. 10: the closed loops against a linear model ------------------------------------------


def _linear_loop(kp, ki, kd, gain, drag, tau, dt, v0, n):
    """The Eq. 10 loop of one channel, linearised about hover, exactly as the kernel samples it.

    Plant: y'' = a − drag·y', the actuator a (acceleration) lags its command by the motors'
    first-order τ (J_r·δω̇ = (K²/R + 2·d·ω_h)·(δω_cmd − δω) about hover), the command is held
    over each step (zero-order hold) and computed from the state at the step's start:
    a_cmd = gain·(K_p·e + K_i·∫e + K_d·(0 − y')), e = −y, ∫e advanced by e·dt afterwards.
    Returns y at t = 0, dt, …, (n − 1)·dt for y(0) = 0, y'(0) = v0.
    """
    A = np.array([[0.0, 1.0, 0.0], [0.0, -drag, 1.0], [0.0, 0.0, -1.0 / tau]])
    B = np.array([0.0, 0.0, 1.0 / tau])
    M = np.zeros((4, 4))
    M[:3, :3], M[:3, 3] = A * dt, B * dt
    E = expm(M)
    Phi, Gam = E[:3, :3], E[:3, 3]
    s = np.array([0.0, v0, 0.0])
    integral = 0.0
    out = np.empty(n)
    for k in range(n):
        out[k] = s[0]
        e = -s[0]
        a_cmd = gain * (kp * e + ki * integral - kd * s[1])
        s = Phi @ s + Gam * a_cmd
        integral += e * dt
    return out


def _motor_tau() -> float:
    omega_h = math.sqrt(1.017 * 9.81 / (4 * 2.984e-5))
    return 2.838e-5 / (MOTOR_K**2 / MOTOR_R + 2 * 3.232e-7 * omega_h)


def test_altitude_loop_matches_its_linear_model_and_the_second_order_pd_response():
    v0, z0, dt, n = 0.02, 5.0, 1e-3, 3000
    x0 = sim.hover_state((0.0, 0.0, z0))
    x0[5] = v0  # a vertical kick (K_d·v0 = 0.6 m/s², 6 % of the hover thrust); z_d stays z0
    r = sim.simulate(x0, mode="attitude", ref=(0.0, 0.0, 0.0, z0), duration=n * dt)
    y = r.state[:n, 2] - z0
    kp, ki, kd = TABLE_1["z"]
    drag = F_D_EQ9[2] / TABLE_3["m"]
    lin = _linear_loop(kp, ki, kd, 1.0, drag, _motor_tau(), dt, v0, n)
    peak = np.max(np.abs(lin))
    assert np.max(np.abs(y - lin)) < 0.01 * peak
    # Textbook check with K_i = 0 (a PD loop) and ideal motors: the closed loop is
    # s² + (K_d + f_dz/m)·s + K_p with two real roots, and y = v0·(e^{s1 t} − e^{s2 t})/(s1 − s2)
    # peaks at t_p = ln(s2/s1)/(s1 − s2), then decays as e^{s1 t}. (The peak is flat, so its
    # time is not measured; the motors' lag delays the braking and raises the early rise.)
    s1, s2 = sorted(np.roots([1.0, kd + drag, kp]).real, reverse=True)  # s1 slow, s2 fast
    t_p = math.log(s2 / s1) / (s1 - s2)
    y_p = v0 * (math.exp(s1 * t_p) - math.exp(s2 * t_p)) / (s1 - s2)
    assert s1 == pytest.approx(-0.8564, abs=2e-4) and s2 == pytest.approx(-29.19, abs=0.01)
    assert t_p == pytest.approx(0.1245, abs=1e-3) and y_p == pytest.approx(6.158e-4, abs=1e-6)
    pd = sim.Gains(z=sim.AxisGains(kp, 0.0, kd, sim.Gains().z.i_limit))
    r = sim.simulate(x0, mode="attitude", ref=(0.0, 0.0, 0.0, z0), duration=n * dt, gains=pd)
    t, y = r.t[:n], r.state[:n, 2] - z0
    assert y.max() == pytest.approx(y_p, rel=0.02)  # 1.0 % above it: the motors' lag
    late = (t > 0.5) & (t < 2.5)
    assert np.polyfit(t[late], np.log(y[late]), 1)[0] == pytest.approx(s1, rel=0.03)


def test_eq10_thrust_compensates_the_tilt():
    """Eq. 10 (erratum 5) at a held tilt: U1 = m·g/(cos φ·cos θ) with every error zero, so the
    thrust's vertical share cos φ·cos θ·U1 is exactly the weight and the altitude holds."""
    phi, th, z0 = 0.3, -0.2, 5.0
    x0 = sim.hover_state((0.0, 0.0, z0))
    x0[6], x0[7] = phi, th
    r = sim.simulate(x0, mode="attitude", ref=(phi, th, 0.0, z0), duration=1.0)
    m, g = TABLE_3["m"], TABLE_3["g"]
    assert r.aux[0, 0] == pytest.approx(m * g / (math.cos(phi) * math.cos(th)), rel=1e-12)
    # Uncompensated, the weight would exceed the lift by m·g·(1 − cos φ cos θ) (0.63 m/s²):
    # centimetres of sag within the second; compensated, only the drag of the sideways drift.
    assert np.max(np.abs(r.state[:, 2] - z0)) < 1e-3


def test_eq10_d_terms_differentiate_the_euler_angles():
    """Eq. 10's K_d terms act on φ̇, θ̇, ψ̇ (not on the body rates p, q, r): with every
    reference at the current attitude, U2..U4 = −K_d·(φ̇, θ̇, ψ̇). The Euler rates come from
    the body rates by inverting ω = (φ̇ − sθ·ψ̇, cφ·θ̇ + sφ·cθ·ψ̇, −sφ·θ̇ + cφ·cθ·ψ̇)."""
    phi, th, psi, z0 = 0.2, 0.3, 0.4, 5.0
    omega = np.array([0.1, -0.2, 0.5])
    x0 = sim.hover_state((0.0, 0.0, z0))
    x0[6:9], x0[9:12] = (phi, th, psi), omega
    r = sim.simulate(x0, mode="attitude", ref=(phi, th, psi, z0), duration=0.01)
    sf, cf, st_, ct = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
    body_from_rates = np.array([[1.0, 0.0, -st_], [0.0, cf, sf * ct], [0.0, -sf, cf * ct]])
    rates = np.linalg.solve(body_from_rates, omega)
    kd = np.array([TABLE_1[a][2] for a in ("roll", "pitch", "yaw")])
    np.testing.assert_allclose(r.aux[0, 1:4], -kd * rates, rtol=1e-12)
    assert np.all(np.abs(rates - omega) > 0.02)  # the two readings differ here


def test_roll_loop_matches_its_linear_model():
    p0, dt, n = 0.05, 1e-3, 2000
    x0 = sim.hover_state((0.0, 0.0, 5.0))
    x0[9] = p0  # a roll-rate kick (K_d·p0 = 0.25 N·m, inside the splitter's margin); φ_r stays 0
    r = sim.simulate(x0, mode="attitude", ref=(0.0, 0.0, 0.0, 5.0), duration=n * dt)
    y = r.state[:n, 6]
    kp, ki, kd = TABLE_1["roll"]
    ix = TABLE_3["inertia"][0]
    lin = _linear_loop(kp, ki, kd, 1.0 / ix, F_DM_EQ9[0] / ix, _motor_tau(), dt, p0, n)
    peak = np.max(np.abs(lin))
    assert np.max(np.abs(y - lin)) < 0.01 * peak
    # The slow closed-loop root ≈ −K_p/K_d (the fast one is ≈ −K_d/I_x): after the peak the
    # roll decays as e^{−1.6 t}.
    late = (r.t[:n] > 0.5) & (r.t[:n] < 1.5)
    rate = np.polyfit(r.t[:n][late], np.log(y[late]), 1)[0]
    assert rate == pytest.approx(-kp / kd, rel=0.05)


# --- the jitted twins of quadavoid.frames -----------------------------------------------------


@settings(deadline=None, max_examples=300)
@given(st.floats(-1e4, 1e4, allow_nan=False))
def test_jitted_angle_helpers_equal_frames(a):
    assert kernels.wrap_angle(a) == frames.wrap_angle(a)
    assert kernels.heading_from_yaw(a) == frames.heading_from_yaw(a)
    assert kernels.yaw_from_heading(a) == frames.yaw_from_heading(a)
    assert -math.pi <= kernels.wrap_angle(a) < math.pi


def test_jitted_angle_helpers_on_the_edges():
    for a in (-math.pi, math.pi, 0.0, 3 * math.pi, -3 * math.pi, 1e-300, -1e-300):
        assert kernels.wrap_angle(a) == frames.wrap_angle(a)
    assert kernels.wrap_angle(math.pi) == -math.pi  # [−π, π)
