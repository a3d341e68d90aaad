"""The harder scene distributions (dense, forest, walls): read and checked by the same tables as
default.toml, and the scenes they draw measured on the worlds' true footprints."""

import itertools

import numpy as np
import pytest

from quadavoid.datasets.campaign import draw_scenes, load_distribution
from quadavoid.datasets.scene import DatasetError

A, D = np.array([0.0, 0.0]), np.array([20.0, 20.0])  # the empty base scene's A and D
ALONG = (D - A) / np.linalg.norm(D - A)
ACROSS = np.array([-ALONG[1], ALONG[0]])  # left of A → D


def _project(footprint: np.ndarray, axis: np.ndarray) -> tuple[float, float]:
    p = (footprint - A) @ axis
    return float(p.min()), float(p.max())


@pytest.mark.parametrize("name", ["default", "dense", "forest", "walls"])
def test_shipped_distributions_load(name):
    dist = load_distribution(name)
    assert dist["base"] == "empty"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[walls]\noffset = [3.0, 5.0]\nthikness = [0.2, 0.4]\n", r"\[walls\]: unknown key"),
        ("[walls]\nthickness = [-0.2, 0.4]\n", r"\[walls\] thickness: .* \(sizes must be > 0\)"),
        ("[gaps]\nwidth = [0.0, 2.0]\n", r"\[gaps\] width: .* \(sizes must be > 0\)"),
        ("gap_fraction = 1.5\n", r"gap_fraction: must be a number in \[0.0, 1.0\]"),
    ],
)
def test_new_keys_are_checked(tmp_path, text, match):
    bad = tmp_path / "bad.toml"
    bad.write_text('base = "empty"\n' + text)
    with pytest.raises(DatasetError, match=match):
        load_distribution(bad)


def test_dense_scenes_have_narrow_gaps_between_obstacles():
    scenes = draw_scenes(30, seed=0, distribution="dense")
    with_gap = 0
    for s in scenes:
        obstacles = s.world().obstacles
        assert 3 <= len(obstacles) <= 6
        stations: dict[float, list[tuple[float, float]]] = {}
        for o in obstacles:
            key = round(float((o.footprint.mean(axis=0) - A) @ ALONG), 6)
            stations.setdefault(key, []).append(_project(o.footprint, ACROSS))
        gaps = []
        for row in stations.values():  # obstacles side by side at one station
            row.sort()
            gaps += [b[0] - a[1] for a, b in itertools.pairwise(row)]  # face to face
        # A pole's prism circumscribes its circle (8 sides: up to 8 % wider than its radius).
        assert all(1.2 - 0.05 <= g <= 4.0 + 1e-9 for g in gaps), gaps
        with_gap += bool(gaps)
    assert with_gap >= 24  # gap_fraction 0.7 of 2–5 further obstacles: nearly every scene


def test_forest_scenes_are_poles_away_from_the_ends():
    for s in draw_scenes(20, seed=0, distribution="forest"):
        world = s.world()
        assert all(o.kind == "pole" for o in world.obstacles)
        assert 10 <= len(world.obstacles) <= 30
        ends = world.clearance(np.array([[0.0, 0.0, 3.0], [20.0, 20.0, 3.0]]))
        assert ends.min() > 4.0
        line = np.linspace([0.0, 0.0, 3.0], [20.0, 20.0, 3.0], 400)
        assert world.clearance(line).min() < 0.3  # the straight line is blocked


def test_walls_run_beside_the_line_and_an_obstacle_blocks_it():
    for s in draw_scenes(20, seed=0, distribution="walls"):
        world = s.world()
        walls = [o for o in world.obstacles if o.name.startswith("wall-")]
        assert sorted(w.name for w in walls) == ["wall-left", "wall-right"]
        for w in walls:
            lo, hi = _project(w.footprint, ACROSS)
            inner = lo if w.name == "wall-left" else -hi
            assert 3.0 - 1e-9 <= inner <= 5.0 + 1e-9  # the inner face's distance to the line
            assert 0.2 - 1e-9 <= hi - lo <= 0.5 + 1e-9  # thickness, parallel to the line
            a_lo, a_hi = _project(w.footprint, ALONG)
            assert a_lo <= -4.0 + 1e-9 and a_hi >= np.linalg.norm(D - A) + 4.0 - 1e-9
        line = np.linspace([0.0, 0.0, 3.0], [20.0, 20.0, 3.0], 400)
        others = [o for o in world.obstacles if not o.name.startswith("wall-")]
        assert 1 <= len(others) <= 3
        assert np.min([o.distance(line) for o in others]) < 0.3
