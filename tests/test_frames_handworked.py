"""Eq. 6 on axis-aligned cases worked out by hand.

Eq. 6: [X, Y, Z]ᵀ = R(φ, θ, ψ) · R(−π/2, 0, −π/4) · [x_w, y_w, z_w]ᵀ + [x_b, y_b, z_b]ᵀ, with
R(φ, θ, ψ) = Rz(ψ)·Ry(θ)·Rx(φ) (DESIGN.md). Camera axes are OpenCV's (x right, y down, z along
the optical axis); body and earth frames have z up.

The mount by hand, s = √½:
  Rx(−π/2) = [[1, 0, 0], [0, 0, 1], [0, −1, 0]]: cam x → (1, 0, 0), cam y → (0, 0, −1),
             cam z → (0, 1, 0);
  Rz(−π/4) = [[s, s, 0], [−s, s, 0], [0, 0, 1]]: (1, 0, 0) → (s, −s, 0), (0, 1, 0) → (s, s, 0).
So in the body frame: optical axis (cam z) = (s, s, 0), level and 45° from both arms x and y;
image right (cam x) = (s, −s, 0); image down (cam y) = (0, 0, −1).
Every expected vector below follows from these three and the elementary rotations
  Rz(+90°): (x, y, z) → (−y, x, z);  Rx(+90°): (x, y, z) → (x, −z, y);
  Ry(+90°): (x, y, z) → (z, y, −x).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadavoid.frames import (
    base_from_cam,
    heading_from_yaw,
    points_in_base_from_cam,
    world_from_cam,
    wrap_angle,
)

S = math.sqrt(0.5)
PI = math.pi


def cam_axes_in_base(attitude):
    """(image right, image down, optical axis) in the base frame: the columns of Eq. 6's
    rotation."""
    R = base_from_cam(np.asarray(attitude, dtype=np.float64))
    return R[:, 0], R[:, 1], R[:, 2]


CASES = {
    # level, yaw 0: the body axes are the earth axes, so the mount alone.
    "level": ((0.0, 0.0, 0.0), (S, -S, 0.0), (0.0, 0.0, -1.0), (S, S, 0.0)),
    # yaw +90°: Rz(90°) on the body vectors: (s, −s, 0) → (s, s, 0); (s, s, 0) → (−s, s, 0).
    # The camera looks north-west (135°); image right points north-east; down stays down.
    "yaw +90°": ((0.0, 0.0, PI / 2), (S, S, 0.0), (0.0, 0.0, -1.0), (-S, S, 0.0)),
    # yaw −45°: the optical axis (s, s, 0) turns 45° clockwise onto earth +x; image right
    # (s, −s, 0) onto −y (the right-hand side when looking along +x with y to the left).
    "yaw −45°": ((0.0, 0.0, -PI / 4), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0), (1.0, 0.0, 0.0)),
    # yaw 180°: Rz(180°) negates x and y: the camera looks south-west.
    "yaw 180°": ((0.0, 0.0, PI), (-S, S, 0.0), (0.0, 0.0, -1.0), (-S, -S, 0.0)),
    # roll +90° (right side down about body x): Rx(90°): (s, −s, 0) → (s, 0, −s);
    # (0, 0, −1) → (0, 1, 0); (s, s, 0) → (s, 0, s): the optical axis tilts 45° up.
    "roll +90°": ((PI / 2, 0.0, 0.0), (S, 0.0, -S), (0.0, 1.0, 0.0), (S, 0.0, S)),
    # pitch +90° (nose down: Ry(90°) takes body x to −z): (s, −s, 0) → (0, −s, −s);
    # (0, 0, −1) → (−1, 0, 0); (s, s, 0) → (0, s, −s): the camera looks 45° down.
    "pitch +90°": ((0.0, PI / 2, 0.0), (0.0, -S, -S), (-1.0, 0.0, 0.0), (0.0, S, -S)),
    # pitch +90° then yaw +90° (R = Rz(90°)·Ry(90°)): Rz(90°) on the pitch case's vectors:
    # (0, −s, −s) → (s, 0, −s); (−1, 0, 0) → (0, −1, 0); (0, s, −s) → (−s, 0, −s).
    "pitch +90°, yaw +90°": ((0.0, PI / 2, PI / 2), (S, 0.0, -S), (0.0, -1.0, 0.0), (-S, 0.0, -S)),
    # roll +90° then yaw +90° (R = Rz(90°)·Rx(90°)): Rz(90°) on the roll case's vectors:
    # (s, 0, −s) → (0, s, −s); (0, 1, 0) → (−1, 0, 0); (s, 0, s) → (0, s, s).
    "roll +90°, yaw +90°": ((PI / 2, 0.0, PI / 2), (0.0, S, -S), (-1.0, 0.0, 0.0), (0.0, S, S)),
}


@pytest.mark.parametrize("name", list(CASES))
def test_camera_axes_in_the_base_frame(name):
    attitude, right, down, axis = CASES[name]
    got = cam_axes_in_base(attitude)
    for what, g, e in zip(
        ("image right", "image down", "optical axis"), got, (right, down, axis), strict=True
    ):
        np.testing.assert_allclose(g, e, atol=1e-12, err_msg=f"{name}: {what}")


def test_batched_attitudes_give_the_same_hand_answers():
    attitudes = np.array([CASES[n][0] for n in CASES])
    R = base_from_cam(attitudes)
    assert R.shape == (len(CASES), 3, 3)
    for k, name in enumerate(CASES):
        _, right, down, axis = CASES[name]
        np.testing.assert_allclose(R[k], np.column_stack([right, down, axis]), atol=1e-12)


def test_eq6_points_looking_along_plus_x():
    # Yaw −45°: image right = −y, image down = −z, optical axis = +x (case "yaw −45°").
    # Body at (10, 20, 3). A point 4 m ahead, 1 m right and 0.5 m down in the image,
    # (1, 0.5, 4) in the camera, lands at 4·(+x) + 1·(−y) + 0.5·(−z) + (10, 20, 3)
    # = (14, 19, 2.5). The camera centre lands on the body position.
    pts = np.array([[1.0, 0.5, 4.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [-2.0, 0.0, 0.0]])
    got = points_in_base_from_cam(pts, np.array([0.0, 0.0, -PI / 4]), np.array([10.0, 20.0, 3.0]))
    expected = [[14.0, 19.0, 2.5], [10.0, 20.0, 3.0], [11.0, 20.0, 3.0], [10.0, 22.0, 3.0]]
    np.testing.assert_allclose(got, expected, atol=1e-12)


def test_eq6_points_level_at_zero_yaw():
    # Level, yaw 0 (the mount alone), body at the origin: a point on the optical axis 2 m out,
    # (0, 0, 2), is at 2·(s, s, 0) = (√2, √2, 0); one 1 m below it in the image, (0, 1, 2),
    # is 1 m lower: (√2, √2, −1); one 1 m right, (1, 0, 2): (√2 + s, √2 − s, 0).
    pts = np.array([[0.0, 0.0, 2.0], [0.0, 1.0, 2.0], [1.0, 0.0, 2.0]])
    got = points_in_base_from_cam(pts, np.zeros(3), np.zeros(3))
    r2 = math.sqrt(2.0)
    np.testing.assert_allclose(
        got, [[r2, r2, 0.0], [r2, r2, -1.0], [r2 + S, r2 - S, 0.0]], atol=1e-12
    )


def test_eq6_points_pitched_nose_down():
    # Pitch +90° (case "pitch +90°"): right = (0, −s, −s), down = (−1, 0, 0),
    # axis = (0, s, −s). Body at (0, 0, 10). The point (0, 0, 10) on the optical axis is at
    # 10·(0, s, −s) + (0, 0, 10) = (0, 5√2, 10 − 5√2).
    got = points_in_base_from_cam(
        np.array([[0.0, 0.0, 10.0]]), np.array([0.0, PI / 2, 0.0]), np.array([0.0, 0.0, 10.0])
    )
    h = 5.0 * math.sqrt(2.0)
    np.testing.assert_allclose(got, [[0.0, h, 10.0 - h]], atol=1e-12)


def test_world_from_cam_of_a_yawed_body():
    # Body yawed +90° at (1, 2, 3): T_world_from_body = [Rz(90°) | (1, 2, 3)], Rz(90°) =
    # [[0, −1, 0], [1, 0, 0], [0, 0, 1]]. The camera's pose: its rotation's columns are the
    # "yaw +90°" axes, its centre the body origin.
    T_body = np.eye(4)
    T_body[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    T_body[:3, 3] = (1.0, 2.0, 3.0)
    T = world_from_cam(T_body)
    np.testing.assert_allclose(T[:3, 0], (S, S, 0.0), atol=1e-12)
    np.testing.assert_allclose(T[:3, 1], (0.0, 0.0, -1.0), atol=1e-12)
    np.testing.assert_allclose(T[:3, 2], (-S, S, 0.0), atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], (1.0, 2.0, 3.0), atol=1e-12)
    np.testing.assert_allclose(T[3], (0.0, 0.0, 0.0, 1.0), atol=0)


@pytest.mark.parametrize(
    ("yaw", "heading"),
    [
        (0.0, PI / 4),  # the optical axis is 45° left of body x
        (PI / 2, 3 * PI / 4),
        (-PI / 4, 0.0),
        (-PI / 2, -PI / 4),
        (PI, -3 * PI / 4),  # 180° + 45° = 225° ≡ −135°
        (3 * PI / 4, -PI),  # 135° + 45° = 180°, which wraps to −180° in [−π, π)
    ],
)
def test_heading_from_yaw(yaw, heading):
    assert heading_from_yaw(yaw) == pytest.approx(heading, abs=1e-12)


@pytest.mark.parametrize(
    ("angle", "wrapped"),
    [
        (0.0, 0.0),
        (PI, -PI),  # [−π, π): +π is not in the range
        (-PI, -PI),
        (3 * PI / 2, -PI / 2),
        (-3 * PI / 2, PI / 2),
        (2 * PI, 0.0),
        (7 * PI / 4, -PI / 4),
        (-9 * PI / 4, -PI / 4),
        (5.0, 5.0 - 2 * PI),
    ],
)
def test_wrap_angle(angle, wrapped):
    assert wrap_angle(angle) == pytest.approx(wrapped, abs=1e-12)
