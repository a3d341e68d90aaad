"""The obstacle zone of Fig. 4 from keypoints in the base frame.

Pipeline (one pass, plain arrays in and frozen dataclasses out):

1. drop points behind the vehicle (behind both its heading and its way to the target) and beyond
   the look-ahead range;
2. drop statistical outliers and split the rest into obstacles (DBSCAN);
3. give each obstacle its vertical region: the convex hull of its points in the horizontal plane
   and its height range (the blue prisms of Fig. 10);
4. keep the obstacles whose region meets the corridor R→T (inflated by a margin);
5. the zone Z is the nearest kept obstacle plus every kept obstacle that overlaps it as seen
   from R (too close in bearing for the vehicle to pass between them);
6. Fig. 4's geometry on Z: A (leftmost as seen from R), C (rightmost), B (nearest), d = |RB|,
   θ (signed supplement of ∠R-B-T), α1, α2, and the turn (right if α1 > α2, else left).

Frames (DESIGN.md): earth x, y horizontal, z up. ``heading`` is the direction of travel — the
camera's optical axis, counter-clockwise from +x — not the body yaw ψ (the optical axis points
45° left of body x: :func:`quadavoid.frames.heading_from_yaw`). All the geometry is
horizontal: z only enters the vertical regions. Angles are radians. Bearings and θ
are measured in the corridor frame: u = unit(T − R), "left" = u rotated +90° (counter-clockwise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadavoid.avoidance.errors import AvoidanceError

BACKENDS = ("scipy", "open3d")


@dataclass(frozen=True)
class ZoneOptions:
    """How points become obstacles and which obstacles matter. Lengths in metres."""

    # Camera's useful range, and the top of the fuzzy distance universe (membership table).
    look_ahead_m: float = 15.0
    # Half-width of the corridor R→T: vehicle half-span (~0.3 m) plus a safety margin.
    corridor_half_width_m: float = 1.5
    # "In or near" the corridor: an obstacle this far outside it still counts.
    corridor_margin_m: float = 0.5
    # The corridor is a slab of the flight altitude ± this: points above or below it (floor,
    # ceiling, a low kerb) cannot be hit flying level, and clustered with an obstacle they
    # would merge it with the floor into one huge region. None keeps every height.
    vertical_margin_m: float | None = 1.0
    # Two obstacles closer than this (as seen from R, at the nearer one's range) cannot be
    # flown between and form one zone.
    min_gap_m: float = 1.0
    # Statistical outlier removal: mean distance to this many nearest neighbours (self included,
    # as open3d counts) above mean + std_ratio · std drops the point.
    outlier_neighbors: int = 8
    outlier_std_ratio: float = 2.0
    # DBSCAN: neighbourhood radius and the number of points (self included) that make a core.
    # The radius equals min_gap_m: points closer than a gap the vehicle could fly through
    # belong to one obstacle.
    cluster_eps_m: float = 1.0
    cluster_min_points: int = 4
    # "open3d" (remove_statistical_outlier, cluster_dbscan) or "scipy" (cKDTree + a union–find
    # over the core pairs, same algorithms and the same labels on our scenes). Measured on 2
    # cores (benchmarks/bench_fuzzy.py, outlier removal + DBSCAN) open3d took 9.5 ms vs scipy's
    # 14 ms at 2 000 points (about even on one thread), and 0.7 s vs 2.4 s at 20 000, when the
    # scipy backend still joined clusters by scipy.sparse's connected components. The
    # closed loop's zone holds ~1 600 points, where the whole zone costs the same either way
    # (4–5 ms a frame, the demo flight's zones replayed on a loaded machine), and open3d's
    # import costs 2–3 s of start-up: scipy is the default, open3d for large clouds.
    backend: str = "scipy"

    def __post_init__(self) -> None:
        for name in ("look_ahead_m", "corridor_half_width_m", "cluster_eps_m", "outlier_std_ratio"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise AvoidanceError(f"ZoneOptions.{name} must be finite and > 0, got {v}")
        for name in ("corridor_margin_m", "min_gap_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise AvoidanceError(f"ZoneOptions.{name} must be finite and ≥ 0, got {v}")
        v = self.vertical_margin_m
        if v is not None and not (math.isfinite(v) and v > 0):
            raise AvoidanceError(f"ZoneOptions.vertical_margin_m must be > 0 or None, got {v}")
        if self.outlier_neighbors < 2 or self.cluster_min_points < 1:
            raise AvoidanceError("ZoneOptions: outlier_neighbors ≥ 2 and cluster_min_points ≥ 1")
        if self.backend not in BACKENDS:
            raise AvoidanceError(
                f"ZoneOptions.backend must be one of {BACKENDS}, got {self.backend!r}"
            )


@dataclass(frozen=True)
class PointCluster:
    """One obstacle as seen: a cluster of keypoints and its vertical region (Fig. 10's blue
    area). Not the true geometry (:class:`quadavoid.datasets.Obstacle`): only what was seen."""

    points_in_base: np.ndarray  # (N, 3) its keypoints
    hull_xy: np.ndarray  # (H, 2) convex hull in the horizontal plane, counter-clockwise
    z_min: float
    z_max: float


@dataclass(frozen=True)
class ZoneGeometry:
    """Fig. 4 on the zone Z. Points are (3,) in the base frame; lengths m, angles rad."""

    A: np.ndarray  # leftmost keypoint as seen from R (largest bearing left of R→T)
    B: np.ndarray  # nearest keypoint (horizontal distance)
    C: np.ndarray  # rightmost keypoint
    d: float  # |RB|, horizontal
    theta: float  # π − ∠RBT, > 0 when B is left of R→T (the slope rule, see membership.py)
    alpha1: float  # bearing of A left of R→T (> 0 when A is left of the line)
    alpha2: float  # bearing of C right of R→T (> 0 when C is right of the line)
    turn: str  # "right" if alpha1 > alpha2 else "left"


@dataclass(frozen=True)
class Zone:
    """Result of :func:`obstacle_zone`: every obstacle found, the ones in the corridor, the zone
    (indices into ``obstacles``) and its geometry; ``geometry is None`` means fly to the target."""

    obstacles: tuple[PointCluster, ...]  # every cluster found, in label order
    in_corridor: tuple[int, ...]
    zone: tuple[int, ...]
    geometry: ZoneGeometry | None


# ---------------------------------------------------------------------------------------------
# Outliers and clusters
# ---------------------------------------------------------------------------------------------


def remove_outliers(points: np.ndarray, options: ZoneOptions) -> np.ndarray:
    """Boolean mask (N,) of the points kept by statistical outlier removal.

    Exact duplicates (the same point reported by several frames) are judged once: with many
    copies every neighbour distance is 0, the spread is 0, and open3d's strict threshold then
    drops every point.
    """
    unique, inverse = unique_rows(points)
    if len(unique) < len(points):
        return _remove_outliers_unique(unique, options)[inverse]
    return _remove_outliers_unique(points, options)


def unique_rows(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(points, axis=0, return_inverse=True)`` for (N, D) floats: the distinct rows
    (M, D) in lexicographic order and the index (N,) of each row among them; a lexicographic
    argsort instead of numpy's sort of rows as structured records (3× faster)."""
    n = points.shape[0]
    order = np.lexsort(points.T[::-1])  # (N,) by the first column, then the second, …
    rows = points[order]
    first = np.ones(n, dtype=bool)  # (N,) the first of each run of equal rows
    if n > 1:
        np.any(rows[1:] != rows[:-1], axis=1, out=first[1:])
    inverse = np.empty(n, dtype=np.int64)
    inverse[order] = np.cumsum(first) - 1
    return rows[first], inverse


