"""Fig. 4 on drawn geometries: A, B, C, d, θ, α1, α2 and the turn side, worked out by hand.

The paper (section 4, Fig. 4): A is the leftmost keypoint of the obstacle zone, C the rightmost,
B the nearest, d = |RB|, θ the supplement of the angle R-B-T; rule 1: α1 > α2 → turn right,
α1 < α2 → turn left; rule 2: "if slope of BT larger than slope of RB, then θ > 0".

Reading used here (avoidance/membership.py): everything is horizontal; slopes are taken in the
corridor frame x along R→T, y to the *right* of it; α1 is A's bearing left of the line R→T, α2
is C's bearing right of it. So θ > 0 when B lies left of the line R→T, and |θ| is the sum of the
angles RB and BT make with the line R→T. Every expected number below is derived in the comment
above it from the drawing, not from the package.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadavoid.avoidance import obstacle_zone, zone_geometry

DEG = math.pi / 180.0


def box(x0, x1, y0, y1, z0=0.0, z1=3.0, h=0.25):
    """Points on the surface of the axis-aligned box [x0, x1] × [y0, y1] × [z0, z1], spacing h
    (edges and corners included, as SIFT finds them on a textured box)."""

    def axis(a, b):
        return np.linspace(a, b, round((b - a) / h) + 1)

    g = np.stack(np.meshgrid(axis(x0, x1), axis(y0, y1), axis(z0, z1), indexing="ij"), -1)
    p = g.reshape(-1, 3)
    on_face = (
        np.isclose(p[:, 0], x0)
        | np.isclose(p[:, 0], x1)
        | np.isclose(p[:, 1], y0)
        | np.isclose(p[:, 1], y1)
        | np.isclose(p[:, 2], z0)
        | np.isclose(p[:, 2], z1)
    )
    return p[on_face]


def pole(x, y, z0=1.0, z1=3.0, h=0.25):
    """A thin vertical pole: keypoints at one horizontal position, one every h in height."""
    z = np.linspace(z0, z1, round((z1 - z0) / h) + 1)
    return np.stack([np.full_like(z, x), np.full_like(z, y), z], axis=1)


def geometry(points, r, heading, t):
    g = obstacle_zone(points, np.asarray(r, float), heading, np.asarray(t, float)).geometry
    assert g is not None, "the drawn obstacle is in the corridor"
    return g


def xy(p):
    return tuple(float(v) for v in np.round(np.asarray(p)[:2], 9))


# ---------------------------------------------------------------------------------------------


def test_box_across_the_path_flying_north():
    # R = (1, 2), T = (1, 22), both at 2 m: the vehicle flies along +y (heading 90°), so the
    # left of R→T is −x. The box spans x ∈ [−1, 2], y ∈ [8, 9]: its near face is 6 m ahead and
    # reaches 2 m to the left of the line (x = −1) but only 1 m to the right (x = 2).
    #   A: largest (left offset / ahead) = 2/6 at (−1, 8) → α1 = atan(2/6) = 18.435°
    #   C: largest (right offset / ahead) = 1/6 at (2, 8) → α2 = atan(1/6) = 9.462°
    #   α1 > α2 → turn right.
    #   B: the near face's foot on the line, (1, 8); d = 6; B on R→T → ∠RBT = 180°, θ = 0.
    g = geometry(box(-1.0, 2.0, 8.0, 9.0), (1.0, 2.0, 2.0), 90 * DEG, (1.0, 22.0, 2.0))
    assert xy(g.A) == (-1.0, 8.0)
    assert xy(g.C) == (2.0, 8.0)
    assert xy(g.B) == (1.0, 8.0)
    assert g.d == pytest.approx(6.0, abs=1e-9)
    assert g.theta == pytest.approx(0.0, abs=1e-9)
    assert g.alpha1 == pytest.approx(18.43494882 * DEG, abs=1e-9)
    assert g.alpha2 == pytest.approx(9.46232221 * DEG, abs=1e-9)
    assert g.turn == "right"


def test_box_left_of_the_path():
    # R = (0, 0), T = (10, 0) at 2 m, heading 0; box x ∈ [4, 5], y ∈ [0.5, 3]: wholly left of
    # the line (y > 0) but within the corridor (half-width 1.5 m + 0.5 m margin).
    #   B: the corner nearest R, (4, 0.5); d = √(16 + 0.25) = 4.031129 m.
    #   θ: slopes in the frame x along R→T, y' = −y to the right: RB goes from (0, 0) to
    #     (4, −0.5), slope −0.125; BT from (4, −0.5) to (10, 0), slope +0.0833 > −0.125 → θ > 0.
    #     |θ| = atan(0.5/4) + atan(0.5/6) = 7.125016° + 4.763642° = 11.888658°.
    #   A: largest y/x on the box = 3/4 at (4, 3) → α1 = atan(3/4) = 36.869898°.
    #   C: smallest y/x = 0.5/5 at (5, 0.5), still left of the line → α2 = −atan(0.1)
    #     = −5.710593°.
    #   α1 > α2 → turn right, away from the obstacle.
    g = geometry(box(4.0, 5.0, 0.5, 3.0), (0.0, 0.0, 2.0), 0.0, (10.0, 0.0, 2.0))
    assert xy(g.B) == (4.0, 0.5)
    assert xy(g.A) == (4.0, 3.0)
    assert xy(g.C) == (5.0, 0.5)
    assert g.d == pytest.approx(4.031128874, abs=1e-9)
    assert g.theta == pytest.approx(11.888658 * DEG, abs=1e-7)
    assert g.alpha1 == pytest.approx(36.869898 * DEG, abs=1e-7)
    assert g.alpha2 == pytest.approx(-5.710593 * DEG, abs=1e-7)
    assert g.turn == "right"


def test_box_right_of_the_path():
    # The previous drawing reflected in the line R→T: box x ∈ [4, 5], y ∈ [−3, −0.5].
    #   B = (4, −0.5), d = 4.031129 m; RB slope (y' = −y) +0.125, BT slope −0.0833 < +0.125
    #   → θ < 0: θ = −11.888658°.
    #   A: largest y/x = −0.5/5 at (5, −0.5): right of the line, α1 = −5.710593°.
    #   C: smallest y/x = −3/4 at (4, −3): α2 = +36.869898°.
    #   α1 < α2 → turn left.
    g = geometry(box(4.0, 5.0, -3.0, -0.5), (0.0, 0.0, 2.0), 0.0, (10.0, 0.0, 2.0))
    assert xy(g.B) == (4.0, -0.5)
    assert xy(g.A) == (5.0, -0.5)
    assert xy(g.C) == (4.0, -3.0)
    assert g.d == pytest.approx(4.031128874, abs=1e-9)
    assert g.theta == pytest.approx(-11.888658 * DEG, abs=1e-7)
    assert g.alpha1 == pytest.approx(-5.710593 * DEG, abs=1e-7)
    assert g.alpha2 == pytest.approx(36.869898 * DEG, abs=1e-7)
    assert g.turn == "left"


def test_pole_straight_ahead():
    # A pole at (6, 0) on the line R→T (R = (0, 0), T = (20, 0)): A = B = C = the pole,
    # d = 6, θ = 0 (B on the line), α1 = α2 = 0. The paper leaves the tie α1 = α2 open; the
    # project turns left on it (right only if α1 > α2).
    g = geometry(pole(6.0, 0.0), (0.0, 0.0, 2.0), 0.0, (20.0, 0.0, 2.0))
    assert xy(g.A) == xy(g.B) == xy(g.C) == (6.0, 0.0)
    assert g.d == pytest.approx(6.0, abs=1e-12)
    assert g.theta == pytest.approx(0.0, abs=1e-12)
    assert g.alpha1 == pytest.approx(0.0, abs=1e-12)
    assert g.alpha2 == pytest.approx(0.0, abs=1e-12)
    assert g.turn == "left"


def test_pole_just_left_of_the_path():
    # A pole at (6, 0.3), R = (0, 0), T = (20, 0).
    #   d = √(36 + 0.09) = 6.007495 m.
    #   θ > 0 (B left of R→T): atan(0.3/6) + atan(0.3/14) = 2.862405° + 1.227579° = 4.089984°.
    #   A = C = B: α1 = atan(0.3/6) = 2.862405°, α2 = −2.862405° → turn right.
    g = geometry(pole(6.0, 0.3), (0.0, 0.0, 2.0), 0.0, (20.0, 0.0, 2.0))
    assert g.d == pytest.approx(6.007495318, abs=1e-9)
    assert g.theta == pytest.approx(4.089984 * DEG, abs=1e-7)
    assert g.alpha1 == pytest.approx(2.862405 * DEG, abs=1e-7)
    assert g.alpha2 == pytest.approx(-2.862405 * DEG, abs=1e-7)
    assert g.turn == "right"


def test_poles_on_a_diagonal_course():
    # R = (0, 0), T = (10, 10): the line R→T runs at 45° (heading 45°); u = (1, 1)/√2 ahead,
    # (−1, 1)/√2 to the left. Two poles 0.78 m apart (one obstacle), straddling the line:
    #   P = (4.5, 5.2): ahead 9.7/√2, left +0.7/√2 → bearing +atan(0.7/9.7) = +4.127592°;
    #     |RP| = √(20.25 + 27.04) = 6.876772 m
    #   Q = (5, 4.6): ahead 9.6/√2, left −0.4/√2 → bearing −atan(0.4/9.6) = −2.385944°;
    #     |RQ| = √(25 + 21.16) = 6.794115 m
    #   B = Q (nearer), d = 6.794115 m. A = P: α1 = 4.127592°; C = Q: α2 = +2.385944°;
    #   α1 > α2 → turn right.
    #   θ: Q is right of R→T → θ < 0. T is 20/√2 ahead, so from Q it is (20 − 9.6)/√2 ahead and
    #     0.4/√2 to the left: |θ| = atan(0.4/9.6) + atan(0.4/10.4) = 2.385944° + 2.202598°
    #     = 4.588542°.
    pts = np.concatenate([pole(4.5, 5.2), pole(5.0, 4.6)])
    g = geometry(pts, (0.0, 0.0, 2.0), 45 * DEG, (10.0, 10.0, 2.0))
    assert xy(g.A) == (4.5, 5.2)
    assert xy(g.B) == xy(g.C) == (5.0, 4.6)
    assert g.d == pytest.approx(6.794115101, abs=1e-9)
    assert g.alpha1 == pytest.approx(4.127592 * DEG, abs=1e-7)
    assert g.alpha2 == pytest.approx(2.385944 * DEG, abs=1e-7)
    assert g.theta == pytest.approx(-4.588542 * DEG, abs=1e-7)
    assert g.turn == "right"


def test_three_keypoints_directly():
    # zone_geometry on three drawn keypoints, R = (0, 0), T = (10, 0):
    #   P1 = (5, 2):    bearing +atan(2/5) = +21.801409°, distance 5.385165
    #   P2 = (4, −0.5): bearing −atan(0.5/4) = −7.125016°, distance 4.031129
    #   P3 = (6, −1):   bearing −atan(1/6) = −9.462322°, distance 6.082763
    #   A = P1 (α1 = 21.801409°), C = P3 (α2 = 9.462322°) → right; B = P2, d = 4.031129;
    #   θ = −(atan(0.5/4) + atan(0.5/6)) = −11.888658° (B right of the line).
    pts = np.array([[5.0, 2.0, 1.0], [4.0, -0.5, 1.0], [6.0, -1.0, 1.0]])
    g = zone_geometry(pts, np.array([0.0, 0.0, 1.0]), np.array([10.0, 0.0, 1.0]))
    assert xy(g.A) == (5.0, 2.0) and xy(g.B) == (4.0, -0.5) and xy(g.C) == (6.0, -1.0)
    assert g.d == pytest.approx(4.031128874, abs=1e-9)
    assert g.alpha1 == pytest.approx(21.801409 * DEG, abs=1e-7)
    assert g.alpha2 == pytest.approx(9.462322 * DEG, abs=1e-7)
    assert g.theta == pytest.approx(-11.888658 * DEG, abs=1e-7)
    assert g.turn == "right"
    # Move P3 to (6, −3): bearing −26.565051° > α1 in size → α1 < α2 → left.
    pts[2] = (6.0, -3.0, 1.0)
    g = zone_geometry(pts, np.array([0.0, 0.0, 1.0]), np.array([10.0, 0.0, 1.0]))
    assert g.alpha2 == pytest.approx(26.565051 * DEG, abs=1e-7)
    assert g.turn == "left"
