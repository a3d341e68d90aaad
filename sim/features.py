"""Per-scene features for grouping campaign failures: how tight is the way past the obstacles.

:func:`narrowest_gap_m` measures, across the straight line A → D wherever an obstacle blocks
it, the free opening beside the obstacle on the wider side, and keeps the smallest along the
line: the narrowest gap a detour must pass through if it hugs the blocking obstacles.
"""

from __future__ import annotations

import numpy as np

from quadavoid.datasets.world import World

ALONG_STEP_M = 0.1  # stations along A → D [m]
STEP_M = 0.05  # sampling across the line [m]


def lateral_half_width_m(world: World, default: float = 6.0) -> float:
    """How far across the line the flyable space reaches: half the corridor's width, if the
    scene has a corridor (its walls are not obstacles, but they bound the scene), else
    ``default``."""
    corridors = world.spec.get("corridor", []) if world.spec else []
    if corridors:
        return float(min(c["width"] for c in corridors)) / 2.0
    return default


def narrowest_gap_m(world: World, radius_m: float, half_width_m: float | None = None) -> float:
    """The narrowest opening beside the blocked stretch of the straight line A → D [m].

    At every station along A → D (every ``ALONG_STEP_M``) where the vehicle, a sphere of
    ``radius_m``, would touch an obstacle (clearance < ``radius_m``), the horizontal line
    across A → D at the flight altitude is scanned out to ``half_width_m`` on each side (the
    corridor's half-width by default). Beyond the obstacles the line passes through, the free
    stretch on each side (where the vehicle's centre can be: clearance ≥ ``radius_m``) runs up
    to the next obstacle or the edge of the scene; its width plus the vehicle's diameter is
    that side's opening, face to face. The station's gap is the wider side's; the scene's is the
    smallest over stations. 0 means both sides are closed for the vehicle somewhere; a scene
    whose straight line is free returns ``2·half_width_m`` (nothing to pass).
    """
    if half_width_m is None:
        half_width_m = lateral_half_width_m(world)
    a, d = world.path.start, world.path.goal
    length = float(np.linalg.norm(d - a))
    along = (d - a) / length
    across = np.array([-along[1], along[0], 0.0]) / np.hypot(along[0], along[1])
    s = np.arange(0.0, length + ALONG_STEP_M / 2, ALONG_STEP_M)
    stations = a + s[:, None] * along  # (S, 3)
    blocked = world.clearance(stations) < radius_m
    if not blocked.any():
        return 2.0 * half_width_m
    # Centre positions across the line, out to the wall less the vehicle's radius.
    reach = half_width_m - radius_m
    n = int(np.floor(reach / STEP_M))
    offsets = np.arange(-n, n + 1) * STEP_M  # (L,), 0 at index n
    pts = stations[blocked][:, None, :] + offsets[None, :, None] * across  # (B, L, 3)
    free = (world.clearance(pts.reshape(-1, 3)) >= radius_m).reshape(pts.shape[:2])
    best = np.inf
    for row in free:
        wider = max(_side_gap(row[n:]), _side_gap(row[n::-1]))
        best = min(best, wider + 2.0 * radius_m if wider > 0 else 0.0)
    return float(best)


def _side_gap(free: np.ndarray) -> float:
    """Free width [m] for the vehicle's centre from index 0 (blocked) outward: skip the blocked
    run, then measure the free run after it (up to the next blocked sample or the end)."""
    idx = np.flatnonzero(free)
    if len(idx) == 0:
        return 0.0
    start = idx[0]
    blocked_after = np.flatnonzero(~free[start:])
    length = blocked_after[0] if len(blocked_after) else len(free) - start
    return length * STEP_M
