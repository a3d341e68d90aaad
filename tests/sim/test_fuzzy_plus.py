"""fuzzy-plus: each addition on hand-worked geometry, and all of them off is the paper's
controller (``fuzzy``) decision for decision."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from quadavoid.avoidance import CompiledEngine
from quadavoid.errors import OptionsError
from quadavoid.frames import wrap_angle, yaw_from_heading
from quadavoid.sim.controllers import FuzzyController
from quadavoid.sim.fuzzy_plus import SWITCHES, FuzzyPlusController, FuzzyPlusOptions, flown_paths

from .test_controllers import box

GOAL = np.array([20.0, 0.0, 3.0])
FULL = FuzzyPlusOptions()


def state(heading_deg: float = 0.0, z: float = 3.0) -> np.ndarray:
    s = np.zeros(16)
    s[2] = z
    s[8] = yaw_from_heading(math.radians(heading_deg))
    return s


def test_extent_clears_the_rightmost_point():
    # A wide box at 8 m, y from −9 to 10: α1 = 51.3° > α2 = 48.4° → right. Table 2 at d = 8,
    # θ = 0 gives −49.26°; C = (8, −9) needs atan2(−9, 8) − asin(0.8 / |RC|) = −52.18°.
    pts = box(8.0, 9.0, -9.0, 10.0, 0.0, 5.0, h=0.5)
    clear = math.degrees(math.atan2(-9, 8) - math.asin(0.8 / math.hypot(8, 9)))
    table2 = CompiledEngine().heading_change(8.0, 0.0, "right")
    assert clear < table2  # the extent turns further
    plain = FuzzyPlusController(GOAL, FULL.only()).decide(0.0, state(), pts)
    assert plain.name == "turn_right"
    assert math.degrees(plain.heading) == pytest.approx(table2, abs=1e-6)
    d = FuzzyPlusController(GOAL, FULL.only("extent")).decide(0.0, state(), pts)
    assert math.degrees(d.heading) == pytest.approx(clear, abs=1e-6)


# Heading −30° (turned right by an earlier obstacle), a box at x 4–4.5, y −1.5…1:
# α1 = atan(1/4) = 14.0° < α2 = atan(1.5/4) = 20.6° → the paper turns left. The left turning
# circle's centre (−3 sin(−30°), 3 cos(−30°)) = (1.5, 2.598) is 2.97 m from (4, 1) < r + 0.8 =
# 3.8 m: left cannot be flown; the right centre (−1.5, −2.598) is 5.61 m from (4, −1.5): right can.
TURNED = box(4.0, 4.5, -1.5, 1.0, 0.0, 5.0)


def test_paper_side_without_additions():
    assert FuzzyPlusController(GOAL, FULL.only()).decide(0.0, state(-30), TURNED).name == (
        "turn_left"
    )


def test_feasibility_swaps_to_the_side_that_fits_the_turn():
    d = FuzzyPlusController(GOAL, FULL.only("feasibility")).decide(0.0, state(-30), TURNED)
    assert d.name == "turn_right"


def test_obstacle_hysteresis_measures_the_side_from_the_current_heading():
    # Right clears C = (4, −1.5) at −20.56° − asin(0.8/4.27) = −31.4°: 1.4° from the heading;
    # left clears A = (4, 1) at 14.0° + asin(0.8/4.12) = 25.2°: 55° away.
    d = FuzzyPlusController(GOAL, FULL.only("obstacle_hysteresis")).decide(0.0, state(-30), TURNED)
    assert d.name == "turn_right"
    # Heading straight at the target it is the paper's rule: the box of the first test → right.
    wide = box(8.0, 9.0, -9.0, 10.0, 0.0, 5.0, h=0.5)
    assert (
        FuzzyPlusController(GOAL, FULL.only("obstacle_hysteresis")).decide(0.0, state(), wide).name
        == "turn_right"
    )


def test_top_flies_over_a_low_box_and_keeps_clear_of_a_taller_one():
    # Top at 2.1 m, altitude 3 m: the sphere of 0.3 m clears it by 0.6 m. The paper's slab
    # (3 ± 1 m) keeps its top face and turns (α1 = α2: a tie goes left); the top switch flies
    # over it (2.1 < 3 − fly_over_m = 2.2).
    low = box(6.0, 7.0, -1.0, 1.0, 0.0, 2.1)
    assert FuzzyPlusController(GOAL, FULL.only()).decide(0.0, state(), low).name == "turn_left"
    over = FuzzyPlusController(GOAL, FULL.only("top")).decide(0.0, state(), low)
    assert over.name == "fly_to_target" and over.heading is None
    # Top at 2.5 m, above 2.2 m: kept and avoided.
    taller = box(6.0, 7.0, -1.0, 1.0, 0.0, 2.5)
    assert FuzzyPlusController(GOAL, FULL.only("top")).decide(0.0, state(), taller).name in (
        "turn_left", "turn_right",
    )  # fmt: skip


def test_all_switches_off_is_the_paper_controller():
    paper = FuzzyController(GOAL)
    plus = FuzzyPlusController(GOAL, FULL.only())
    frames = [box(6.0, 7.0, -1.5, 1.0), box(6.0, 7.0, -1.0, 1.5), box(6.0, 7.0, -1.0, 4.0),
              np.zeros((0, 3)), box(5.0, 6.0, -1.0, 1.5)]  # fmt: skip
    for k, (t, pts) in enumerate(zip((0.0, 0.1, 0.2, 0.3, 1.5), frames, strict=True)):
        a = paper.decide(t, state(z=3.0), pts)
        b = plus.decide(t, state(z=3.0), pts)
        assert (a.name, a.d, a.theta) == (b.name, b.d, b.theta) or math.isnan(a.d), k
        assert (a.heading is None) == (b.heading is None), k
        if a.heading is not None:
            assert a.heading == pytest.approx(b.heading, abs=1e-12), k


def test_options():
    with pytest.raises(OptionsError, match="unknown switch"):
        FULL.only("magic")
    with pytest.raises(OptionsError, match=r"fuzzy_plus\.turn_radius_m"):
        FuzzyPlusOptions(turn_radius_m=0.0)
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(OptionsError, match=r"fuzzy_plus\.approach_m"):
            FuzzyPlusOptions(approach_m=bad)
    with pytest.raises(OptionsError, match=r"fuzzy_plus\.approach"):
        FuzzyPlusOptions(approach="yes")


def test_economy_holds_the_turn_to_the_clearing_heading_plus_margin():
    # A box at 6 m, y −1…1.5: α1 = 14.0° > α2 = 9.5° → right; Table 2 (d = 6, θ = 0) −51.82°.
    # C = (6, −1) is cleared at atan2(−1, 6) − asin(0.8/√37) = −17.02°; economy allows 15° more.
    pts = box(6.0, 7.0, -1.0, 1.5)
    clear = math.degrees(math.atan2(-1, 6) - math.asin(0.8 / math.sqrt(37)))
    d = FuzzyPlusController(GOAL, FULL.only("economy")).decide(0.0, state(), pts)
    assert d.name == "turn_right"
    assert math.degrees(d.heading) == pytest.approx(clear - 15.0, abs=1e-6)
    assert FuzzyPlusOptions().economy is True  # part of the default controller


def test_flown_paths_follow_the_turn_circle():
    # From the origin heading +x, a left turn at ω = v / r (v = 1.5 m/s, r = 3 m) lies on the
    # circle of radius 3 m about (0, 3): after a quarter turn (π/2 / ω = 3.14 s) at (3, 3),
    # then straight on along +y. A command straight ahead is the line v·t.
    v, r = 1.5, 3.0
    quarter = (math.pi / 2) / (v / r)
    paths = flown_paths(np.zeros(3), 0.0, np.array([0.0, math.pi / 2]), v, v / r, quarter + 1.0)
    dt = 0.05
    t = dt * np.arange(1, paths.shape[1] + 1)
    assert np.allclose(paths[0], np.column_stack([v * t, 0 * t]), atol=1e-9)
    on_arc = t <= quarter - dt
    assert np.allclose(np.hypot(paths[1, on_arc, 0], paths[1, on_arc, 1] - r), r, atol=2e-3)
    assert paths[1, -1] == pytest.approx([3.0, 3.0 + v * 1.0], abs=0.02)


def _independent_clearance(points, heading_deg, command_deg, horizon=3.0, v=1.5, r=3.0):
    """The closest the flown path comes to ``points`` (horizontal), by a plain Euler loop at
    1 ms: the heading slews at v / r the short way to the command."""
    x = y = 0.0
    h, c, w, dt = math.radians(heading_deg), math.radians(command_deg), v / r, 1e-3
    best = math.inf
    for _ in range(int(horizon / dt)):
        e = (c - h + math.pi) % (2 * math.pi) - math.pi
        h += math.copysign(min(w * dt, abs(e)), e)
        x, y = x + v * dt * math.cos(h), y + v * dt * math.sin(h)
        best = min(best, float(np.hypot(points[:, 0] - x, points[:, 1] - y).min()))
    return best


def test_path_check_sends_a_heading_whose_path_clears_every_point():
    # Heading 60°, the target along +x: a post 3 m dead ahead at (1.5, 2.6) and one at
    # (1.6, 1.0) on the inside of any right turn. The zone turns right (towards the target);
    # every right turn passes within 0.8 m of the second post (its centre is 0.3 m off the
    # tightest right turn circle), so path_check must send the vehicle left, and the path flown
    # for it must keep 0.8 m from both (measured by an independent integration).
    posts = np.vstack([box(1.4, 1.6, 2.5, 2.7, 0.0, 5.0, h=0.1),
                       box(1.5, 1.7, 0.9, 1.1, 0.0, 5.0, h=0.1)])  # fmt: skip
    flat = posts[np.abs(posts[:, 2] - 3.0) <= 0.8]
    base = FuzzyPlusController(GOAL, FULL.only()).decide(0.0, state(60), posts)
    assert base.name == "turn_right"
    assert _independent_clearance(flat, 60, math.degrees(base.heading)) < 0.8
    checked = FuzzyPlusController(GOAL, FULL.only("path_check")).decide(0.0, state(60), posts)
    assert checked.heading is not None
    assert wrap_angle(checked.heading - math.radians(60)) > 0  # a left turn
    assert _independent_clearance(flat, 60, math.degrees(checked.heading)) >= 0.8 - 0.01


# A street at camera height (KITTI's 1.7 m): the road under the vehicle is seen as points too.
STREET_Z = 1.7
STREET_GOAL = np.array([20.0, 0.0, STREET_Z])


def _road(x0, x1, y0, y1, h=0.5):
    """Points on the ground (z = 0) every ``h`` m."""
    xs, ys = np.meshgrid(np.arange(x0, x1 + 1e-9, h), np.arange(y0, y1 + 1e-9, h))
    return np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])


def test_top_ignores_road_patches_that_cannot_be_hit():
    # Six road markings of 1 × 1 m, 2.5 m apart along the way: nothing within 0.8 m of the
    # altitude (1.7 m above them), so nothing to avoid: fly to the target.
    marks = np.vstack([_road(2.0 + 2.5 * k, 3.0 + 2.5 * k, -0.5, 0.5) for k in range(6)])
    d = FuzzyPlusController(STREET_GOAL, FULL.only("top")).decide(0.0, state(z=STREET_Z), marks)
    assert d.name == "fly_to_target" and d.heading is None


def test_top_keeps_the_road_out_of_a_car_in_the_way():
    # A car 8–12 m ahead, y −1.5…1, 0.3–1.5 m high (its top 0.2 m under the altitude: it can be
    # hit), on a road seen from x = 0 to 14 m, 5 m either side. The nearest point that can be
    # hit is its near face: d = 8 m (less at most top_reach_m, the road at the car's foot), and
    # the command turns round it: past the corner on the chosen side by at least the 0.8 m
    # clearance's tangent, and no more than economy's 15° beyond that.
    car = box(8.0, 12.0, -1.5, 1.0, 0.3, 1.5)
    pts = np.vstack([_road(0.0, 14.0, -5.0, 5.0), car])
    d = FuzzyPlusController(STREET_GOAL, FULL).decide(0.0, state(z=STREET_Z), pts)
    assert d.name in ("turn_left", "turn_right")
    assert 8.0 - 1.0 - 1e-9 <= d.d <= 8.0 + 1e-9  # top_reach_m = 1.0
    corner = (8.0, 1.0) if d.name == "turn_left" else (8.0, -1.5)
    sign = 1.0 if d.name == "turn_left" else -1.0
    tangent = math.degrees(
        math.atan2(corner[1], corner[0]) + sign * math.asin(0.8 / math.hypot(*corner))
    )
    turn = sign * math.degrees(d.heading)
    assert sign * tangent - 1e-6 <= turn <= sign * tangent + 15.0 + 1e-6


def test_flown_paths_slow_down_with_the_velocity_loops_time_constant():
    # Straight ahead from 1.5 m/s towards 0.375 m/s with τ = 0.4 s: the velocity after k steps
    # is u + (v0 − u) a^k, a = e^(−dt/τ), and the distance flown by t is close to the integral
    # of the continuous lag, u t + (v0 − u) τ (1 − e^(−t/τ)).
    v0, u, tau, dt = 1.5, 0.375, 0.4, 0.05
    paths = flown_paths(np.zeros(3), 0.0, np.array([0.0]), u, 0.5, 3.0, dt, (v0, 0.0), tau)
    k = np.arange(1, paths.shape[1] + 1)
    a = math.exp(-dt / tau)
    assert np.allclose(paths[0, :, 0], np.cumsum(dt * (u + (v0 - u) * a**k)), atol=1e-12)
    assert np.allclose(paths[0, :, 1], 0.0)
    t = dt * k
    continuous = u * t + (v0 - u) * tau * (1.0 - np.exp(-t / tau))
    assert np.max(np.abs(paths[0, :, 0] - continuous)) < 0.05
    # Sideways at first: the vehicle flying +y at 1 m/s told to go +x drifts on along +y.
    side = flown_paths(np.zeros(3), 0.0, np.array([0.0]), u, 0.5, 3.0, dt, (0.0, 1.0), tau)
    assert side[0, -1, 1] == pytest.approx(dt * np.sum(a**k), abs=1e-9)
    # Without a velocity the speed is constant, as before.
    flat = flown_paths(np.zeros(3), 0.0, np.array([0.0]), u, 0.5, 3.0, dt)
    assert np.allclose(flat[0, :, 0], u * t, atol=1e-12)


def _braked_clearance(points, command_deg, v, tau=0.4, rate=0.5, horizon=12.0):
    """As :func:`_independent_clearance` from rest at the origin, heading 0: the velocity
    follows v along the heading with the lag dv/dt = (v·(cos h, sin h) − v_now) / τ, the
    heading slewing at ``rate`` (explicit Euler at 1 ms)."""
    x = y = h = vx = vy = 0.0
    c, dt = math.radians(command_deg), 1e-3
    best = math.inf
    for _ in range(int(horizon / dt)):
        e = (c - h + math.pi) % (2 * math.pi) - math.pi
        h += math.copysign(min(rate * dt, abs(e)), e)
        vx += (v * math.cos(h) - vx) * dt / tau
        vy += (v * math.sin(h) - vy) * dt / tau
        x, y = x + vx * dt, y + vy * dt
        best = min(best, float(np.hypot(points[:, 0] - x, points[:, 1] - y).min()))
    return best


# A dead end: a wall 3.5 m ahead across the way and one 1.5 m to the right along it. At cruise
# (turn radius 3 m) every heading's path comes within 0.8 m of a wall: a left turn reaches
# x = 3 m, 0.5 m from the front wall. At 0.75 m/s the same yaw rate turns on 1.5 m.
DEAD_END = np.vstack([box(3.5, 3.7, -10.0, 10.0, 0.0, 5.0, h=0.2),
                      box(-6.0, 3.5, -1.7, -1.5, 0.0, 5.0, h=0.2)])  # fmt: skip


def test_brake_slows_down_when_no_heading_clears_at_cruise():
    flat = DEAD_END[np.abs(DEAD_END[:, 2] - 3.0) <= 0.8]
    cruising = FuzzyPlusController(GOAL, FULL.only("path_check")).decide(0.0, state(), DEAD_END)
    assert cruising.speed is None  # without brake: the farthest path, at cruise
    assert _independent_clearance(flat, 0, math.degrees(cruising.heading), horizon=8.0) < 0.8
    braking = FULL.only("path_check", "brake")
    d = FuzzyPlusController(GOAL, braking).decide(0.0, state(), DEAD_END)
    assert d.speed == FULL.brake_speeds_mps[0]
    turn = wrap_angle(d.heading)
    assert turn > 0  # round to the left, away from the side wall
    # Checked as far as the controller looks: the turn and 3 m beyond, and at least the 4.5 m
    # it looks ahead at cruise (3 s × 1.5 m/s), here from a standstill (the state's speed 0).
    horizon = max(3.0 * 1.5 / d.speed, turn / 0.5 + 3.0 / d.speed)
    assert _braked_clearance(flat, math.degrees(d.heading), d.speed, horizon=horizon) >= 0.8 - 0.02
    # The same heading at cruise would not clear: the slower, tighter turn is what does.
    assert _independent_clearance(flat, 0, math.degrees(d.heading), horizon=horizon) < 0.8


def test_brake_is_not_used_where_a_heading_clears_at_cruise():
    # The same walls 8 m ahead: a left turn at cruise keeps 0.8 m, so the speed stays.
    far = DEAD_END + np.array([4.5, 0.0, 0.0])
    d = FuzzyPlusController(GOAL, FULL).decide(0.0, state(), far)
    assert d.heading is not None and d.speed is None


def test_brake_is_a_switch_on_by_default():
    assert FULL.brake
    assert FuzzyPlusController(GOAL, FULL).decide(0.0, state(), DEAD_END).speed is not None
    assert not FULL.only("path_check").brake
    # Without path_check there is no fan to fly slower: brake alone changes nothing.
    alone = FuzzyPlusController(GOAL, FULL.only("brake")).decide(0.0, state(), DEAD_END)
    paper = FuzzyPlusController(GOAL, FULL.only()).decide(0.0, state(), DEAD_END)
    assert (alone.name, alone.heading, alone.speed) == (paper.name, paper.heading, None)
    with pytest.raises(OptionsError, match="brake"):
        FuzzyPlusOptions(brake=1)


@pytest.mark.parametrize(
    "speeds",
    [(), (1.5,), (0.0,), (-0.5,), (0.3, 0.6), (math.nan,), [0.75], (True,), ("0.7",)],
)
def test_bad_brake_speeds_are_refused(speeds):
    if speeds == ():
        FuzzyPlusOptions(brake_speeds_mps=speeds)  # no slower speed: brake does nothing
        return
    with pytest.raises(OptionsError, match="brake_speeds_mps"):
        FuzzyPlusOptions(brake_speeds_mps=speeds)


# The final approach. A box beside the last 2 m to a goal 2 m ahead: 1.2 m to the left of the
# line, inside the zone's 2 m corridor, so the zone turns away from it; the line to the goal
# keeps 1.2 m > 0.8 m from it, so the approach flies to the goal.
NEAR_GOAL = np.array([2.0, 0.0, 3.0])
BESIDE = box(1.0, 2.5, 1.2, 2.0, 0.0, 5.0)


def test_approach_flies_to_a_goal_whose_line_is_clear():
    without = FuzzyPlusController(NEAR_GOAL, replace(FULL, approach=False))
    assert without.decide(0.0, state(), BESIDE).name in ("turn_left", "turn_right")
    d = FuzzyPlusController(NEAR_GOAL, FULL).decide(0.0, state(), BESIDE)
    assert d.name == "fly_to_target" and d.heading is None
    # Beyond approach_m it is the zone's decision again.
    far = FuzzyPlusController(NEAR_GOAL, replace(FULL, approach_m=1.9))
    assert far.decide(0.0, state(), BESIDE).name in ("turn_left", "turn_right")


def test_approach_needs_the_line_to_the_goal_clear():
    # The box moved to 0.7 m from the line: under the 0.8 m clearance.
    closer = BESIDE - np.array([0.0, 0.5, 0.0])
    d = FuzzyPlusController(NEAR_GOAL, FULL).decide(0.0, state(), closer)
    assert d.name != "fly_to_target"


def test_approach_needs_the_turn_onto_the_line_clear():
    # The goal 3 m behind (bearing −170.5°): the short way round is a right turn, centre
    # (0, −3) at the 3 m turn radius, through (3, −3) after a quarter turn. A post there is
    # 2.3 m and more from the straight line to the goal, but on the turn's arc.
    goal = np.array([-3.0, -0.5, 3.0])
    post = box(2.8, 3.2, -3.2, -2.8, 0.0, 5.0, h=0.2)
    ctl = FuzzyPlusController(goal, FULL)
    assert not ctl._approach(post, state()[0:3], 0.0)
    # Without the path check only the line counts, and it is clear.
    assert FuzzyPlusController(goal, replace(FULL, path_check=False))._approach(
        post, state()[0:3], 0.0
    )
    # With the post moved off the arc (to the left of the start) the turn is clear too.
    assert ctl._approach(post + np.array([0.0, 6.0, 0.0]), state()[0:3], 0.0)


def test_approach_flies_the_path_only_as_far_as_the_goal():
    # A wall 1.5 m beyond a goal 2 m ahead: the flight ends at the goal, so the wall does not
    # block the approach; path_check's own horizon (3 s, 4.5 m) would have reached it.
    wall = box(3.5, 3.7, -1.0, 1.0, 0.0, 5.0, h=0.2)
    assert FuzzyPlusController(NEAR_GOAL, FULL)._approach(wall, state()[0:3], 0.0)
    ctl = FuzzyPlusController(NEAR_GOAL, FULL)
    tree, need = ctl._path_points(wall, state()[0:3])
    assert ctl._path_clearance(tree, state()[0:3], 0.0, np.array([0.0]))[0] < need


# look: fly only where the camera looks. The goal 10 m ahead along x; the camera turned away.
@pytest.mark.parametrize("heading_deg, turns", [(0.0, False), (25.0, False), (90.0, True),
                                                (-150.0, True)])  # fmt: skip
def test_look_turns_to_the_goal_before_flying_to_it(heading_deg, turns):
    d = FuzzyPlusController(GOAL, FULL).decide(0.0, state(heading_deg), np.zeros((0, 3)))
    if not turns:  # within look_deg (30°): the simulator flies to the goal
        assert d.name == "fly_to_target" and d.heading is None and d.speed is None
        return
    # A slow turn to the goal's bearing (0°), named by the side of the optical axis it lies on.
    assert d.heading == pytest.approx(0.0) and d.speed == FULL.look_speed_mps
    assert d.name == ("turn_right" if heading_deg > 0 else "turn_left")
    off = FuzzyPlusController(GOAL, replace(FULL, look=False))
    assert off.decide(0.0, state(heading_deg), np.zeros((0, 3))).heading is None
    # Within look_min_m of the goal its bearing is ill-defined: no turn.
    near = state(heading_deg)
    near[0:2] = GOAL[0:2] - [0.5, 0.0]
    assert FuzzyPlusController(GOAL, FULL).decide(0.0, near, np.zeros((0, 3))).heading is None


def test_look_is_a_switch_and_leaves_the_approach_alone():
    assert "look" in SWITCHES and FULL.look
    paper = FuzzyPlusController(GOAL, FULL.only()).decide(0.0, state(90.0), np.zeros((0, 3)))
    assert paper.name == "fly_to_target" and paper.heading is None
    # The final approach has checked the turn onto the line to the goal: it is flown as is.
    d = FuzzyPlusController(NEAR_GOAL, FULL).decide(0.0, state(60.0), np.zeros((0, 3)))
    assert d.name == "fly_to_target" and d.heading is None
    for name in ("look_deg", "look_speed_mps", "look_min_m"):
        with pytest.raises(OptionsError, match=name):
            FuzzyPlusOptions(**{name: -1.0})
