"""The zone's separating-axis test against a test of its own: two convex polygons overlap when
a vertex of one lies in the other or two of their edges cross."""

import numpy as np

from quadavoid.avoidance.zone import _polygons_overlap, convex_hull_xy


def _inside_convex(pt, poly):
    if len(poly) < 3:
        return False
    e = np.roll(poly, -1, axis=0) - poly
    r = pt - poly
    return bool(np.all(e[:, 0] * r[:, 1] - e[:, 1] * r[:, 0] >= 0))


def _segments_cross(a, b, c, d):
    def orient(p, q, r):
        return np.sign((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]))

    return orient(a, b, c) != orient(a, b, d) and orient(c, d, a) != orient(c, d, b)


def _overlap_by_edges(p, q):
    if any(_inside_convex(v, q) for v in p) or any(_inside_convex(v, p) for v in q):
        return True
    ep = [(p[i], p[(i + 1) % len(p)]) for i in range(len(p))]
    eq = [(q[i], q[(i + 1) % len(q)]) for i in range(len(q))]
    return any(_segments_cross(a, b, c, d) for a, b in ep for c, d in eq)


def test_polygons_overlap_agrees_with_vertices_and_crossing_edges():
    rng = np.random.default_rng(7)
    seen = {True: 0, False: 0}
    for _ in range(1500):
        p = convex_hull_xy(rng.normal(0.0, 1.0, (int(rng.integers(3, 12)), 2)))
        q = convex_hull_xy(rng.normal(rng.uniform(-3, 3, 2), 1.0, (int(rng.integers(3, 12)), 2)))
        if len(p) < 3 or len(q) < 3:
            continue
        truth = _overlap_by_edges(p, q)
        assert _polygons_overlap(p, q) == truth
        seen[truth] += 1
    assert min(seen.values()) > 300  # both outcomes exercised


def test_polygons_overlap_of_segments_and_points():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    assert _polygons_overlap(square, np.array([[0.5, 0.5]]))
    assert not _polygons_overlap(square, np.array([[1.5, 0.5]]))
    assert _polygons_overlap(square, np.array([[-1.0, 0.5], [2.0, 0.5]]))  # a crossing segment
    assert not _polygons_overlap(square, np.array([[-1.0, 2.5], [2.0, 1.5]]))
