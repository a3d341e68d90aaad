"""The prism kernels (datasets._prism) against geometry computed another way."""

import numpy as np

from quadavoid.datasets._prism import prism_signed_distance, segments_through_prism
from quadavoid.datasets.world import Obstacle
from quadavoid.sim.vision import segment_hits_prism


def _random_prism(rng):
    k = int(rng.integers(3, 10))
    angles = np.sort(rng.uniform(0.0, 2 * np.pi, k))
    footprint = np.column_stack([np.cos(angles), np.sin(angles)]) * rng.uniform(0.3, 2.0)
    return footprint + rng.uniform(-2, 2, 2), 0.0, float(rng.uniform(1.0, 5.0))


def _inside(points, footprint, z_min, z_max):
    """Inside the solid prism: left of every counter-clockwise edge and between floor and roof."""
    a, b = footprint, np.roll(footprint, -1, axis=0)
    rel = points[:, None, :2] - a[None]
    edge = (b - a)[None]
    left = edge[..., 0] * rel[..., 1] - edge[..., 1] * rel[..., 0] >= 0
    return left.all(axis=1) & (points[:, 2] >= z_min) & (points[:, 2] <= z_max)


def test_signed_distance_of_a_box_is_the_closed_form():
    rng = np.random.default_rng(3)
    centre, half = np.array([1.0, -2.0, 2.5]), np.array([1.5, 0.5, 2.5])
    lo, hi = centre - half, centre + half
    footprint = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    pts = rng.uniform(-6, 6, (4000, 3)) + centre
    q = np.abs(pts - centre) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    truth = np.where((q <= 0).all(axis=1), q.max(axis=1), outside)
    got = prism_signed_distance(pts, footprint, lo[2], hi[2])
    np.testing.assert_allclose(got, truth, atol=1e-12)
    box = Obstacle("b", "box", footprint, lo[2], hi[2])
    np.testing.assert_allclose(box.distance(pts), np.maximum(truth, 0.0), atol=1e-12)


def test_a_segment_is_blocked_exactly_when_points_along_it_are_inside():
    rng = np.random.default_rng(4)
    s = np.linspace(0.0, 1.0, 4001)
    checked = blocked_seen = 0
    for _ in range(60):
        footprint, z0, z1 = _random_prism(rng)
        start = rng.uniform(-5, 5, 3)
        ends = rng.uniform(-5, 5, (40, 3))
        ends[:, 2] = rng.uniform(-1, 6, 40)
        got = segments_through_prism(start, ends, footprint, z0, z1, 1e-3)
        ob = Obstacle("p", "pole", footprint, z0, z1)
        assert np.array_equal(got, segment_hits_prism(start, ends, ob))
        for end, hit in zip(ends, got, strict=True):
            length = np.linalg.norm(end - start)
            along = start + s[:, None] * (end - start)
            along = along[s * length <= length - 1e-3]
            depth = prism_signed_distance(along, footprint, z0, z1)
            if np.abs(depth).min() < 1e-2 and not (depth < -1e-2).any():
                continue  # grazing the surface: the sampling cannot decide
            assert hit == bool(_inside(along, footprint, z0, z1).any())
            checked += 1
            blocked_seen += hit
    assert checked > 2000 and blocked_seen > 100  # both outcomes were exercised


def test_a_point_on_a_face_does_not_occlude_itself_but_one_behind_is_hidden():
    footprint = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    start = np.array([-3.0, 1.0, 1.0])
    on_face = np.array([[0.0, 1.0, 1.0]])
    behind = np.array([[2.5, 1.0, 1.0]])
    assert not segments_through_prism(start, on_face, footprint, 0.0, 3.0, 1e-3)[0]
    assert segments_through_prism(start, behind, footprint, 0.0, 3.0, 1e-3)[0]
    over = np.array([[2.5, 1.0, 3.5]])  # the ray passes over the roof
    above = np.array([-3.0, 1.0, 3.5])
    assert not segments_through_prism(above, over, footprint, 0.0, 3.0, 1e-3)[0]
