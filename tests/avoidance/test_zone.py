"""The obstacle zone and Fig. 4's geometry on hand-built point sets with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, event, given, settings
from hypothesis import strategies as st

from quadavoid.avoidance import (
    AvoidanceError,
    CompiledEngine,
    Manoeuvre,
    SkfuzzyEngine,
    ZoneOptions,
    avoidance_command,
    cluster_points,
    obstacle_zone,
    remove_outliers,
    signed_theta,
)
from quadavoid.errors import DependencyError

R = np.array([0.0, 0.0, 2.0])  # vehicle at 2 m altitude, heading +x
T = np.array([20.0, 0.0, 2.0])


def box(x0, x1, y0, y1, z0=0.0, z1=3.0, h=0.25):
    """Keypoints on the surface of an axis-aligned box, spacing h (like SIFT on a textured box)."""

    def axis(a, b):
        return np.linspace(a, b, round((b - a) / h) + 1)

    g = np.stack(np.meshgrid(axis(x0, x1), axis(y0, y1), axis(z0, z1), indexing="ij"), -1)
    p = g.reshape(-1, 3)
    on = (
        np.isclose(p[:, 0], x0)
        | np.isclose(p[:, 0], x1)
        | np.isclose(p[:, 1], y0)
        | np.isclose(p[:, 1], y1)
        | np.isclose(p[:, 2], z0)
        | np.isclose(p[:, 2], z1)
    )
    return p[on]


@pytest.fixture(scope="module")
def engine():
    return CompiledEngine()


def xy(p):
    return tuple(np.round(p[:2], 9))


# ---------------------------------------------------------------------------------------------
# Hand-built scenes
# ---------------------------------------------------------------------------------------------


def test_box_dead_ahead_wider_on_the_left(engine):
    pts = box(6.0, 7.0, -1.0, 1.5)
    cmd = avoidance_command(pts, R, 0.0, T, engine)
    g = cmd.zone.geometry
    assert xy(g.A) == (6.0, 1.5)  # leftmost as seen from R: the near face's left edge
    assert xy(g.C) == (6.0, -1.0)
    assert xy(g.B) == (6.0, 0.0)  # nearest: straight ahead on the near face
    assert g.d == pytest.approx(6.0, abs=1e-12)
    assert g.theta == pytest.approx(0.0, abs=1e-12)  # B on the line R→T
    assert g.alpha1 == pytest.approx(math.atan2(1.5, 6.0), abs=1e-12)
    assert g.alpha2 == pytest.approx(math.atan2(1.0, 6.0), abs=1e-12)
    assert g.turn == "right" and cmd.manoeuvre is Manoeuvre.TURN_RIGHT  # α1 > α2
    # d = 6 m, θ = 0: 'zero' 0.9, 'far' 0.1 with Zero± → BR and R; the reference agrees.
    expected = SkfuzzyEngine().evaluate(6.0, 0.0, "right").heading_change_deg
    assert math.degrees(cmd.heading_change) == pytest.approx(expected, abs=0.01)
    # Independent check, dense numeric centroid of max(min(.9, BR), min(.1, R)):
    #   y = np.linspace(-90, 90, 1800001); agg = max(min(.9, tri(y, -90, -45, -25)),
    #   min(.1, tri(y, -45, -25, -10))); (agg * y).sum() / agg.sum() → -51.8239366963
    assert math.degrees(cmd.heading_change) == pytest.approx(-51.8239366963, abs=1e-6)
    assert cmd.heading_cmd == pytest.approx(cmd.heading_change)  # target bearing is 0


@pytest.mark.parametrize("backend", ["open3d", "scipy"])
def test_points_seen_by_many_frames_are_not_all_outliers(engine, backend):
    # The same keypoints reported by 12 frames: every neighbour distance is 0, and a strict
    # mean + k·std threshold (open3d's) would drop every point and hide the obstacle.
    pts = box(6.0, 7.0, -1.0, 1.5)
    options = ZoneOptions(backend=backend)
    np.testing.assert_array_equal(
        remove_outliers(np.tile(pts, (12, 1)), options), np.tile(remove_outliers(pts, options), 12)
    )
    once = avoidance_command(pts, R, 0.0, T, engine, options)
    many = avoidance_command(np.tile(pts, (12, 1)), R, 0.0, T, engine, options)
    assert many.manoeuvre is once.manoeuvre is Manoeuvre.TURN_RIGHT
    assert many.heading_change == pytest.approx(once.heading_change, abs=1e-12)


def test_forced_turn_overrides_the_alpha_rule(engine):
    pts = box(6.0, 7.0, -1.0, 1.5)  # α1 > α2: the rule says right
    free = avoidance_command(pts, R, 0.0, T, engine)
    forced = avoidance_command(pts, R, 0.0, T, engine, turn="left")
    assert free.manoeuvre is Manoeuvre.TURN_RIGHT and forced.manoeuvre is Manoeuvre.TURN_LEFT
    # d = 6 m, θ = 0: the left system is the right one mirrored (section 4, "the analogous
    # way"), so the forced left turn is the right turn's hand-worked centroid with its sign
    # flipped (see test_box_dead_ahead_wider_on_the_left).
    assert math.degrees(forced.heading_change) == pytest.approx(51.8239366963, abs=1e-6)
    assert math.degrees(free.heading_change) == pytest.approx(-51.8239366963, abs=1e-6)
    with pytest.raises(AvoidanceError, match="turn must be"):
        avoidance_command(pts, R, 0.0, T, engine, turn="up")


def test_symmetric_box_dead_ahead_ties_to_the_left(engine):
    g = obstacle_zone(box(6.0, 7.0, -1.0, 1.0), R, 0.0, T).geometry
    assert g.alpha1 == g.alpha2 == pytest.approx(math.atan2(1.0, 6.0), abs=1e-12)
    assert g.turn == "left"  # section 4: right only if α1 > α2


def test_box_offset_left(engine):
    cmd = avoidance_command(box(5.0, 6.0, 0.5, 2.5), R, 0.0, T, engine)
    g = cmd.zone.geometry
    assert xy(g.A) == (5.0, 2.5)
    assert xy(g.C) == (6.0, 0.5)
    assert xy(g.B) == (5.0, 0.5)
    assert g.d == pytest.approx(math.hypot(5.0, 0.5), abs=1e-12)
    # B left of R→T: the path R→B→T bends right by atan(0.5/5) + atan(0.5/15).
    assert g.theta == pytest.approx(math.atan2(0.5, 5.0) + math.atan2(0.5, 15.0), abs=1e-12)
    assert g.alpha1 == pytest.approx(math.atan2(2.5, 5.0), abs=1e-12)
    assert g.alpha2 == pytest.approx(-math.atan2(0.5, 6.0), abs=1e-12)  # C is left of the line
    assert cmd.manoeuvre is Manoeuvre.TURN_RIGHT and cmd.heading_change < 0
    # Hand-worked: d = 5.0249 m → zero 0.99751, far 0.00249 (near 0); θ = 7.6197° → Zero+
    # 0.83067, RA 0.16933. Table 2 (right): Zero+/zero → BR 0.83067, Zero+/far and RA/zero →
    # R max(0.00249, 0.16933), RA/far → LR 0.00249. Dense numeric centroid of that aggregate:
    #   y = np.linspace(-90, 90, 1800001); agg = max(min(.83067, tri(y, -90, -45, -25)),
    #   min(.16933, tri(y, -45, -25, -10)), min(.00249, tri(y, -25, -10, 0)))
    #   (agg * y).sum() / agg.sum() → -50.8648829057 (memberships at full precision)
    assert math.degrees(cmd.heading_change) == pytest.approx(-50.8648829057, abs=1e-6)


def test_box_offset_right(engine):
    cmd = avoidance_command(box(5.0, 6.0, -2.5, -0.5), R, 0.0, T, engine)
    g = cmd.zone.geometry
    assert xy(g.A) == (6.0, -0.5)
    assert xy(g.C) == (5.0, -2.5)
    assert xy(g.B) == (5.0, -0.5)
    assert g.theta == pytest.approx(-(math.atan2(0.5, 5.0) + math.atan2(0.5, 15.0)), abs=1e-12)
    assert g.alpha1 == pytest.approx(-math.atan2(0.5, 6.0), abs=1e-12)
    assert g.alpha2 == pytest.approx(math.atan2(2.5, 5.0), abs=1e-12)
    assert cmd.manoeuvre is Manoeuvre.TURN_LEFT and cmd.heading_change > 0


def test_box_behind_and_beyond_look_ahead_are_ignored(engine):
    for pts in (box(-7.0, -6.0, -1.0, 1.0), box(16.0, 17.0, -1.0, 1.0)):
        cmd = avoidance_command(pts, R, 0.0, T, engine)
        assert cmd.manoeuvre is Manoeuvre.FLY_TO_TARGET
        assert cmd.heading_change == 0.0 and cmd.heading_cmd == 0.0
        assert cmd.zone.obstacles == ()  # dropped before clustering


def test_box_outside_the_corridor_is_ignored(engine):
    cmd = avoidance_command(box(6.0, 7.0, 3.0, 4.0), R, 0.0, T, engine)
    assert len(cmd.zone.obstacles) == 1 and cmd.zone.in_corridor == ()
    assert cmd.manoeuvre is Manoeuvre.FLY_TO_TARGET


def test_no_points_flies_to_target_on_the_target_bearing(engine):
    target = np.array([10.0, 10.0, 2.0])
    cmd = avoidance_command(np.zeros((0, 3)), R, 0.3, target, engine)
    assert cmd.manoeuvre is Manoeuvre.FLY_TO_TARGET
    assert cmd.heading_cmd == pytest.approx(math.pi / 4)


def test_two_boxes_one_in_the_corridor(engine):
    pts = np.concatenate([box(6.0, 7.0, -1.0, 1.5), box(4.0, 5.0, 5.0, 6.0)])
    zone = obstacle_zone(pts, R, 0.0, T)
    assert len(zone.obstacles) == 2
    assert len(zone.in_corridor) == 1 and zone.zone == zone.in_corridor
    assert xy(zone.geometry.A) == (6.0, 1.5) and xy(zone.geometry.B) == (6.0, 0.0)


def test_two_boxes_that_overlap_as_seen_from_r_form_one_zone(engine):
    # Box 1 left of the line at 6 m, box 2 right of it at 9 m: the bearing gap between them
    # (0° to 4.1°) is narrower than 1 m at 9 m (6.3°), so the vehicle cannot pass between.
    pts = np.concatenate([box(6.0, 7.0, 0.5, 2.0), box(9.0, 10.0, -2.0, 0.0)])
    zone = obstacle_zone(pts, R, 0.0, T)
    assert len(zone.obstacles) == 2 and len(zone.zone) == 2
    g = zone.geometry
    assert xy(g.A) == (6.0, 2.0)  # from box 1
    assert xy(g.C) == (9.0, -2.0)  # from box 2
    assert xy(g.B) == (6.0, 0.5)
    assert g.d == pytest.approx(math.hypot(6.0, 0.5), abs=1e-12)
    assert g.alpha1 == pytest.approx(math.atan2(2.0, 6.0), abs=1e-12)
    assert g.alpha2 == pytest.approx(math.atan2(2.0, 9.0), abs=1e-12)
    assert g.turn == "right"
    # Far apart they stay two zones: only the nearer one counts.
    far = np.concatenate([box(6.0, 7.0, 0.5, 2.0), box(9.0, 10.0, -2.0, -1.2)])
    g2 = obstacle_zone(far, R, 0.0, T, ZoneOptions(min_gap_m=0.5)).geometry
    assert xy(g2.C) == (7.0, 0.5) and xy(g2.A) == (6.0, 2.0)


def test_outliers_are_dropped_and_vertical_regions_reported():
    rng = np.random.default_rng(4)
    pts = box(6.0, 7.0, -1.0, 1.5)
    stray = np.array([[5.0, -0.2, 2.0]])  # a mismatched keypoint 1 m in front of the face
    all_heights = ZoneOptions(vertical_margin_m=None)
    zone = obstacle_zone(np.concatenate([pts, stray]), R, 0.0, T, all_heights)
    assert len(zone.obstacles) == 1
    ob = zone.obstacles[0]
    assert ob.z_min == 0.0 and ob.z_max == 3.0
    hull = {tuple(p) for p in ob.hull_xy}
    assert hull == {(6.0, -1.0), (7.0, -1.0), (7.0, 1.5), (6.0, 1.5)}
    assert xy(zone.geometry.B) == (6.0, 0.0)  # the stray point is not the nearest keypoint
    noise = rng.uniform([0, -8, 0], [15, 8, 4], size=(30, 3))
    mask = remove_outliers(np.concatenate([pts, noise]), ZoneOptions())
    assert mask[: len(pts)].mean() > 0.97 and mask[len(pts) :].mean() < 0.5


def test_floor_and_ceiling_outside_the_flight_slab_are_not_obstacles(engine):
    # A reconstruction of a corridor sees the floor and ceiling ahead too; flying level at 2 m
    # they cannot be hit, and DBSCAN would otherwise join the box and the floor in one region.
    g = np.stack(np.meshgrid(np.arange(2.0, 15.0, 0.5), np.arange(-3.0, 3.0, 0.5)), -1)
    floor = np.column_stack([g.reshape(-1, 2), np.zeros(g.size // 2)])
    ceiling = floor + np.array([0.0, 0.0, 5.0])
    pts = box(6.0, 7.0, -1.0, 1.5)
    zone = obstacle_zone(np.concatenate([floor, ceiling, pts]), R, 0.0, T)
    assert len(zone.obstacles) == 1
    ob = zone.obstacles[0]
    assert {tuple(p) for p in ob.hull_xy} == {(6.0, -1.0), (7.0, -1.0), (7.0, 1.5), (6.0, 1.5)}
    assert (ob.z_min, ob.z_max) == (1.0, 3.0)  # the slab R_z ± 1 m
    only_floor = avoidance_command(np.concatenate([floor, ceiling]), R, 0.0, T, engine)
    assert only_floor.manoeuvre is Manoeuvre.FLY_TO_TARGET


def test_signed_theta_follows_the_slope_rule():
    # B left of R→T (corridor frame y to the right: slope RB < 0 < slope BT) → θ > 0.
    assert signed_theta(R, np.array([5.0, 1.0, 0.0]), T) > 0
    assert signed_theta(R, np.array([5.0, -1.0, 0.0]), T) < 0
    # θ is the supplement of ∠RBT: B abeam at 5 m with T 5 m further on → ∠RBT = 45°+45°.
    b = np.array([5.0, 5.0, 0.0])
    assert signed_theta(R, b, np.array([10.0, 0.0, 2.0])) == pytest.approx(math.pi / 2)


# ---------------------------------------------------------------------------------------------
# Mirror property
# ---------------------------------------------------------------------------------------------

MIRROR = np.diag([1.0, -1.0, 1.0])


@settings(max_examples=60, deadline=None)
@given(
    boxes=st.lists(
        st.tuples(
            st.floats(3.0, 13.0), st.floats(-4.0, 4.0), st.floats(0.5, 2.5), st.floats(0.5, 3.0)
        ),
        min_size=1,
        max_size=3,
    ),
    target_y=st.floats(-8.0, 8.0),
    heading=st.floats(-0.6, 0.6),
)
def test_mirroring_the_world_mirrors_the_decision(boxes, target_y, heading):
    engine = _ENGINE
    pts = np.concatenate([box(x, x + w, y, y + wy, h=0.5) for x, y, w, wy in boxes])
    target = np.array([18.0, target_y, 2.0])
    cmd = avoidance_command(pts, R, heading, target, engine)
    mir = avoidance_command(pts @ MIRROR, R @ MIRROR, -heading, target @ MIRROR, engine)
    if cmd.zone.geometry is not None:
        assume(abs(cmd.zone.geometry.alpha1 - cmd.zone.geometry.alpha2) > 1e-9)  # ties go left
    event(cmd.manoeuvre.value)  # --hypothesis-show-statistics: how often each case is drawn
    flip = {
        Manoeuvre.TURN_LEFT: Manoeuvre.TURN_RIGHT,
        Manoeuvre.TURN_RIGHT: Manoeuvre.TURN_LEFT,
        Manoeuvre.FLY_TO_TARGET: Manoeuvre.FLY_TO_TARGET,
    }
    assert mir.manoeuvre is flip[cmd.manoeuvre]
    assert mir.heading_change == pytest.approx(-cmd.heading_change, abs=1e-9)
    assert np.sign(mir.heading_change) == -np.sign(cmd.heading_change)
    assert mir.heading_cmd == pytest.approx(-cmd.heading_cmd, abs=1e-9)
    if cmd.manoeuvre is Manoeuvre.TURN_RIGHT:
        assert cmd.heading_change < 0  # right is clockwise: negative yaw change
    if cmd.manoeuvre is Manoeuvre.TURN_LEFT:
        assert cmd.heading_change > 0


_ENGINE = CompiledEngine()


# ---------------------------------------------------------------------------------------------
# Backends and bad inputs
# ---------------------------------------------------------------------------------------------


def test_open3d_and_scipy_backends_agree():
    try:
        from quadavoid.deps import import_open3d

        import_open3d()
    except DependencyError as exc:
        pytest.skip(str(exc))
    rng = np.random.default_rng(5)
    pts = np.concatenate(
        [
            box(6.0, 7.0, -1.0, 1.5),
            box(9.0, 10.0, 3.0, 4.0),
            rng.uniform([0, -6, 0], [14, 6, 4], size=(25, 3)),
        ]
    )
    o3d_opts, sp_opts = ZoneOptions(backend="open3d"), ZoneOptions(backend="scipy")
    np.testing.assert_array_equal(remove_outliers(pts, o3d_opts), remove_outliers(pts, sp_opts))
    np.testing.assert_array_equal(cluster_points(pts, o3d_opts), cluster_points(pts, sp_opts))
    a = obstacle_zone(pts, R, 0.0, T, o3d_opts).geometry
    b = obstacle_zone(pts, R, 0.0, T, sp_opts).geometry
    assert (a.d, a.theta, a.alpha1, a.alpha2, a.turn) == (b.d, b.theta, b.alpha1, b.alpha2, b.turn)


@pytest.mark.parametrize("backend", ["open3d", "scipy"])
def test_dbscan_labels_cores_borders_and_noise_from_first_principles(backend):
    if backend == "open3d":
        try:
            from quadavoid.deps import import_open3d

            import_open3d()
        except DependencyError as exc:
            pytest.skip(str(exc))
    # Two chains of points 0.4 m apart along x, eps 1 m, 4 points (self included) make a core:
    # a chain's end points see 2 others (border), the inner ones 3 or 4 (core); x = 10 sees
    # none (noise). No distance equals eps.
    # The later chain comes first, so it is cluster 0.
    xs = [20.0, 20.4, 20.8, 21.2, 21.6, 10.0, 0.0, 0.4, 0.8, 1.2, 1.6]
    pts = np.array([[x, 0.0, 1.0] for x in xs])
    labels = cluster_points(pts, ZoneOptions(backend=backend))
    np.testing.assert_array_equal(labels, [0, 0, 0, 0, 0, -1, 1, 1, 1, 1, 1])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"points_in_base": np.array([[1.0, np.nan, 0.0]])}, "NaN or inf"),
        ({"points_in_base": np.zeros((3, 2))}, r"\(N, 3\)"),
        ({"target": R.copy()}, "target is at the vehicle"),
        ({"heading": math.inf}, "heading must be finite"),
        ({"position": np.array([0.0, math.nan, 2.0])}, "position must be finite"),
    ],
)
def test_bad_zone_inputs(kwargs, match):
    args = {"points_in_base": box(6, 7, -1, 1), "position": R, "heading": 0.0, "target": T}
    args.update(kwargs)
    with pytest.raises(AvoidanceError, match=match):
        obstacle_zone(**args)


def test_bad_options():
    with pytest.raises(AvoidanceError, match="look_ahead_m"):
        ZoneOptions(look_ahead_m=-1.0)
    with pytest.raises(AvoidanceError, match="backend"):
        ZoneOptions(backend="sklearn")


@pytest.mark.parametrize("seed", range(5))
def test_convex_hull_matches_qhull_and_turns_counter_clockwise(seed):
    from scipy.spatial import ConvexHull

    from quadavoid.avoidance.zone import convex_hull_xy

    rng = np.random.default_rng(seed)
    # keypoints of an obstacle some metres away: a blob plus a few far ones
    xy = np.r_[rng.normal([12.0, -3.0], 0.6, (400, 2)), rng.uniform(8, 16, (5, 2))]
    hull = convex_hull_xy(xy)
    ref = xy[ConvexHull(xy).vertices]  # scipy/qhull: counter-clockwise in 2-D
    assert {tuple(p) for p in hull} == {tuple(p) for p in ref}
    x, y = hull[:, 0], hull[:, 1]
    assert np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)) > 0  # counter-clockwise
    # collinear points and a single point are the degenerate hulls
    line = np.c_[np.linspace(0, 3, 7), np.linspace(1, 4, 7)]
    np.testing.assert_array_equal(convex_hull_xy(line), [[0, 1], [3, 4]])
    np.testing.assert_array_equal(convex_hull_xy(np.ones((4, 2))), [[1, 1]])


@pytest.mark.parametrize("n", [0, 1, 2, 50, 400])
def test_unique_rows_is_numpys_unique_along_rows(n):
    from quadavoid.avoidance.zone import unique_rows

    rng = np.random.default_rng(n)
    pts = rng.integers(-3, 3, (n, 3)).astype(np.float64) * 0.5  # many exact duplicates
    pts[: n // 2, 2] += rng.normal(0.0, 1.0, n // 2)  # and rows equal in their first columns
    pts = np.vstack([pts, pts[: n // 3]])
    expected, expected_inverse = np.unique(pts, axis=0, return_inverse=True)
    got, inverse = unique_rows(pts)
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(inverse, expected_inverse.reshape(-1))
    np.testing.assert_array_equal(got[inverse], pts)
