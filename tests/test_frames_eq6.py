"""Eq. 6 and the attitude convention R(φ, θ, ψ) = Rz(ψ) Ry(θ) Rx(φ)."""

from __future__ import annotations

import numpy as np
import pytest

from quadavoid.frames import (
    R_BODY_FROM_CAM,
    base_from_cam,
    points_in_base_from_cam,
    rotation_from_euler,
)

S45 = np.sqrt(0.5)


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_euler_is_zyx_and_vectorized():
    phi, theta, psi = 0.3, -0.2, 1.1
    np.testing.assert_allclose(
        rotation_from_euler(phi, theta, psi), _rz(psi) @ _ry(theta) @ _rx(phi), atol=1e-15
    )
    R = rotation_from_euler(np.zeros(5), np.zeros(5), np.linspace(0, 1, 5))
    assert R.shape == (5, 3, 3)
    np.testing.assert_allclose(R[-1], _rz(1.0), atol=1e-15)
    # yaw +90° turns body x into earth y
    np.testing.assert_allclose(
        rotation_from_euler(0, 0, np.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-15
    )


def test_mount_optical_axis_between_two_arms():
    np.testing.assert_allclose(R_BODY_FROM_CAM @ [0, 0, 1], [S45, S45, 0], atol=1e-15)


def test_mount_image_down_is_body_minus_z():
    np.testing.assert_allclose(R_BODY_FROM_CAM @ [0, 1, 0], [0, 0, -1], atol=1e-15)


def test_mount_image_right_and_handedness():
    np.testing.assert_allclose(R_BODY_FROM_CAM @ [1, 0, 0], [S45, -S45, 0], atol=1e-15)
    assert np.isclose(np.linalg.det(R_BODY_FROM_CAM), 1.0)


def test_eq6_points_in_base():
    pts = np.array([[0.0, 0.0, 10.0], [0.0, -2.0, 5.0]])  # ahead; ahead and 2 m up
    pos = np.array([1.0, 2.0, 3.0])
    out = points_in_base_from_cam(pts, [0, 0, 0], pos)
    np.testing.assert_allclose(out[0], pos + 10 * np.array([S45, S45, 0]), atol=1e-12)
    np.testing.assert_allclose(out[1], pos + 5 * np.array([S45, S45, 0]) + [0, 0, 2], atol=1e-12)
    # yawed by +45° the optical axis points along earth y
    out = points_in_base_from_cam(pts[:1], [0, 0, np.pi / 4], np.zeros(3))
    np.testing.assert_allclose(out[0], [0, 10, 0], atol=1e-12)
    # pitched nose-down... the attitude is applied after the mount (Eq. 6's order)
    att = np.array([0.1, -0.2, 0.3])
    np.testing.assert_allclose(
        base_from_cam(att), rotation_from_euler(*att) @ R_BODY_FROM_CAM, atol=1e-15
    )


def test_eq6_rejects_bad_shapes():
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        points_in_base_from_cam(np.zeros(3), [0, 0, 0], np.zeros(3))
    with pytest.raises(ValueError, match="position"):
        points_in_base_from_cam(np.zeros((2, 3)), [0, 0, 0], np.zeros(2))
    with pytest.raises(ValueError, match="attitude"):
        base_from_cam([0.0, 0.0])
