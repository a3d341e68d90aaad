"""numba kernel for the obstacle zone's geometry: the separating-axis test of two convex
polygons, asked for every pair of clusters on every frame (a forest scene's 20–30 poles made
the numpy version a tenth of a flight's time)."""

from __future__ import annotations

from quadavoid.jit import njit

_NJIT = {"nogil": True, "fastmath": False, "error_model": "numpy"}


@njit(**_NJIT)
def _separated_along(p, q, ax, ay):
    """Whether the projections of the vertex sets ``p`` and ``q`` on the axis (ax, ay) leave a
    gap between them."""
    p_lo = p_hi = p[0, 0] * ax + p[0, 1] * ay
    for i in range(1, p.shape[0]):
        v = p[i, 0] * ax + p[i, 1] * ay
        p_lo, p_hi = min(p_lo, v), max(p_hi, v)
    q_lo = q_hi = q[0, 0] * ax + q[0, 1] * ay
    for i in range(1, q.shape[0]):
        v = q[i, 0] * ax + q[i, 1] * ay
        q_lo, q_hi = min(q_lo, v), max(q_hi, v)
    return p_hi < q_lo or q_hi < p_lo


@njit(**_NJIT)
def polygons_overlap(p, q):
    """Separating-axis test for two convex polygons (or segments, or points) (K, 2): False when
    an edge normal of either, or the x or y axis, separates them."""
    for poly in (p, q):
        k = poly.shape[0]
        if k < 2:
            continue
        for j in range(k):
            ex = poly[(j + 1) % k, 0] - poly[j, 0]
            ey = poly[(j + 1) % k, 1] - poly[j, 1]
            if (ex != 0.0 or ey != 0.0) and _separated_along(p, q, -ey, ex):
                return False
    return not (_separated_along(p, q, 1.0, 0.0) or _separated_along(p, q, 0.0, 1.0))
