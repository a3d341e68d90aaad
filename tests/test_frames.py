"""The frame conventions of DESIGN.md, Eq. 6's mount in particular."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from quadavoid.frames import (
    R_BODY_FROM_CAM,
    invert_pose,
    pose_matrix,
    rotation_from_euler,
    world_from_cam,
)

angles = st.floats(-np.pi, np.pi, allow_nan=False)


def test_mount_optical_axis_is_between_the_arms():
    # Eq. 6: R(−π/2, 0, −π/4). Optical axis → body (cos 45°, sin 45°, 0); image down → body −z;
    # image right → 45° clockwise of body x, seen from above.
    s = np.sqrt(0.5)
    np.testing.assert_allclose(R_BODY_FROM_CAM @ [0, 0, 1], [s, s, 0], atol=1e-15)
    np.testing.assert_allclose(R_BODY_FROM_CAM @ [0, 1, 0], [0, 0, -1], atol=1e-15)
    np.testing.assert_allclose(R_BODY_FROM_CAM @ [1, 0, 0], [s, -s, 0], atol=1e-15)


def test_euler_order_is_z_y_x():
    a, b, c = 0.3, -0.2, 1.1

    def rx(t):
        return np.array([[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])

    def ry(t):
        return np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]])

    def rz(t):
        return np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])

    np.testing.assert_allclose(rotation_from_euler(a, b, c), rz(c) @ ry(b) @ rx(a), atol=1e-15)


@settings(deadline=None)  # a loaded 2-core machine makes per-example timing meaningless
@given(angles, angles, angles)
def test_rotations_are_proper(phi, theta, psi):
    R = rotation_from_euler(phi, theta, psi)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert abs(np.linalg.det(R) - 1) < 1e-12


def test_batched_rotation_equals_single():
    phi, theta, psi = np.array([0.1, 0.2]), np.array([0.3, -0.1]), np.array([1.0, -2.0])
    batch = rotation_from_euler(phi, theta, psi)
    assert batch.shape == (2, 3, 3)
    for i in range(2):
        np.testing.assert_array_equal(batch[i], rotation_from_euler(phi[i], theta[i], psi[i]))


def test_level_body_at_zero_yaw_looks_along_the_diagonal():
    # The paper's A (0,0,3) → D (20,20,3) leg: with ψ = 0 the camera already faces D.
    T_cam = world_from_cam(pose_matrix(np.eye(3), [0, 0, 3]))
    axis = T_cam[:3, :3] @ [0, 0, 1]
    np.testing.assert_allclose(axis, np.array([1, 1, 0]) / np.sqrt(2), atol=1e-15)


def test_invert_pose():
    T = pose_matrix(rotation_from_euler(0.2, -0.4, 2.0), [1.0, -2.0, 3.0])
    np.testing.assert_allclose(invert_pose(T) @ T, np.eye(4), atol=1e-14)
