"""A reference model of the plant written from first principles, for tests that check Eq. 7–9.

Nothing here imports the simulator's kernels or its parameter packing: the vehicle is a rigid
body with four rotors at known positions and spin directions, and every term is built from
vectors and matrices (Newton–Euler in vector form), not from the scalar rows of Eq. 9.
"""

from __future__ import annotations

import numpy as np
import pytest

E_Z = np.array([0.0, 0.0, 1.0])


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def attitude(phi: float, theta: float, psi: float) -> np.ndarray:
    """Body to earth, R = Rz(ψ)·Ry(θ)·Rx(φ) (DESIGN.md, Conventions)."""
    return rot_z(psi) @ rot_y(theta) @ rot_x(phi)


def euler_rate_matrix(phi: float, theta: float) -> np.ndarray:
    """W with ω_body = W·(φ̇, θ̇, ψ̇) for R = Rz(ψ)Ry(θ)Rx(φ).

    From Rᵀ·Ṙ = [ω]×: φ̇ turns about body x; θ̇ about Rz·Ry's y axis, seen in the body as
    Rx(φ)ᵀ·e_y; ψ̇ about earth z, seen in the body as Rx(φ)ᵀ·Ry(θ)ᵀ·e_z.
    """
    return np.column_stack(
        [
            [1.0, 0.0, 0.0],
            rot_x(phi).T @ np.array([0.0, 1.0, 0.0]),
            rot_x(phi).T @ rot_y(theta).T @ E_Z,
        ]
    )


def rotor_layout(arm: float) -> tuple[np.ndarray, np.ndarray]:
    """Rotor hub positions (4, 3) in the body frame and spin directions s_i (along body z).

    Rotor 1 at +x, 2 at −y, 3 at −x, 4 at +y (DESIGN.md). Spins: the motor drives its rotor
    against the air's drag torque d·ω², so the body feels −s_i·d·ω_i²·e_z; U4 =
    d·(ω1² + ω3² − ω2² − ω4²) then means rotors 1 and 3 spin about −z, 2 and 4 about +z.
    """
    pos = arm * np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    spin = np.array([-1.0, 1.0, -1.0, 1.0])
    return pos, spin


def body_wrench(omega_rotors: np.ndarray, b: float, d: float, arm: float):
    """Thrust (body z) and torque (body) of the four rotors: Σ r_i × F_i − Σ s_i·d·ω_i²·e_z."""
    pos, spin = rotor_layout(arm)
    forces = b * omega_rotors[:, None] ** 2 * E_Z  # (4, 3)
    torque = np.cross(pos, forces).sum(axis=0) - d * np.sum(spin * omega_rotors**2) * E_Z
    return forces.sum(axis=0), torque


def newton_euler_rhs(x, volt, *, quad, motor, wind_force=(0.0, 0.0, 0.0)) -> np.ndarray:
    """ẋ for the 16-state layout of the simulator, from first principles.

    m·a = R·F_B − m·g·e_z − f_d ⊙ v + f_w  (drag on earth-frame velocity, Eq. 9's reading)
    J·ω̇ = τ − f_dm ⊙ ω − ω × (J·ω + Σ h_i),  h_i = J_r·s_i·ω_i·e_z  (rotor angular momentum;
          like Eq. 9, the reaction to the rotors' own acceleration J_r·Σ s_i·ω̇_i is neglected)
    (φ̇, θ̇, ψ̇) = W⁻¹·ω  (Eq. 7 from the rotation, not from its printed rows)
    J_r·ω̇_i = K·(V_i − K·ω_i)/R − d·ω_i²  (DC motor, armature inductance neglected)
    """
    x = np.asarray(x, dtype=float)
    vel, eul, omega, w = x[3:6], x[6:9], x[9:12], x[12:16]
    R = attitude(*eul)
    force_b, torque_b = body_wrench(w, quad.b, quad.d, quad.l)
    m, g = quad.m, quad.g
    acc = (
        R @ force_b
        - m * g * E_Z
        - np.asarray(quad.drag_trans) * vel
        + np.asarray(wind_force, dtype=float)
    ) / m
    J = np.diag(quad.inertia)
    _, spin = rotor_layout(quad.l)
    h_rotors = quad.J_r * np.sum(spin * w) * E_Z
    torque = torque_b - np.asarray(quad.drag_rot) * omega - np.cross(omega, J @ omega + h_rotors)
    omega_dot = np.linalg.solve(J, torque)
    eul_dot = np.linalg.solve(euler_rate_matrix(eul[0], eul[1]), omega)
    w_dot = (motor.K * (np.asarray(volt) - motor.K * w) / motor.R - quad.d * w**2) / quad.J_r
    return np.concatenate([vel, acc, eul_dot, omega_dot, w_dot])


@pytest.fixture
def reference_rhs():
    """The first-principles ``newton_euler_rhs(x, volt, *, quad, motor, wind_force)``."""
    return newton_euler_rhs


@pytest.fixture
def reference_attitude():
    """``attitude(φ, θ, ψ)`` built from elementary rotations."""
    return attitude
