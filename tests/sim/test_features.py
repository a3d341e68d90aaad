"""The narrowest gap beside the straight line, against the geometry of poles placed by hand."""

from __future__ import annotations

import copy
import math

import pytest

from quadavoid.datasets.world import load_world, scene_file, world_from_spec
from quadavoid.sim.features import STEP_M, lateral_half_width_m, narrowest_gap_m

R = 0.3  # vehicle radius


def _world_with_poles(poles):
    spec = copy.deepcopy(load_world(scene_file("empty"), textures=False).spec)
    spec["box"] = []
    spec["pole"] = [
        {"name": f"p{k}", "center": list(c), "radius": r, "height": 7.0}
        for k, (c, r) in enumerate(poles)
    ]
    return world_from_spec(spec, textures=False)


def _on_line(s, offset):
    # A (0, 0) → D (20, 20); left of the line is (-1, 1)/√2.
    return (s * 20 - offset / math.sqrt(2), s * 20 + offset / math.sqrt(2))


def test_one_pole_leaves_the_corridor_beside_it():
    world = _world_with_poles([(_on_line(0.5, 0.2), 0.4)])
    half = lateral_half_width_m(world)
    assert half == 6.0  # the empty scene's corridor is 12 m wide
    # Across the pole's centre it spans [0.2 - 0.4, 0.2 + 0.4] m; the wider side (right) is
    # open from -0.2 m to the wall at -6 m: 5.8 m, the narrowest along the line.
    assert narrowest_gap_m(world, R) == pytest.approx(6.0 - 0.2, abs=2 * STEP_M)


def test_two_poles_make_a_gap_on_the_wider_side():
    # The blocking pole spans [-0.3, 0.3]; a second pole on the left, its centre 2.5 m from the
    # line at the same station, leaves 2.5 - 0.5 - 0.3 = 1.7 m face to face on the left;
    # the right side is 6 - 0.3 = 5.7 m: the right is the way, 5.7 m.
    both = _world_with_poles([(_on_line(0.5, 0.0), 0.3), (_on_line(0.5, 2.5), 0.5)])
    assert narrowest_gap_m(both, R) == pytest.approx(5.7, abs=2 * STEP_M)
    # Close the right side with a third pole 1.5 m right of the line: right opening
    # 1.5 - 0.4 - 0.3 = 0.8 m, the left 1.7 m: the gap is 1.7 m.
    three = _world_with_poles(
        [(_on_line(0.5, 0.0), 0.3), (_on_line(0.5, 2.5), 0.5), (_on_line(0.5, -1.5), 0.4)]
    )
    assert narrowest_gap_m(three, R) == pytest.approx(1.7, abs=2 * STEP_M)


def test_a_free_line_reports_the_whole_width():
    world = _world_with_poles([(_on_line(0.5, 4.0), 0.3)])
    assert narrowest_gap_m(world, R) == 12.0
