"""Plant checks against closed-form answers: hover, free fall, pure yaw torque, erratum 6."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadavoid import sim
from quadavoid.sim import MotorParams, QuadParams, SimOptions


def test_hover_speed_voltage_and_hold():
    quad, motor = QuadParams(), MotorParams()
    omega_h = math.sqrt(quad.m * quad.g / (4 * quad.b))
    assert quad.hover_omega == pytest.approx(omega_h, rel=1e-15)
    assert quad.hover_omega == pytest.approx(289.11, abs=0.01)  # 2761 rpm
    # Hover needs about half of V_max (a margin for climbing and for control).
    v_h = motor.steady_voltage(omega_h, quad)
    assert 0.40 < v_h / motor.V_max < 0.60
    assert v_h / motor.V_max == pytest.approx(0.5032, abs=1e-3)

    r = sim.simulate(
        sim.hover_state((0.0, 0.0, 1.0)), mode="attitude", ref=(0, 0, 0, 1.0), duration=10.0
    )
    assert r.exit_status() is sim.ExitStatus.TIMEOUT  # fixed-duration run ended normally
    assert r.t[-1] == pytest.approx(10.0)
    assert np.max(np.abs(r.state[:, 2] - 1.0)) < 1e-9  # hover is an equilibrium
    np.testing.assert_allclose(r.state[:, 12:16], omega_h, rtol=1e-9)
    np.testing.assert_allclose(r.aux[:-1, 4:8], v_h, rtol=1e-9)  # logged motor voltages


def test_hover_from_perturbed_start_settles():
    x0 = sim.hover_state((0.0, 0.0, 1.0))
    x0[2] = 1.05  # 5 cm high, rotors at hover speed
    x0[9] = 0.3  # and a roll-rate kick
    r = sim.simulate(x0, mode="attitude", ref=(0, 0, 0, 1.0), duration=10.0)
    late = r.t > 5.0
    assert np.max(np.abs(r.state[late, 2] - 1.0)) < 0.01
    assert np.max(np.abs(r.state[late, 6])) < math.radians(0.5)


def _free_fall(quad: QuadParams, t_end: float = 3.0):
    x0 = np.zeros(16)
    x0[2] = 100.0  # motors off, rotors still: nothing but gravity and drag
    return sim.simulate(x0, mode="voltage", ref=(0, 0, 0, 0), duration=t_end, quad=quad)


def test_free_fall_without_drag_is_g_t2_over_2():
    r = _free_fall(QuadParams(drag_trans=(0.0, 0.0, 0.0)))
    z_exact = 100.0 - 0.5 * 9.81 * r.t**2
    assert np.max(np.abs(r.state[:, 2] - z_exact)) < 1e-9
    np.testing.assert_array_equal(r.state[:, 0:2], 0.0)


def test_free_fall_with_drag_matches_the_linear_drag_solution():
    quad = QuadParams()
    r = _free_fall(quad)
    k = quad.drag_trans[2] / quad.m
    t = r.t
    z_drag = 100.0 - (quad.g / k) * t + (quad.g / k**2) * (1.0 - np.exp(-k * t))
    assert np.max(np.abs(r.state[:, 2] - z_drag)) < 1e-8
    # The gap to z0 − g t²/2 is the drag term, ≈ g k t³ / 6 to first order (2.08 m after 3 s).
    gap = r.state[-1, 2] - (100.0 - 0.5 * quad.g * t[-1] ** 2)
    assert gap == pytest.approx(quad.g * k * t[-1] ** 3 / 6.0, rel=0.05)


@pytest.mark.parametrize("sign", [+1.0, -1.0])
def test_pure_yaw_torque_turns_yaw_only(sign):
    quad = QuadParams()
    u = (quad.m * quad.g, 0.0, 0.0, sign * 0.01)  # U4 = ±0.01 N·m, thrust = weight
    r = sim.simulate(sim.hover_state((0, 0, 1.0)), mode="thrust_torque", ref=u, duration=2.0)
    psi = r.state[:, 8]
    assert np.sign(psi[-1]) == sign and abs(psi[-1]) > 0.2  # r > 0 ⇔ ψ increases (Eq. 9 ṙ row)
    assert np.all(np.diff(sign * psi) >= 0)
    np.testing.assert_array_equal(r.state[:, 0:2], 0.0)  # x, y untouched, exactly
    np.testing.assert_array_equal(r.state[:, 6:8], 0.0)  # no roll or pitch
    # z: Σω² is commanded constant; only the motors' nonlinear transient moves it (< 1 mm).
    assert np.max(np.abs(r.state[:, 2] - 1.0)) < 1e-3


def test_split_commands_inverts_the_thrust_torque_map():
    quad = QuadParams()
    u = np.array([[10.0, 0.05, -0.08, 0.01], [9.0, -0.2, 0.1, -0.02]])
    w, ach = sim.split_commands(u, quad=quad)
    w2 = w**2
    back = np.column_stack([
        quad.b * w2.sum(axis=1),
        quad.l * quad.b * (w2[:, 3] - w2[:, 1]),
        quad.l * quad.b * (w2[:, 2] - w2[:, 0]),
        quad.d * (w2[:, 0] + w2[:, 2] - w2[:, 1] - w2[:, 3]),
    ])  # fmt: skip
    np.testing.assert_allclose(back, u, rtol=1e-12)
    np.testing.assert_allclose(ach, u, rtol=1e-12)
    # A yaw demand beyond the rotors' margin is cut; thrust and roll/pitch are kept.
    w, ach = sim.split_commands([10.0, 0.0, 0.0, 5.0], quad=quad)
    assert ach[0] == pytest.approx(10.0) and 0 < ach[3] < 5.0
    assert np.all(w >= 0)


def test_erratum6_drag_reading():
    """Eq. 9's reading: f_d = diag(0.032, 0.032, 0.048) translational, f_dm = 5.5e-4 rotational."""
    quad = QuadParams()
    assert quad.drag_trans == (0.032, 0.032, 0.048)
    assert quad.drag_rot == (5.537e-4, 5.567e-4, 6.354e-4)
    x = sim.hover_state((0, 0, 5.0))
    x[3] = 2.0  # moving at 2 m/s along x
    x[11] = 1.0  # spinning at 1 rad/s about z
    v = sim.MotorParams().steady_voltage(quad.hover_omega, quad)
    dx = sim.derivative(x, [v] * 4, quad=quad)
    assert dx[3] == pytest.approx(-0.032 * 2.0 / quad.m, rel=1e-12)
    assert dx[11] == pytest.approx(-6.354e-4 * 1.0 / quad.inertia[2], rel=1e-12)