def _remove_outliers_unique(points: np.ndarray, options: ZoneOptions) -> np.ndarray:
    n = points.shape[0]
    if n <= options.outlier_neighbors:
        return np.ones(n, dtype=bool)  # too few points for statistics: keep them all
    if options.backend == "open3d":
        o3d = _open3d()
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
        _, kept = pcd.remove_statistical_outlier(
            options.outlier_neighbors, options.outlier_std_ratio
        )
        mask = np.zeros(n, dtype=bool)
        mask[np.asarray(kept, dtype=np.int64)] = True
        return mask
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(points).query(points, k=options.outlier_neighbors)  # (N, k), self first
    mean = dist.mean(axis=1)
    threshold = mean.mean() + options.outlier_std_ratio * mean.std(ddof=1)
    return mean <= threshold


def cluster_points(points: np.ndarray, options: ZoneOptions) -> np.ndarray:
    """DBSCAN labels (N,) int: 0, 1, … per obstacle in order of first point, −1 for noise."""
    n = points.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    if options.backend == "open3d":
        o3d = _open3d()
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
        raw = np.asarray(
            pcd.cluster_dbscan(options.cluster_eps_m, options.cluster_min_points), dtype=np.int64
        )
        return _relabel(raw)
    from scipy.spatial import cKDTree

    from quadavoid.avoidance._dbscan import dbscan_labels

    pairs = cKDTree(points).query_pairs(options.cluster_eps_m, output_type="ndarray")  # (P, 2)
    # Core points (≥ cluster_min_points within eps, self included) joined through core–core
    # pairs; a border point joins the cluster of its first core neighbour in pair order.
    labels = dbscan_labels(n, pairs.astype(np.int64, copy=False), options.cluster_min_points)
    return _relabel(labels)


