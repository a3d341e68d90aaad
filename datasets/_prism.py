"""numba kernels for the obstacles' exact geometry: vertical prisms over convex footprints.

Two questions a flight asks of its world many thousand times: how far a point is from a prism
(every simulator step's clearance, :meth:`~quadavoid.datasets.world.Obstacle.signed_distance`)
and whether the segment from the camera to a keypoint passes through a prism (points vision's
occlusion, :func:`quadavoid.sim.vision.segment_hits_prism`). In numpy both build (N, K) arrays
per obstacle; a forest scene's 20–30 poles made them most of a flight's time.

A footprint is (K, 2), convex and counter-clockwise; a prism spans ``z_min`` ≤ z ≤ ``z_max``.
"""

from __future__ import annotations

import math

import numpy as np

from quadavoid.jit import njit

_NJIT = {"nogil": True, "fastmath": False, "error_model": "numpy"}


@njit(**_NJIT)
def prism_signed_distance(points, footprint, z_min, z_max):
    """Distance (N,) from ``points`` (N, 3) to the prism's surface: positive outside, negative
    inside (minus the depth below the nearest face)."""
    n, k = points.shape[0], footprint.shape[0]
    out = np.empty(n)
    for i in range(n):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        d2_edge = math.inf
        inside_xy = True
        for j in range(k):
            ax, ay = footprint[j, 0], footprint[j, 1]
            bx, by = footprint[(j + 1) % k, 0], footprint[(j + 1) % k, 1]
            ex, ey = bx - ax, by - ay
            rx, ry = x - ax, y - ay
            s = (rx * ex + ry * ey) / (ex * ex + ey * ey)
            s = min(max(s, 0.0), 1.0)
            dx, dy = rx - s * ex, ry - s * ey
            d2_edge = min(d2_edge, dx * dx + dy * dy)
            if ex * ry - ey * rx < 0.0:  # right of this edge: outside the footprint
                inside_xy = False
        d_edge = math.sqrt(d2_edge)
        below, above = z_min - z, z - z_max
        dz_out = max(max(below, above), 0.0)
        if inside_xy and dz_out == 0.0:
            out[i] = -min(d_edge, min(-below, -above))
        else:
            out[i] = math.hypot(0.0 if inside_xy else d_edge, dz_out)
    return out


@njit(**_NJIT)
def segments_through_prism(start, ends, footprint, z_min, z_max, shrink):
    """(M,) whether the segments ``start`` (3,) → ``ends[i]`` (M, 3) pass through the solid
    prism, leaving out each segment's last ``shrink`` metres (a point on the prism's own face
    must not occlude itself): Cyrus–Beck clipping against the prism's half-spaces, one per
    footprint edge plus the floor and the roof."""
    m, k = ends.shape[0], footprint.shape[0]
    out = np.zeros(m, np.bool_)
    # The segments' common start and the prism's box: a segment whose box misses the prism's
    # box cannot enter it.
    lo_x, hi_x = footprint[:, 0].min(), footprint[:, 0].max()
    lo_y, hi_y = footprint[:, 1].min(), footprint[:, 1].max()
    sx, sy, sz = start[0], start[1], start[2]
    for i in range(m):
        dx, dy, dz = ends[i, 0] - sx, ends[i, 1] - sy, ends[i, 2] - sz
        if (
            max(sx, sx + dx) < lo_x
            or min(sx, sx + dx) > hi_x
            or max(sy, sy + dy) < lo_y
            or min(sy, sy + dy) > hi_y
            or max(sz, sz + dz) < z_min
            or min(sz, sz + dz) > z_max
        ):
            continue
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        enter = 0.0
        leave = min(max(1.0 - shrink / max(length, 1e-12), 0.0), 1.0)
        for j in range(k + 2):
            if j < k:
                ax, ay = footprint[j, 0], footprint[j, 1]
                bx, by = footprint[(j + 1) % k, 0], footprint[(j + 1) % k, 1]
                nx, ny, nz = by - ay, -(bx - ax), 0.0  # outward normal; inside: n·x ≤ n·a
                c = nx * ax + ny * ay
            elif j == k:
                nx, ny, nz, c = 0.0, 0.0, 1.0, z_max
            else:
                nx, ny, nz, c = 0.0, 0.0, -1.0, -z_min
            num = c - (nx * sx + ny * sy + nz * sz)  # > 0: the start is inside this half-space
            den = nx * dx + ny * dy + nz * dz
            if den < 0.0:
                enter = max(enter, num / den)
            elif den > 0.0:
                leave = min(leave, num / den)
            elif num < 0.0:  # parallel to the plane and outside it
                leave = -1.0
            if enter >= leave:
                break
        out[i] = enter < leave
    return out