def test_motor_time_constant_and_dt_choice():
    quad, motor = QuadParams(), MotorParams()
    tau_h = motor.time_constant(quad.hover_omega, quad)
    assert tau_h == pytest.approx(7.27e-3, rel=0.01)
    assert motor.max_omega(quad) == pytest.approx(561.5, abs=0.5)
    assert SimOptions().dt <= tau_h / 5  # default 1 ms resolves the motors


def test_kernel_thrust_axis_is_the_third_column_of_frames_rotation():
    # The numba kernels write R(φ, θ, ψ) out in scalar form; quadavoid.frames holds the one
    # reference. With drag off and rotors at a common speed, the acceleration is the thrust
    # along R's third column plus gravity: compare both for random attitudes.
    from quadavoid.frames import rotation_from_euler

    quad = sim.QuadParams(drag_trans=(0.0, 0.0, 0.0))
    rng = np.random.default_rng(7)
    for _ in range(20):
        x = np.zeros(16)
        x[6:9] = rng.uniform(-0.6, 0.6, 3)
        x[12:16] = 300.0
        acc = sim.derivative(x, np.zeros(4), quad=quad)[3:6]
        thrust = 4 * quad.b * 300.0**2 / quad.m
        expected = thrust * rotation_from_euler(*x[6:9])[:, 2] - [0.0, 0.0, quad.g]
        np.testing.assert_allclose(acc, expected, atol=1e-9)