def _relabel(labels: np.ndarray) -> np.ndarray:
    """Labels renumbered 0, 1, … in order of each cluster's first point; −1 stays −1."""
    out = np.full(labels.shape, -1, dtype=np.int64)
    valid = labels >= 0
    if not valid.any():
        return out
    uniq, first = np.unique(labels[valid], return_index=True)
    rank = np.empty(len(uniq), dtype=np.int64)
    rank[np.argsort(first)] = np.arange(len(uniq))
    out[valid] = rank[np.searchsorted(uniq, labels[valid])]
    return out


def _open3d():
    from quadavoid.deps import import_open3d

    return import_open3d()


def convex_hull_xy(xy: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (H, 2) of (N, 2) points; 1 or 2 rows when degenerate.

    The hull's vertices are the input points themselves (OpenCV's Sklansky scan picks them,
    in float32 relative to the first point: far below a keypoint's error).
    """
    import cv2

    xy = np.asarray(xy, dtype=np.float64)
    if xy.shape[0] >= 3:
        rel = (xy - xy[0]).astype(np.float32)
        idx = cv2.convexHull(rel, returnPoints=False).reshape(-1)
        if len(idx) >= 3:
            hull = xy[idx]
            x, y = hull[:, 0], hull[:, 1]
            area2 = float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
            tol = 1e-12 * max(float(np.ptp(xy, axis=0).max()), 1e-300) ** 2
            if area2 > tol:
                return hull  # counter-clockwise
            if area2 < -tol:
                return hull[::-1]
        # collinear: fall through to the segment
    uniq = np.unique(xy, axis=0)
    if uniq.shape[0] <= 1:
        return uniq
    direction = uniq[-1] - uniq[0]
    t = (uniq - uniq[0]) @ direction
    return uniq[[int(np.argmin(t)), int(np.argmax(t))]]


# ---------------------------------------------------------------------------------------------
# Geometry
# ---------------------------------------------------------------------------------------------


def _check_vec(name: str, v: object, n: tuple[int, ...]) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64)
    if a.shape not in n:
        raise AvoidanceError(f"{name} must have shape {' or '.join(map(str, n))}, got {a.shape}")
    if not np.isfinite(a).all():
        raise AvoidanceError(f"{name} must be finite, got {a}")
    return a


def _corridor_frame(
    position: np.ndarray, target: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float]:
    rt = target[:2] - position[:2]
    length = float(np.hypot(*rt))
    if length < 1e-9:
        raise AvoidanceError("the target is at the vehicle's position: no direction to fly")
    u = rt / length
    left = np.array([-u[1], u[0]])
    return u, left, length


def _polygons_overlap(p: np.ndarray, q: np.ndarray) -> bool:
    """Separating-axis test for two convex polygons (or segments/points) given as (K, 2)."""
    from quadavoid.avoidance._geometry import polygons_overlap

    return bool(
        polygons_overlap(
            np.ascontiguousarray(p, dtype=np.float64), np.ascontiguousarray(q, dtype=np.float64)
        )
    )


def signed_theta(position: np.ndarray, b: np.ndarray, target: np.ndarray) -> float:
    """θ = π − ∠R-B-T, signed: > 0 when B is left of R→T (path R→B→T bends clockwise).

    The paper's rule "slope of BT larger than slope of RB ⇒ θ > 0" read in the corridor frame
    (x along R→T, y to its right); as a rotation it is the clockwise turn from RB to BT.
    """
    rb = b[:2] - position[:2]
    bt = target[:2] - b[:2]
    cross = rb[0] * bt[1] - rb[1] * bt[0]  # > 0: BT is counter-clockwise of RB
    return float(math.atan2(-cross, float(rb @ bt)))


def zone_geometry(
    points_in_base: np.ndarray, position: np.ndarray, target: np.ndarray
) -> ZoneGeometry:
    """Fig. 4's A, B, C, d, θ, α1, α2 and the turn for the zone's points (N ≥ 1, (N, 3))."""
    pts = np.asarray(points_in_base, dtype=np.float64)
    pts = _check_vec("points_in_base", pts, ((pts.shape[0] if pts.ndim else 0, 3),))
    if pts.shape[0] == 0:
        raise AvoidanceError("zone_geometry needs at least one point")
    position = _check_vec("position", position, ((3,), (2,)))
    target = _check_vec("target", target, ((3,), (2,)))
    u, left, _ = _corridor_frame(position, target)
    rel = pts[:, :2] - position[:2]  # (N, 2)
    bearing = np.arctan2(rel @ left, rel @ u)  # (N,) > 0 left of R→T
    i_a, i_c = int(np.argmax(bearing)), int(np.argmin(bearing))
    dist = np.hypot(rel[:, 0], rel[:, 1])
    i_b = int(np.argmin(dist))
    alpha1, alpha2 = float(bearing[i_a]), float(-bearing[i_c])
    return ZoneGeometry(
        A=pts[i_a].copy(),
        B=pts[i_b].copy(),
        C=pts[i_c].copy(),
        d=float(dist[i_b]),
        theta=signed_theta(position, pts[i_b], target),
        alpha1=alpha1,
        alpha2=alpha2,
        # Section 4, rule 1: α1 > α2 → right; a tie goes left.
        turn="right" if alpha1 > alpha2 else "left",
    )


def obstacle_zone(
    points_in_base: np.ndarray,
    position: np.ndarray,
    heading: float,
    target: np.ndarray,
    options: ZoneOptions | None = None,
) -> Zone:
    """Obstacles, corridor selection, zone and Fig. 4 geometry from base-frame keypoints.

    ``points_in_base`` (N, 3); ``position`` R and ``target`` T (3,) in the base frame;
    ``heading`` the direction of travel, i.e. the optical axis (rad, counter-clockwise from +x;
    not the yaw ψ). Non-finite points are an error, not dropped.
    """
    options = options or ZoneOptions()
    pts = np.asarray(points_in_base, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise AvoidanceError(f"points_in_base must have shape (N, 3), got {pts.shape}")
    if not np.isfinite(pts).all():
        raise AvoidanceError("points_in_base contains NaN or inf; drop them upstream")
    position = _check_vec("position", position, ((3,),))
    target = _check_vec("target", target, ((3,),))
    if not math.isfinite(heading):
        raise AvoidanceError(f"heading must be finite, got {heading}")
    u, left, length = _corridor_frame(position, target)

    # 1. Only what is ahead (the forward camera's half-space), within the look-ahead range and
    #    within the flight altitude's slab.
    rel = pts[:, :2] - position[:2]
    # "Ahead" is ahead of the vehicle on its way to the target, or ahead of its nose: while it
    # turns round an obstacle its nose points away from it, and a filter on the nose alone
    # would forget the obstacle just as the vehicle turns back towards the target past it.
    ahead = (rel @ np.array([math.cos(heading), math.sin(heading)]) > 0.0) | (rel @ u > 0.0)
    near = np.hypot(rel[:, 0], rel[:, 1]) <= options.look_ahead_m
    keep = ahead & near
    if options.vertical_margin_m is not None:
        keep &= np.abs(pts[:, 2] - position[2]) <= options.vertical_margin_m
    pts = pts[keep]

    # 2. Outliers, then clusters.
    pts = pts[remove_outliers(pts, options)]
    labels = cluster_points(pts, options)
    # 3. Each obstacle's vertical region: horizontal hull and height range.
    obstacles = []
    count = int(labels.max(initial=-1)) + 1
    if count:
        # each cluster's points in their input order: one stable sort instead of a mask each
        by_label = np.argsort(labels, kind="stable")
        bounds = np.searchsorted(labels[by_label], np.arange(count + 1))
        for lab in range(count):
            p = pts[by_label[bounds[lab] : bounds[lab + 1]]]
            hull, z = convex_hull_xy(p[:, :2]), p[:, 2]
            obstacles.append(PointCluster(p, hull, float(z.min()), float(z.max())))

    # 4. Corridor R→T as a rectangle in the horizontal plane, inflated by the margin.
    w = options.corridor_half_width_m + options.corridor_margin_m
    s_hi = length + options.corridor_margin_m
    r = position[:2]
    rect = np.array([r + w * left, r - w * left, r + s_hi * u - w * left, r + s_hi * u + w * left])
    in_corridor = tuple(i for i, ob in enumerate(obstacles) if _polygons_overlap(ob.hull_xy, rect))
    if not in_corridor:
        return Zone(tuple(obstacles), (), (), None)

    # 5. Zone: the nearest obstacle, grown by every obstacle it cannot be passed next to.
    def extent(i: int) -> tuple[float, float, float]:
        q = obstacles[i].points_in_base[:, :2] - r
        b = np.arctan2(q @ left, q @ u)
        return float(b.min()), float(b.max()), float(np.hypot(q[:, 0], q[:, 1]).min())

    ext = {i: extent(i) for i in in_corridor}
    order = sorted(in_corridor, key=lambda i: ext[i][2])
    zone = [order[0]]
    lo, hi, _ = ext[order[0]]
    grown = True
    while grown:
        grown = False
        for i in order:
            if i in zone:
                continue
            blo, bhi, bd = ext[i]
            gap = math.atan2(options.min_gap_m, max(bd, 1e-6))  # the gap as an angle at range bd
            if blo <= hi + gap and bhi >= lo - gap:
                zone.append(i)
                lo, hi = min(lo, blo), max(hi, bhi)
                grown = True
    zone_pts = np.concatenate([obstacles[i].points_in_base for i in zone])
    return Zone(
        tuple(obstacles),
        in_corridor,
        tuple(sorted(zone)),
        zone_geometry(zone_pts, position, target),
    )
