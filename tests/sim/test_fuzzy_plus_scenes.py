"""fuzzy-plus on campaign scenes (seed 0, default distribution, points vision) that it used to
collide in, judged against each scene's exact prisms; and the paper's fuzzy controller on the
same scenes, flown as it was before fuzzy-plus's path check existed (numbers recorded then)."""

from __future__ import annotations

import numpy as np
import pytest

from quadavoid.datasets.campaign import scene_drawer
from quadavoid.sim.loop import LoopOptions, fly_world
from quadavoid.sim.wind import Wind

RADIUS_M = 0.3  # LoopOptions.radius_m: the vehicle as a sphere


def _fly(index: int, controller: str):
    sc = scene_drawer(0, "default")(index)
    world = sc.world()
    options = LoopOptions(
        vision="points", controller=controller, seed=sc.seed,
        pixel_sigma=sc.pixel_sigma, dropout=sc.dropout,
    )  # fmt: skip
    wind = Wind.gusts(sigma=sc.gust_sigma, seed=sc.seed) if sc.gust_sigma > 0 else None
    return world, fly_world(world, options, wind=wind)


def _clearance(world, positions: np.ndarray) -> float:
    """Closest approach of the vehicle's centre to any obstacle's prism, point by point."""
    pos = positions[np.all(np.isfinite(positions), axis=1)]
    return float(min(o.distance(pos).min() for o in world.obstacles))


# Scene 495: a side switch at 1.6 m with the vehicle turned towards the next box; 661: a switch
# of side at 2.6 m into the gap beside a pole; 825: left, right, left again between a box and a
# thin pole. fuzzy-plus without the path check touched each (clearance 0).
@pytest.mark.slow
@pytest.mark.parametrize("index", [495, 661, 825])
def test_fuzzy_plus_flies_formerly_colliding_scenes_clear(index):
    world, flight = _fly(index, "fuzzy-plus")
    assert flight.reached
    assert _clearance(world, flight.flight.positions) > RADIUS_M


# The paper's controller on two of them: status, closest approach and path length, recorded
# before the path check and recorded again when points vision began to triangulate a keypoint
# from its first sighting (PointsVision.track_baseline; 661: path 33.928 m before, 825:
# clearance 1.826 m, path 33.802 m). fuzzy-plus's additions leave it as it is.
@pytest.mark.slow
@pytest.mark.parametrize(
    ("index", "reached", "clearance", "path_m"),
    [(661, True, 0.0, 32.5820), (825, True, 1.8228, 33.8038)],
)
def test_fuzzy_is_unchanged(index, reached, clearance, path_m):
    world, flight = _fly(index, "fuzzy")
    assert flight.reached is reached
    assert _clearance(world, flight.flight.positions) == pytest.approx(clearance, abs=1e-3)
    assert flight.flight.path_length_m == pytest.approx(path_m, abs=1e-3)
