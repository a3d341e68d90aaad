"""The ordering that is clear-cut on every distribution, on a handful of scenes each: the
straight line hits the obstacle that blocks it by construction, fuzzy-plus reaches the goal
clear of every obstacle on the same scene, wind and noise (points vision). Not on ``walls``:
there no controller gets through reliably yet (see the README's table), so nothing is
clear-cut; nor on ``forest``, whose flights are too slow for a test."""

import pytest

from quadavoid.datasets.campaign import scene_drawer
from quadavoid.sim.campaign import fly_task

SCENES = {"default": (0, 1), "dense": (0,)}


@pytest.mark.slow
@pytest.mark.parametrize("distribution", sorted(SCENES))
def test_fuzzy_plus_gets_through_where_the_straight_line_collides(distribution):
    draw = scene_drawer(0, distribution)
    for i in SCENES[distribution]:
        scene = draw(i)
        straight = fly_task(scene, "none", "points")
        plus = fly_task(scene, "fuzzy-plus", "points")
        assert straight["collision"] and not straight["success"], (distribution, i)
        assert plus["success"] and not plus["collision"], (distribution, i, plus["status"])
        assert plus["min_clearance_m"] > 0.3 > straight["min_clearance_m"]


@pytest.mark.slow
def test_on_a_dense_scene_fuzzy_plus_gets_through_where_fuzzy_and_the_field_hit():
    """Dense scene 4 (seed 0): obstacles beside one another with a narrow gap. fuzzy-plus
    reaches clear of every obstacle; the paper's fuzzy and the potential field hit one (the
    40-scene campaign in the README's table: fuzzy-plus collided in none of them). VFH+ hit one
    too until points vision triangulated keypoints from their first sighting; now it reaches,
    0.97 m clear."""
    scene = scene_drawer(0, "dense")(4)
    plus = fly_task(scene, "fuzzy-plus", "points")
    assert plus["success"] and not plus["collision"] and plus["min_clearance_m"] > 0.5, plus
    for other in ("fuzzy", "potential"):
        flight = fly_task(scene, other, "points")
        assert flight["collision"] and not flight["success"], (other, flight["status"])


@pytest.mark.slow
def test_vfh_reaches_the_goal_between_walls():
    """Walls scene 3 (seed 0): VFH+ flies clear of the boxes and walls to the goal; before the
    final approach it circled the goal at its turn radius, a wall always in its window, until
    the 90 s limit."""
    flight = fly_task(scene_drawer(0, "walls")(3), "vfh", "points")
    assert flight["success"] and not flight["collision"], flight["status"]
    assert flight["path_ratio"] < 1.1
