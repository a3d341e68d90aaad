"""The loop's controllers: one interface, the fuzzy side hysteresis, the registry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadavoid.errors import OptionsError
from quadavoid.frames import yaw_from_heading
from quadavoid.sim import controllers as controllers_module
from quadavoid.sim.controllers import (
    CONTROLLERS,
    FuzzyController,
    PotentialController,
    StraightController,
    make_controller,
)

GOAL = np.array([20.0, 0.0, 2.0])
# Hand-worked for d = 6 m, θ = 0 (B straight ahead on the line R→T): 'zero' 0.9, 'far' 0.1,
# Table 2's Zero± row → BR and R; the centroid of max(min(.9, BR), min(.1, R)) is −51.82°
# (numeric snippet in tests/avoidance/test_zone.py); the left turn is its mirror image.
RIGHT_DEG, LEFT_DEG = -51.8239366963, 51.8239366963


def box(x0, x1, y0, y1, z0=0.0, z1=3.0, h=0.25):
    """Keypoints on the faces of an axis-aligned box, spacing h."""
    g = np.stack(
        np.meshgrid(*(np.linspace(a, b, round((b - a) / h) + 1) for a, b in
                      ((x0, x1), (y0, y1), (z0, z1))), indexing="ij"),
        -1,
    ).reshape(-1, 3)  # fmt: skip
    on = np.zeros(len(g), bool)
    for axis, (a, b) in enumerate(((x0, x1), (y0, y1), (z0, z1))):
        on |= np.isclose(g[:, axis], a) | np.isclose(g[:, axis], b)
    return g[on]


def state_at_origin():
    """Level at (0, 0, 2), the optical axis along +x (towards GOAL)."""
    s = np.zeros(16)
    s[0:3] = [0.0, 0.0, 2.0]
    s[8] = yaw_from_heading(0.0)
    return s


def test_fuzzy_side_hysteresis_by_hand():
    c = FuzzyController(GOAL)
    s = state_at_origin()
    # y from −1.5 to 1 m at 6 m: C further out than A, α2 = 14.0° > α1 = 9.5° → left.
    wider_right = box(6.0, 7.0, -1.5, 1.0)
    # y from −1 to 1.5 m: α1 = 14.0° > α2 = 9.5°, the rule says right, but by 4.6° only.
    slightly_wider_left = box(6.0, 7.0, -1.0, 1.5)
    # y from −1 to 4 m: α1 = 33.7°, α2 = 9.5°: right leads by 24° > switch_margin_deg (10°).
    much_wider_left = box(6.0, 7.0, -1.0, 4.0)

    d = c.decide(0.0, s, wider_right)
    assert d.name == "turn_left" and math.degrees(d.heading) == pytest.approx(LEFT_DEG, abs=1e-6)
    assert d.d == pytest.approx(6.0) and d.theta == pytest.approx(0.0, abs=1e-12)
    assert d.zone.geometry.turn == "left"
    # Committed to the left: a zone that leans right by less than the margin keeps it, and the
    # forced side gives the left turn's heading on that same zone.
    d = c.decide(0.1, s, slightly_wider_left)
    assert d.zone.geometry.turn == "right"
    assert d.name == "turn_left" and math.degrees(d.heading) == pytest.approx(LEFT_DEG, abs=1e-6)
    # The other side clearly wider: switch.
    d = c.decide(0.2, s, much_wider_left)
    assert d.name == "turn_right"
    assert math.degrees(d.heading) == pytest.approx(RIGHT_DEG, abs=1e-6)
    # Committed right now; clear of obstacles (no points) for less than commit_release_s ...
    assert c.decide(0.5, s, np.zeros((0, 3))).name == "fly_to_target"
    assert c.decide(0.9, s, wider_right).name == "turn_right"  # ... the side is kept
    # ... then commit_release_s (1 s) after the last turn (at 0.9 s): a fresh choice by α1 > α2.
    assert c.decide(1.5, s, np.zeros((0, 3))).heading is None
    assert c.decide(2.0, s, wider_right).name == "turn_left"


def test_fuzzy_computes_the_zone_once_per_frame(monkeypatch):
    calls = []
    real = controllers_module.obstacle_zone

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(controllers_module, "obstacle_zone", counting)
    c = FuzzyController(GOAL)
    s = state_at_origin()
    c.decide(0.0, s, box(6.0, 7.0, -1.5, 1.0))
    c.decide(0.1, s, box(6.0, 7.0, -1.0, 1.5))  # the forced side: still one zone
    assert len(calls) == 2


def test_baselines_and_registry():
    s = state_at_origin()
    straight = StraightController()
    assert not straight.looks
    assert straight.decide(0.0, s, box(6.0, 7.0, -1.0, 1.0)).heading is None
    # The potential field pushes away from a point left of the line: a heading right of +x.
    d = PotentialController(GOAL).decide(0.0, s, np.array([[3.0, 0.5, 2.0]]))
    assert d.name == "repel" and d.heading < 0
    assert set(CONTROLLERS) == {"fuzzy", "none", "potential", "vfh", "fuzzy-plus"}
    assert isinstance(make_controller("none", GOAL), StraightController)
    with pytest.raises(OptionsError, match="unknown controller 'magic'") as info:
        make_controller("magic", GOAL)
    assert info.value.field == "controller"


@pytest.mark.parametrize(("nose_deg", "kept"), [(90.0, True), (-90.0, False)])
def test_fuzzy_zone_looks_along_the_optical_axis_not_the_yaw(nose_deg, kept):
    """Hand-worked: a box at x ∈ [−4, −2], y ∈ [1, 2], behind R on the way to GOAL (+x). It is
    ahead only of a nose looking +y (the vector to its centre, (−3, 1.5), makes 63° with +y and
    117° with −y). The yaw ψ = heading − 45° would look at 45° (or −135°), and get both wrong."""
    s = state_at_origin()
    s[8] = yaw_from_heading(math.radians(nose_deg))
    decision = FuzzyController(GOAL).decide(0.0, s, box(-4.0, -2.0, 1.0, 2.0))
    obstacles = decision.zone.obstacles
    assert (len(obstacles) == 1) is kept
    if kept:
        np.testing.assert_allclose(np.sort(obstacles[0].hull_xy[:, 0])[[0, -1]], [-4.0, -2.0])


def test_clear_approach_measures_the_segment_to_the_goal():
    from quadavoid.sim.controllers import clear_approach

    p, g = np.array([0.0, 0.0, 3.0]), np.array([4.0, 0.0, 3.0])
    pts = np.array([[2.0, 0.7, 3.0]])  # 0.7 m beside the middle of the segment
    assert not clear_approach(pts, p, g, 6.0, 0.8, 1.0)
    assert clear_approach(pts, p, g, 6.0, 0.6, 1.0)
    # Beyond the goal the distance is to the goal itself, not to the line through it.
    assert clear_approach(np.array([[5.0, 0.0, 3.0]]), p, g, 6.0, 0.8, 1.0)
    assert not clear_approach(np.array([[4.5, 0.0, 3.0]]), p, g, 6.0, 0.8, 1.0)
    # Out of the altitude band a point does not block; the goal must be within reach.
    assert clear_approach(np.array([[2.0, 0.0, 1.5]]), p, g, 6.0, 0.8, 1.0)
    assert not clear_approach(np.zeros((0, 3)), p, g, 3.9, 0.8, 1.0)
    assert clear_approach(np.zeros((0, 3)), p, g, 4.1, 0.8, 1.0)


@pytest.mark.parametrize("name", ["vfh", "potential"])
def test_baselines_hand_over_to_the_goal_beside_a_wall(name):
    """A wall 2 m beside the line keeps VFH+'s histogram blocked and the field repelling
    everywhere along it; within reach of the goal with the line to it clear, both fly to the
    goal (they cruise and cannot stop at it otherwise)."""
    from quadavoid.avoidance.vfh import VfhOptions
    from quadavoid.sim.controllers import ControllerOptions, PotentialOptions

    xs = np.arange(-6.0, 30.0, 0.2)
    wall = np.column_stack([xs, np.full_like(xs, 2.0), np.full_like(xs, 3.0)])
    near = np.zeros(16)
    near[0:3], near[8] = [16.0, 0.0, 3.0], yaw_from_heading(0.0)
    far = near.copy()
    far[0] = 6.0
    goal = np.array([20.0, 0.0, 3.0])
    assert make_controller(name, goal).decide(0.0, near, wall).name == "fly_to_target"
    assert make_controller(name, goal).decide(0.0, far, wall).name != "fly_to_target"
    off = ControllerOptions(vfh=VfhOptions(approach_m=0.0),
                            potential=PotentialOptions(approach_m=0.0))  # fmt: skip
    assert make_controller(name, goal, off).decide(0.0, near, wall).name != "fly_to_target"
