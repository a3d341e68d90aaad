"""VFH+ (Ulrich & Borenstein, "VFH+: reliable obstacle avoidance for fast mobile robots", ICRA
1998) on obstacle points in the base frame, as pure functions on arrays.

The robot of the paper keeps a certainty grid; here the grid is the set of occupied cells of
side ``cell_m`` that the points fall in (each occupied cell counts once, with certainty 1, at
the mean of its points), so that a face seen with many keypoints does not weigh more than one
seen with few. The stages, each a function below:

1. :func:`polar_density` — the primary polar histogram H^p_k = Σ m_ij · h'_ij over the cells
   within the active window ``window_m``: magnitude m_ij = a − b·d_ij² (the paper's Eq. 2,
   c* = 1), with a − b·window_m² = 1 and a = 2 here, and each cell enlarged by the vehicle
   radius plus a safety distance r_r+s: it fills every sector k whose direction k·α lies within
   γ_ij = arcsin(r_r+s / d_ij) of the cell's direction β_ij (Eq. 3–5);
2. :func:`binary_histogram` — H^b_k = 1 above τ_high, 0 below τ_low, the previous value
   between them (Eq. 6–8: the hysteresis);
3. :func:`masked_histogram` — the directions the vehicle cannot turn into at its turn radius
   r (Eq. 9–12): a cell closer than r + r_r+s to the centre of the right (left) turning circle
   blocks every direction right (left) of its own bearing; H^m_k = 0 only where H^b_k = 0 and
   the direction lies in [φ_r, θ] ∪ [θ, φ_l];
4. :func:`candidate_directions` — the valleys of H^m (runs of free sectors): a wide valley
   (more than ``s_max`` sectors) gives k_r + s_max/2, k_l − s_max/2 and the target's sector if
   it lies between them; a narrow one its middle (section III.D);
5. :func:`select_direction` — the candidate of least cost
   g(c) = μ1·Δ(c, k_t) + μ2·Δ(c, θ/α) + μ3·Δ(c, k_prev) (Eq. 13–14), Δ the sector distance
   round the circle.

Angles are radians counter-clockwise from +x (the earth frame); sector k is centred on k·α,
k = 0 … n − 1, α = 2π / n. Direction of travel θ is the optical axis (``heading``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadavoid.avoidance.errors import AvoidanceError
from quadavoid.frames import wrap_angle


@dataclass(frozen=True)
class VfhOptions:
    """VFH+'s parameters, scaled from the paper's 0.6 m/s robot to this vehicle (1.5 m/s).

    Values (defaults): 72 sectors of α = 5° (the paper's); active window 6 m (4 s at cruise);
    cells of 0.25 m; r_r+s = 0.3 m vehicle radius + 0.5 m safety distance; τ_low = 0.75,
    τ_high = 1.5 (one cell closer than ~4.2 m, m > 1.5, closes its sectors; farther, two cells);
    turn radius r = v / ψ̇_max = 1.5 m/s / 0.5 rad/s = 3 m; s_max = 16 sectors (80°: a valley
    wider than that is "wide"); μ1 = 5, μ2 = 2, μ3 = 2 (the paper's goal-oriented choice
    μ1 > μ2 + μ3); the slab of the flight altitude ± 1 m (what cannot be hit flying level is not
    an obstacle, as the fuzzy zone's ``vertical_margin_m``).
    """

    sectors: int = 72  # n; α = 2π / n
    window_m: float = 6.0  # active window radius: cells farther away are ignored [m]
    cell_m: float = 0.25  # certainty-grid cell side [m]
    robot_radius_m: float = 0.3  # r_r, the vehicle as a sphere [m]
    safety_m: float = 0.5  # d_s, the safety distance added to r_r [m]
    tau_low: float = 0.75  # below: sector free
    tau_high: float = 1.5  # above: sector blocked; between: the previous frame's value
    turn_radius_m: float = 3.0  # r = v / ψ̇_max at cruise [m]
    s_max: int = 16  # a valley of more sectors than this is wide
    mu_goal: float = 5.0  # μ1
    mu_current: float = 2.0  # μ2
    mu_previous: float = 2.0  # μ3
    vertical_margin_m: float = 1.0  # points beyond altitude ± this are ignored [m]
    # The final approach (the loop's, not the paper's): VFH+ steers at cruise and has no rule
    # for stopping at the goal; within this of the goal, with the straight line to it clear
    # of the points by r_r+s, the vehicle flies to the goal as the other controllers do when
    # nothing is in the way. Without it, a wall always in the active window kept the
    # histogram blocked and the vehicle circled the goal at its turn radius until the time
    # limit (every flight of 223 walls scenes). 0: never.
    approach_m: float = 6.0

    def __post_init__(self) -> None:
        from quadavoid.errors import OptionsError

        if not (isinstance(self.sectors, int) and self.sectors >= 8):
            raise OptionsError("vfh.sectors", f"must be a whole number ≥ 8, got {self.sectors}")
        if not (isinstance(self.s_max, int) and 1 <= self.s_max < self.sectors):
            raise OptionsError("vfh.s_max", f"must be in [1, sectors), got {self.s_max}")
        for name in ("window_m", "cell_m", "robot_radius_m", "turn_radius_m", "tau_high"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise OptionsError(f"vfh.{name}", f"must be finite and > 0, got {v}")
        for name in ("safety_m", "tau_low", "mu_goal", "mu_current", "mu_previous", "approach_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise OptionsError(f"vfh.{name}", f"must be finite and ≥ 0, got {v}")
        if self.tau_low > self.tau_high:
            raise OptionsError("vfh.tau_low", f"must be ≤ tau_high, got {self.tau_low}")
        if not (math.isfinite(self.vertical_margin_m) and self.vertical_margin_m > 0):
            raise OptionsError("vfh.vertical_margin_m", "must be finite and > 0")

    @property
    def alpha(self) -> float:
        """Sector width α [rad]."""
        return 2.0 * math.pi / self.sectors

    @property
    def r_rs(self) -> float:
        """r_r+s = r_r + d_s [m]."""
        return self.robot_radius_m + self.safety_m


def occupied_cells(points_xy: np.ndarray, cell_m: float) -> np.ndarray:
    """The occupied cells (M, 2): the mean of the points (N, 2) in each cell of side ``cell_m``."""
    pts = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return np.zeros((0, 2))
    idx = np.floor(pts / cell_m).astype(np.int64)
    _, inverse, counts = np.unique(idx, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    sums = np.zeros((len(counts), 2))
    np.add.at(sums, inverse, pts)
    return sums / counts[:, None]


def polar_density(cells_rel: np.ndarray, options: VfhOptions) -> np.ndarray:
    """H^p (n,): the primary polar histogram of cells (M, 2) relative to the vehicle [m]."""
    n, alpha, r_rs = options.sectors, options.alpha, options.r_rs
    rel = np.asarray(cells_rel, dtype=np.float64).reshape(-1, 2)
    d = np.hypot(rel[:, 0], rel[:, 1])
    keep = (d <= options.window_m) & (d > 1e-9)
    rel, d = rel[keep], d[keep]
    h = np.zeros(n)
    if len(d) == 0:
        return h
    b = 1.0 / options.window_m**2  # a − b·w² = 1 with a = 2
    m = 2.0 - b * d**2  # (M,)
    beta = np.arctan2(rel[:, 1], rel[:, 0])
    # Within r_r+s the cell touches the vehicle: it fills the half-plane it lies in.
    gamma = np.arcsin(np.minimum(r_rs / d, 1.0))  # (M,)
    centres = np.arange(n) * alpha  # (n,)
    diff = np.abs(wrap_angle(centres[None, :] - beta[:, None]))  # (M, n)
    h += (m[:, None] * (diff <= gamma[:, None] + 1e-12)).sum(axis=0)
    return h


def binary_histogram(h: np.ndarray, previous: np.ndarray | None, options: VfhOptions) -> np.ndarray:
    """H^b (n,) bool from H^p with the two thresholds; ``previous`` None counts as all free."""
    prev = np.zeros(len(h), dtype=bool) if previous is None else np.asarray(previous, dtype=bool)
    return np.where(h > options.tau_high, True, np.where(h < options.tau_low, False, prev))


def turn_limits(cells_rel: np.ndarray, heading: float, options: VfhOptions) -> tuple[float, float]:
    """φ_r, φ_l: the rightmost and leftmost directions the vehicle can still turn into, as
    counter-clockwise angles from ``heading`` (φ_r ∈ [−π, 0], φ_l ∈ [0, π]; ±π: unlimited)."""
    r, r_rs = options.turn_radius_m, options.r_rs
    rel = np.asarray(cells_rel, dtype=np.float64).reshape(-1, 2)
    d = np.hypot(rel[:, 0], rel[:, 1])
    rel = rel[(d <= options.window_m) & (d > 1e-9)]
    c, s = math.cos(heading), math.sin(heading)
    right_centre = np.array([r * s, -r * c])  # r to the right of the heading (Eq. 9)
    left_centre = np.array([-r * s, r * c])
    rel_bearing = wrap_angle(np.arctan2(rel[:, 1], rel[:, 0]) - heading)  # (M,)
    # A cell blocks every direction beyond its own bearing on the side whose tightest turn
    # would pass within r_r+s of it (Eq. 10–11).
    right = (rel_bearing <= 0) & (np.hypot(*(rel - right_centre).T) < r + r_rs)
    left = (rel_bearing >= 0) & (np.hypot(*(rel - left_centre).T) < r + r_rs)
    phi_r = float(rel_bearing[right].max()) if right.any() else -math.pi
    phi_l = float(rel_bearing[left].min()) if left.any() else math.pi
    return phi_r, phi_l


def masked_histogram(
    binary: np.ndarray, heading: float, phi_r: float, phi_l: float, options: VfhOptions
) -> np.ndarray:
    """H^m (n,) bool: True (blocked) unless H^b is free and the direction lies between the
    turn limits φ_r ≤ · ≤ φ_l (angles from ``heading``, :func:`turn_limits`)."""
    centres = np.arange(options.sectors) * options.alpha
    rel = wrap_angle(centres - heading)  # (n,)
    # φ_r = −π (or φ_l = π): that side is unlimited, round to straight behind (φ_b).
    reachable = (rel >= phi_r - 1e-12) & (rel <= phi_l + 1e-12)
    return np.asarray(binary, dtype=bool) | ~reachable


def sector_of(direction: float, options: VfhOptions) -> int:
    """The sector whose centre is nearest to ``direction`` [rad]."""
    return round((direction % (2 * math.pi)) / options.alpha) % options.sectors


def sector_distance(a: np.ndarray | int, b: int, n: int) -> np.ndarray:
    """Δ(c1, c2) = min(|c1 − c2|, |c1 − c2 − n|, |c1 − c2 + n|) (Eq. 14), in sectors."""
    diff = np.abs(np.asarray(a) - b) % n
    return np.minimum(diff, n - diff)


def valleys(masked: np.ndarray) -> list[tuple[int, int]]:
    """Runs of free sectors as (k_r, k_l): k_r its rightmost (clockwise) sector, k_l its
    leftmost, counted counter-clockwise (k_l may wrap past n − 1); [(0, n − 1)] if all free."""
    free = ~np.asarray(masked, dtype=bool)
    n = len(free)
    if free.all():
        return [(0, n - 1)]
    if not free.any():
        return []
    start = int(np.flatnonzero(~free)[0])  # begin the scan at a blocked sector: no run is cut
    runs: list[tuple[int, int]] = []
    k = start
    while k < start + n:
        if free[k % n]:
            first = k
            while k < start + n and free[k % n]:
                k += 1
            runs.append((first % n, (k - 1) % n))
        else:
            k += 1
    return runs


def candidate_directions(masked: np.ndarray, k_target: int, options: VfhOptions) -> list[int]:
    """Candidate sectors (section III.D): per valley, k_r + s_max/2 and k_l − s_max/2 when it
    is wider than s_max (and k_t if between them), else its middle sector."""
    n, s_max = options.sectors, options.s_max
    out: list[int] = []
    for k_r, k_l in valleys(masked):
        width = (k_l - k_r) % n + 1
        if width == n:  # nothing blocked anywhere: the target's direction
            return [k_target]
        if width > s_max:
            c_r, c_l = (k_r + s_max // 2) % n, (k_l - s_max // 2) % n
            out += [c_r, c_l]
            # k_t lies between c_r and c_l (counter-clockwise) when its offset is within.
            if (k_target - c_r) % n <= (c_l - c_r) % n:
                out.append(k_target)
        else:
            out.append((k_r + (width - 1) // 2) % n)
    return sorted(set(out))


def select_direction(
    candidates: list[int],
    k_target: int,
    k_current: int,
    k_previous: int | None,
    options: VfhOptions,
) -> int | None:
    """The candidate of least g(c) (Eq. 13); ties go to the lower sector. None if none."""
    if not candidates:
        return None
    n = options.sectors
    c = np.asarray(candidates)
    cost = options.mu_goal * sector_distance(c, k_target, n) + options.mu_current * (
        sector_distance(c, k_current, n)
    )
    if k_previous is not None:
        cost = cost + options.mu_previous * sector_distance(c, k_previous, n)
    return int(c[int(np.argmin(cost))])


@dataclass(frozen=True)
class VfhStep:
    """One VFH+ step: the histograms and the direction chosen."""

    polar: np.ndarray  # H^p (n,)
    binary: np.ndarray  # H^b (n,) bool
    masked: np.ndarray  # H^m (n,) bool
    candidates: tuple[int, ...]
    sector: int | None  # chosen sector; None when every direction is blocked
    direction: float  # chosen direction [rad]; the least dense one when all are blocked
    blocked: bool  # any obstacle sector in the binary histogram


def vfh_step(
    points_in_base: np.ndarray,
    position: np.ndarray,
    heading: float,
    target: np.ndarray,
    previous_binary: np.ndarray | None,
    previous_sector: int | None,
    options: VfhOptions,
) -> VfhStep:
    """Stages 1–5 for one frame: points (N, 3), position (3,), heading θ [rad], target (3,)."""
    pts = np.asarray(points_in_base, dtype=np.float64).reshape(-1, 3)
    position = np.asarray(position, dtype=np.float64)
    if not np.isfinite(pts).all():
        raise AvoidanceError("points_in_base contains NaN or inf; drop them upstream")
    pts = pts[np.abs(pts[:, 2] - position[2]) <= options.vertical_margin_m]
    cells = occupied_cells(pts[:, :2], options.cell_m) - position[:2]  # (M, 2) relative
    polar = polar_density(cells, options)
    binary = binary_histogram(polar, previous_binary, options)
    phi_r, phi_l = turn_limits(cells, heading, options)
    masked = masked_histogram(binary, heading, phi_r, phi_l, options)
    to_target = np.asarray(target, dtype=np.float64)[:2] - position[:2]
    goal_dir = math.atan2(to_target[1], to_target[0])
    k_t = sector_of(goal_dir, options)
    cands = candidate_directions(masked, k_t, options)
    k = select_direction(cands, k_t, sector_of(heading, options), previous_sector, options)
    if k is None:
        direction = wrap_angle(float(np.argmin(polar)) * options.alpha)
    elif k == k_t:
        direction = wrap_angle(goal_dir)  # the target's exact bearing, not its sector centre
    else:
        direction = wrap_angle(k * options.alpha)
    return VfhStep(polar, binary, masked, tuple(cands), k, direction, bool(binary.any()))
