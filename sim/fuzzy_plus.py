"""``fuzzy-plus``: the paper's controller (zone, Fig. 4, Table 2) with switchable additions.

The paper's fuzzy output depends only on (d, θ) of the nearest point B and the side on α1 > α2.
Eight additions, each a switch of :class:`FuzzyPlusOptions` so that a campaign can measure what
each one buys (all off is the paper's controller with its side hysteresis, ``fuzzy``):

* ``feasibility`` — a side is taken only if it can be flown: no point of the zone lies within
  the tightest turn's reach on that side (closer than r + clearance to the centre of that side's
  turning circle, r the turn radius — VFH+'s mask test), and the gap between the zone and the
  nearest other obstacle on that side is at least ``min_side_gap_m``. A side that fails is
  swapped for the other when the other passes; when both fail the paper's choice stands.
* ``extent`` — the command clears the zone's extreme point on the chosen side: a left turn
  heads at least to the bearing of A plus arcsin(clearance / |RA|), a right turn at most to the
  bearing of C minus arcsin(clearance / |RC|); Table 2's heading is kept when it turns further.
* ``obstacle_hysteresis`` — a fresh side choice is measured from the vehicle's current heading
  rather than from R→T: the side whose clearing heading (as ``extent``) is the smaller turn
  from where the vehicle already points. Straight at the target this is the paper's α1 > α2
  (the larger angle is the longer way round); turned away after one obstacle it keeps the
  vehicle from swinging across the next one.
* ``top`` — the obstacle's top: only a point at most ``fly_over_m`` under the flight altitude
  can be hit (the vehicle's radius and margin), so a box whose top lies lower is flown over.
  Points down to ``slab_below_m`` under the altitude are kept only where they lie under an
  obstacle that can be hit — within ``top_reach_m`` horizontally of a point that can — so that
  a box whose top is just under the altitude keeps enough points (its faces below) to be seen.
  Low points elsewhere (the ground, kerbs, a car's bonnet beside a wall) are dropped, point by
  point: clustered with the obstacles they would join them into one region reaching along the
  street, whose nearest point B is the ground under the vehicle.
* ``economy`` — Table 2 turns hard (−52° for B 6 m straight ahead, whatever the obstacle's
  width); the command is held to at most ``max_overturn_deg`` beyond the heading that clears
  the zone's edge on the chosen side (as ``extent``), which shortens the detour round a narrow
  obstacle.
* ``path_check`` — the command is flown forward before it is sent: the vehicle cannot stop (it
  cruises at ``cruise_speed_mps`` along its heading) and turns at most at v / r, so the path
  it will fly is an arc from the current heading to the command, then a straight line; it is
  flown until the turn is over and ``path_straight_m`` beyond (room for the next turn: one turn
  radius), and for at least ``path_horizon_s``. That path is checked against every point the
  controller was given near the flight altitude (the zone's obstacles and the others, those
  beside and behind the camera that memory keeps included). When it comes closer than
  ``clearance_m`` to them, the heading nearest the command whose path keeps that clearance (a
  360° fan, every ``path_step_deg``, short of the about-turn that has no short way round) is
  flown instead; when none does, the one whose path stays farthest away.
  This covers what the zone of the nearest obstacle cannot see: a late switch of side that
  needs a turn wider than the space left, the next obstacle on the way out of a turn, a point
  the vehicle has already passed and would turn back into.

* ``brake`` — with ``path_check``: when no heading's path keeps the clearance at cruise, the
  fan is flown again at each of ``brake_speeds_mps`` in turn (slower, so the same yaw rate
  turns tighter: radius v / ψ̇), the velocity following from the vehicle's own with the
  velocity loop's time constant; the first speed with a heading that keeps the clearance is
  commanded with it (:class:`~quadavoid.sim.Steer`), and when none has one, the slowest with its
  farthest path. The next frame that finds a path at cruise speeds up again. A quadcopter can
  slow down; the paper's model cruises, and boxed in at cruise the farthest path can still be
  a gap narrower than the vehicle (the real campaign's mission 11, README).
* ``approach`` — the final approach, as the baselines have it (``VfhOptions.approach_m``):
  within ``approach_m`` of the goal, when the straight line to it keeps ``clearance_m`` from
  the points of the path band and (with ``path_check``) the turn onto it, flown only as far
  as the goal, does too, the vehicle flies to the goal. The zone's 2 m corridor holds an
  obstacle beside the goal, and the turn away from it can carry the vehicle past a goal it
  was about to reach (``Params.reach_tol`` is 0.1 m) and round again.
* ``look`` — fly only where the camera looks. Flying to the goal, the simulator heads
  straight for it while the yaw swings round; after a turn away from an obstacle the camera
  can point 90° or more off the way flown, so the vehicle flies at cruise through space it has
  not seen (or has forgotten). While the goal's bearing is more than ``look_deg`` off the
  optical axis, the vehicle is instead steered to that bearing at ``look_speed_mps``: it turns
  to look first, moving slowly along its optical axis (the simulator's heading mode). Not
  within ``look_min_m`` of the goal, where its bearing is ill-defined.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

import numpy as np

from quadavoid.avoidance import (
    AvoidanceError,
    CompiledEngine,
    Manoeuvre,
    Zone,
    command_from_zone,
    obstacle_zone,
)
from quadavoid.errors import OptionsError
from quadavoid.frames import heading_from_yaw, wrap_angle
from quadavoid.sim.params import SimulationError

SWITCHES = (
    "feasibility",
    "extent",
    "obstacle_hysteresis",
    "top",
    "economy",
    "path_check",
    "brake",
    "approach",
    "look",
)  # all on by default
# path_check flies its candidate headings this many at a time, nearest first.
_PATH_BATCH = 8


@dataclass(frozen=True)
class FuzzyPlusOptions:
    """The additions' switches and their parameters (lengths in metres)."""

    feasibility: bool = True
    extent: bool = True
    obstacle_hysteresis: bool = True
    top: bool = True
    economy: bool = True
    path_check: bool = True
    brake: bool = True
    approach: bool = True
    look: bool = True
    # The paper controller's side hysteresis and corridor (sim.controllers.FuzzyOptions).
    commit_release_s: float = 1.0
    switch_margin_deg: float = 10.0
    corridor_half_width_m: float = 2.0
    min_gap_m: float = 2.0
    # The vehicle's tightest turn at cruise: v / ψ̇_max = 1.5 m/s / 0.5 rad/s.
    turn_radius_m: float = 3.0
    # Distance kept from the zone's points: vehicle radius 0.3 m + 0.5 m margin.
    clearance_m: float = 0.8
    # A side whose gap to the next obstacle is narrower than this is closed: the vehicle's
    # 0.6 m plus 0.4 m on each side.
    min_side_gap_m: float = 1.4
    # Other obstacles count for a side's gap only when nearer than the zone's far edge + this.
    gap_lookahead_m: float = 3.0
    slab_below_m: float = 2.0  # top: points kept down to this under the altitude
    slab_above_m: float = 1.0  # top: and up to this above it
    fly_over_m: float = 0.8  # top: points this far under the altitude cannot be hit (0.3 + 0.5 m)
    # top: a lower point is kept within this horizontally of one that can be hit: the zone's
    # clustering radius (ZoneOptions.cluster_eps_m), points that close are one obstacle. 0.5 m
    # shrank a box whose top lies 0.2 m under the altitude to the faces seen in the band, and
    # the vehicle clipped the rest (default scene 20, seed 0).
    top_reach_m: float = 1.0
    max_overturn_deg: float = 15.0  # economy: the most the command turns past the clearing heading
    # path_check: the speed the vehicle cruises at (sim.params.Gains.cruise_speed), how far
    # ahead its path is flown, the fan of headings tried, the points' height band (± this about
    # the altitude: the vehicle's 0.3 m radius + 0.5 m, as clearance_m) and how many points
    # must be that close (a lone noisy point does not close a heading).
    cruise_speed_mps: float = 1.5
    path_horizon_s: float = 3.0
    path_straight_m: float = 3.0  # the turn radius: room left for the turn after this one
    path_step_deg: float = 5.0
    path_band_m: float = 0.8
    path_min_points: int = 3
    # brake: the slower speeds tried when no heading clears at cruise, fastest first (turn
    # radii 1.5 m and 0.75 m at ψ̇ 0.5 rad/s), and how fast the vehicle's speed follows a new
    # one: 1 / Gains.k_vel.
    brake_speeds_mps: tuple[float, ...] = (0.75, 0.375)
    brake_tau_s: float = 0.4
    # approach: within this of the goal (horizontally), the final approach is tried.
    approach_m: float = 6.0
    # look: the goal's bearing may be this far off the optical axis before the vehicle turns
    # to look (inside the half field of view of the cameras flown: 38–41°), and the speed it
    # turns at (the slowest braking speed).
    look_deg: float = 30.0
    look_speed_mps: float = 0.375
    # look: not within this of the goal (horizontally), where the bearing is ill-defined and
    # the simulator freezes the yaw set-point (Gains.capture_radius).
    look_min_m: float = 1.0

    def __post_init__(self) -> None:
        for name in SWITCHES:
            if not isinstance(getattr(self, name), bool):
                raise OptionsError(f"fuzzy_plus.{name}", "must be true or false")
        for name in (
            "corridor_half_width_m", "turn_radius_m", "slab_below_m", "slab_above_m",
            "cruise_speed_mps", "path_horizon_s", "path_step_deg", "path_band_m",
            "path_straight_m", "brake_tau_s", "approach_m", "look_deg", "look_speed_mps",
            "look_min_m",
        ):  # fmt: skip
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise OptionsError(f"fuzzy_plus.{name}", f"must be finite and > 0, got {v}")
        for name in (
            "commit_release_s", "switch_margin_deg", "min_gap_m", "clearance_m",
            "min_side_gap_m", "gap_lookahead_m", "fly_over_m", "max_overturn_deg", "top_reach_m",
        ):  # fmt: skip
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise OptionsError(f"fuzzy_plus.{name}", f"must be finite and ≥ 0, got {v}")
        k = self.path_min_points
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise OptionsError("fuzzy_plus.path_min_points", f"must be an integer ≥ 1, got {k}")
        speeds = self.brake_speeds_mps
        if not (
            isinstance(speeds, tuple)
            and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in speeds
            )
            and all(0 < v < self.cruise_speed_mps for v in speeds)
            and all(a > b for a, b in itertools.pairwise(speeds))
        ):
            raise OptionsError(
                "fuzzy_plus.brake_speeds_mps",
                f"must be a tuple of speeds in (0, cruise_speed_mps = {self.cruise_speed_mps}), "
                f"fastest first, got {speeds!r}",
            )

    def only(self, *switches: str) -> FuzzyPlusOptions:
        """These options with exactly ``switches`` on (the ablation's rows)."""
        for s in switches:
            if s not in SWITCHES:
                raise OptionsError("fuzzy_plus", f"unknown switch {s!r}; known: {SWITCHES}")
        return replace(self, **{s: s in switches for s in SWITCHES})


def _clearing_heading(p: np.ndarray, position: np.ndarray, clearance: float, side: str) -> float:
    """The heading that passes the point ``p`` on ``side`` at ``clearance`` (tangent line)."""
    rel = p[:2] - position[:2]
    dist = float(np.hypot(*rel))
    bearing = math.atan2(rel[1], rel[0])
    off = math.asin(min(clearance / max(dist, 1e-9), 1.0))
    return wrap_angle(bearing + off if side == "left" else bearing - off)


def _min_distance(a: np.ndarray, b: np.ndarray, cap: int = 150) -> float:
    """Smallest horizontal distance between two point sets (subsampled evenly to ``cap``)."""
    a = a[:: max(1, len(a) // cap), :2]
    b = b[:: max(1, len(b) // cap), :2]
    diff = a[:, None, :] - b[None, :, :]
    return float(np.sqrt((diff**2).sum(axis=2)).min())


def flown_paths(
    position: np.ndarray,
    heading: float,
    commands: np.ndarray,
    speed: float,
    turn_rate: float,
    horizon_s: float,
    dt: float = 0.05,
    velocity0: np.ndarray | None = None,
    tau_s: float = 0.4,
) -> np.ndarray:
    """(C, K, 2) the horizontal paths flown over ``horizon_s`` for each commanded heading of
    ``commands`` (C,): the heading slews from ``heading`` towards the command the short way
    round at ``turn_rate`` [rad/s], the vehicle moving at ``speed`` along it; or, given its
    horizontal ``velocity0`` (2,) now, with a velocity that follows ``speed`` along the heading
    through a first-order lag of time constant ``tau_s`` (the velocity loop's: slowing down,
    and turning, it goes on the way it was going for a while). K = horizon / dt samples, the
    first ``dt`` after now."""
    steps = max(1, math.ceil(horizon_s / dt))
    t = dt * np.arange(1, steps + 1)  # (K,)
    delta = np.asarray(wrap_angle(np.asarray(commands, dtype=np.float64) - heading))
    # Heading at the middle of each step (midpoint rule: exact on the straight part).
    turned = np.minimum(turn_rate * (t - dt / 2)[None, :], np.abs(delta)[:, None])
    h = heading + np.sign(delta)[:, None] * turned  # (C, K)
    along = np.stack([np.cos(h), np.sin(h)], axis=-1)  # (C, K, 2)
    if velocity0 is None:
        step = speed * dt * along
    else:  # v_k = a v_(k-1) + (1 − a) u_k, the lag exact for u held over each step
        a = math.exp(-dt / tau_s)
        u = speed * along
        v = np.empty_like(u)
        prev = np.broadcast_to(np.asarray(velocity0, dtype=np.float64)[:2], u[:, 0].shape)
        for k in range(steps):
            prev = a * prev + (1.0 - a) * u[:, k]
            v[:, k] = prev
        step = dt * v
    return np.asarray(position[:2], dtype=np.float64) + np.cumsum(step, axis=1)


class FuzzyPlusController:
    """Section 4 (zone → side → Table 2 → heading) with the additions switched on in
    :class:`FuzzyPlusOptions` (see the module docstring)."""

    looks = True

    def __init__(self, goal: np.ndarray, options: FuzzyPlusOptions | None = None, engine=None):
        from quadavoid.avoidance import ZoneOptions

        self.goal = np.asarray(goal, dtype=np.float64)
        self.options = o = options or FuzzyPlusOptions()
        self.engine = engine or CompiledEngine()
        self.zone_options = ZoneOptions(
            corridor_half_width_m=o.corridor_half_width_m,
            min_gap_m=o.min_gap_m,
            vertical_margin_m=None if o.top else 1.0,
        )
        self.side: str | None = None
        self.clear_since = -math.inf

    # -- the zone ----------------------------------------------------------------------------

    def _zone(self, points: np.ndarray, position: np.ndarray, heading: float) -> Zone:
        o = self.options
        if not o.top:
            return obstacle_zone(points, position, heading, self.goal, self.zone_options)
        return obstacle_zone(self._hittable(points, position), position, heading, self.goal,
                             self.zone_options)  # fmt: skip

    def _hittable(self, points: np.ndarray, position: np.ndarray) -> np.ndarray:
        """``top``: the points of the slab that belong to obstacles the vehicle can hit: those
        at most ``fly_over_m`` under the altitude, and the lower ones within ``top_reach_m``
        of those horizontally."""
        o = self.options
        dz = points[:, 2] - position[2]
        pts = points[(dz >= -o.slab_below_m) & (dz <= o.slab_above_m)]
        hit = pts[:, 2] >= position[2] - o.fly_over_m
        if hit.all():
            return pts
        if not hit.any():
            return pts[:0]
        from scipy.spatial import cKDTree

        dist, _ = cKDTree(pts[hit, :2]).query(pts[~hit, :2], distance_upper_bound=o.top_reach_m)
        keep = hit.copy()
        keep[~hit] = np.isfinite(dist)
        return pts[keep]

    # -- the side ----------------------------------------------------------------------------

    def _zone_points(self, zone: Zone) -> np.ndarray:
        return np.concatenate([zone.obstacles[i].points_in_base for i in zone.zone])

    def _feasible(self, zone: Zone, position: np.ndarray, heading: float, side: str) -> bool:
        o = self.options
        pts = self._zone_points(zone)
        rel = pts[:, :2] - position[:2]
        c, s = math.cos(heading), math.sin(heading)
        r = o.turn_radius_m
        centre = np.array([-r * s, r * c]) if side == "left" else np.array([r * s, -r * c])
        if (np.hypot(*(rel - centre).T) < r + o.clearance_m).any():
            return False  # the tightest turn to that side passes too close to the zone
        g = zone.geometry
        edge = g.A if side == "left" else g.C
        u = (self.goal[:2] - position[:2]) / max(np.linalg.norm(self.goal[:2] - position[:2]), 1e-9)
        left = np.array([-u[1], u[0]])
        edge_bearing = math.atan2((edge[:2] - position[:2]) @ left, (edge[:2] - position[:2]) @ u)
        far = float(np.hypot(*rel.T).max()) + o.gap_lookahead_m
        for i, ob in enumerate(zone.obstacles):
            if i in zone.zone:
                continue
            q = ob.points_in_base[:, :2] - position[:2]
            if np.hypot(*q.T).min() > far:
                continue
            b = np.arctan2(q @ left, q @ u)
            beyond = b.max() > edge_bearing if side == "left" else b.min() < edge_bearing
            if beyond and _min_distance(pts, ob.points_in_base) < o.min_side_gap_m:
                return False
        return True

    def _side(self, zone: Zone, position: np.ndarray, heading: float, t: float) -> str:
        o = self.options
        g = zone.geometry
        side = g.turn  # section 4, rule 1
        if o.obstacle_hysteresis and self.side is None:
            cost = {
                s: abs(wrap_angle(_clearing_heading(p, position, o.clearance_m, s) - heading))
                for s, p in (("left", g.A), ("right", g.C))
            }
            side = "left" if cost["left"] < cost["right"] else "right"
        if self.side is not None and side != self.side:
            lead = g.alpha1 - g.alpha2 if side == "right" else g.alpha2 - g.alpha1
            if lead < math.radians(o.switch_margin_deg):
                side = self.side  # the committed side, as the paper's controller keeps it
        if o.feasibility:
            other = "left" if side == "right" else "right"
            if not self._feasible(zone, position, heading, side) and self._feasible(
                zone, position, heading, other
            ):
                side = other
        return side

    # -- the path ----------------------------------------------------------------------------

    def _path_points(self, points: np.ndarray, position: np.ndarray):
        """What ``path_check`` checks paths against: (a KD-tree of the points within
        ``path_band_m`` of the altitude, horizontally; the clearance a path must keep from
        them — ``clearance_m``, or no nearer than the vehicle is now where it is nearer
        already), or None when there are fewer than ``path_min_points`` of them."""
        from scipy.spatial import cKDTree

        o = self.options
        near = points[np.abs(points[:, 2] - position[2]) <= o.path_band_m, :2]
        if len(near) < o.path_min_points:
            return None
        tree = cKDTree(near)
        now = float(np.atleast_1d(tree.query(position[:2], k=o.path_min_points)[0])[-1])
        return tree, min(o.clearance_m, now - 0.02)

    def _path_clearance(
        self, tree, position: np.ndarray, heading: float, commands: np.ndarray,
        brake: tuple[float, np.ndarray] | None = None, until_s: float | None = None,
    ) -> np.ndarray:  # fmt: skip
        """(C,) the closest the path flown for each command comes to the points (the
        ``path_min_points``-th nearest, so a lone noisy point does not count); at cruise, or
        with ``brake`` = (speed, the vehicle's horizontal velocity now), slowing to that speed
        from that velocity; each flown over its own horizon, or over ``until_s`` when given
        (the final approach: the flight ends at the goal)."""
        o = self.options
        rate, dt = o.cruise_speed_mps / o.turn_radius_m, 0.05
        turn = np.abs(np.asarray(wrap_angle(np.asarray(commands) - heading)))
        tau = o.brake_tau_s
        v, v0 = (o.cruise_speed_mps, None) if brake is None else brake
        if until_s is not None:
            horizon = np.full(len(turn), until_s)
        elif brake is None:
            horizon = np.maximum(o.path_horizon_s, turn / rate + o.path_straight_m / v)  # (C,)
        else:
            # As far ahead as at cruise (path_horizon_s × cruise), and the straight beyond the
            # turn, at the slower speed (plus the way flown while slowing down).
            lag = tau * max(float(np.hypot(*v0)) - v, 0.0) / v
            horizon = lag + np.maximum(
                o.path_horizon_s * o.cruise_speed_mps / v, turn / rate + o.path_straight_m / v
            )
        paths = flown_paths(position, heading, commands, v, rate, float(horizon.max()), dt, v0, tau)
        k = o.path_min_points
        dist, _ = tree.query(paths.reshape(-1, 2), k=k)
        dist = (dist if k == 1 else dist[:, -1]).reshape(paths.shape[:2])
        t = dt * np.arange(1, paths.shape[1] + 1)
        dist[t[None, :] > horizon[:, None] + 1e-9] = np.inf
        return dist.min(axis=1)

    def _checked_heading(
        self, points: np.ndarray, position: np.ndarray, heading: float, desired: float,
        side: str | None, velocity: np.ndarray,
    ) -> tuple[float, float | None] | None:  # fmt: skip
        """``path_check``: None when the path flown for ``desired`` keeps ``clearance_m`` from
        the points (or no nearer than the vehicle is now), else (heading, speed) to fly instead:
        the heading nearest to ``desired`` whose path does, ties to ``side``, at cruise (speed
        None); with ``brake``, when none does at cruise, the same at each slower speed in turn;
        when none does at all, the heading whose path stays farthest away at the slowest."""
        o = self.options
        band = self._path_points(points, position)
        if band is None:
            return None
        tree, need = band
        if self._path_clearance(tree, position, heading, np.array([desired]))[0] >= need:
            return None
        n = round(180.0 / o.path_step_deg)
        k = np.arange(1, n + 1)
        first = 1.0 if side != "right" else -1.0  # ties go to the chosen side (left if none)
        offsets = np.radians(o.path_step_deg) * np.column_stack([first * k, -first * k]).ravel()
        fan = wrap_angle(desired + offsets)
        # A heading about 180° away has no short way round (the vehicle may turn either way).
        turn = np.abs(wrap_angle(fan - heading))
        fan = fan[turn < math.pi - math.radians(o.path_step_deg) / 2]
        # At cruise the desired heading has failed already; slower, it is tried first.
        tries = [(None, fan)]
        if o.brake:
            tries += [((v, velocity), np.r_[desired, fan]) for v in o.brake_speeds_mps]
        for brake, candidates in tries:
            # Nearest first, a few at a time: the first that keeps the clearance is the answer,
            # so the farther ones need not be flown (each command's path is its own: the same
            # answer as checking them all at once).
            clear = np.full(len(candidates), -np.inf)
            for lo in range(0, len(candidates), _PATH_BATCH):
                batch = slice(lo, lo + _PATH_BATCH)
                clear[batch] = self._path_clearance(
                    tree, position, heading, candidates[batch], brake
                )
                ok = np.flatnonzero(clear[batch] >= need)
                if len(ok):
                    return float(candidates[lo + ok[0]]), None if brake is None else brake[0]
        return float(candidates[int(np.argmax(clear))]), None if brake is None else brake[0]

    def _approach(self, points: np.ndarray, position: np.ndarray, heading: float) -> bool:
        """The final approach: the goal is within ``approach_m``, the straight line to it
        keeps ``clearance_m`` from the points in the path band, and (with ``path_check``) so
        does the turn onto it, flown as far as the goal."""
        from quadavoid.sim.controllers import clear_approach

        o = self.options
        if not o.approach or not clear_approach(
            points, position, self.goal, o.approach_m, o.clearance_m, o.path_band_m
        ):
            return False
        band = self._path_points(points, position) if o.path_check else None
        if band is None:
            return True
        tree, need = band
        bearing = math.atan2(self.goal[1] - position[1], self.goal[0] - position[0])
        rate = o.cruise_speed_mps / o.turn_radius_m
        dist = float(np.hypot(*(self.goal[:2] - position[:2])))
        until = abs(wrap_angle(bearing - heading)) / rate + dist / o.cruise_speed_mps
        clear = self._path_clearance(tree, position, heading, np.array([bearing]), until_s=until)
        return bool(clear[0] >= need)

    def decide(self, t: float, state: np.ndarray, points: np.ndarray):
        from quadavoid.sim.controllers import FLY_TO_TARGET, Decision

        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        position = state[0:3]
        heading = heading_from_yaw(state[8])
        if self._approach(pts, position, heading):
            return Decision(FLY_TO_TARGET, None)
        decision = self._decide(t, state, points)
        if not self.options.path_check:
            return self._look(decision, position, heading)
        bearing = math.atan2(self.goal[1] - position[1], self.goal[0] - position[0])
        desired = bearing if decision.heading is None else decision.heading
        side = {"turn_left": "left", "turn_right": "right"}.get(decision.name)
        checked = self._checked_heading(pts, position, heading, desired, side, state[3:5])
        if checked is None:
            return self._look(decision, position, heading)
        flown, speed = checked
        # Named as the section 4 turns are: by the side of R→T the vehicle is sent to.
        name = "turn_left" if wrap_angle(flown - bearing) >= 0 else "turn_right"
        return Decision(name, flown, decision.d, decision.theta, decision.zone, speed=speed)

    def _look(self, decision, position: np.ndarray, heading: float):
        """``look``: a flight to the goal whose bearing is more than ``look_deg`` off the
        optical axis becomes a slow turn to that bearing (named by its side of the axis)."""
        o = self.options
        if not o.look or decision.heading is not None:
            return decision
        if np.hypot(*(self.goal[:2] - position[:2])) <= o.look_min_m:
            return decision
        bearing = math.atan2(self.goal[1] - position[1], self.goal[0] - position[0])
        off = wrap_angle(bearing - heading)
        if abs(off) <= math.radians(o.look_deg):
            return decision
        from quadavoid.sim.controllers import Decision

        name = "turn_left" if off > 0 else "turn_right"
        return Decision(name, bearing, decision.d, decision.theta, decision.zone,
                        speed=o.look_speed_mps)  # fmt: skip

    def _decide(self, t: float, state: np.ndarray, points: np.ndarray):
        from quadavoid.sim.controllers import FLY_TO_TARGET, Decision

        o = self.options
        if self.side is not None and t - self.clear_since >= o.commit_release_s:
            self.side = None
        position = state[0:3]
        heading = heading_from_yaw(state[8])
        try:
            zone = self._zone(
                np.asarray(points, dtype=np.float64).reshape(-1, 3), position, heading
            )
            g = zone.geometry
            if g is None:
                return Decision(FLY_TO_TARGET, None, math.nan, math.nan, zone)
            side = self._side(zone, position, heading, t)
            command = command_from_zone(zone, position, self.goal, self.engine, side)
        except AvoidanceError as exc:
            raise SimulationError(f"avoidance failed at t={t:.2f} s: {exc}") from exc
        cmd = command.heading_cmd
        if o.extent or o.economy:
            bearing = math.atan2(self.goal[1] - position[1], self.goal[0] - position[0])
            edge = g.A if side == "left" else g.C
            clear = _clearing_heading(edge, position, o.clearance_m, side)
            # As turns from R→T, positive towards the chosen side.
            sign = 1.0 if side == "left" else -1.0
            turn_cmd = sign * wrap_angle(cmd - bearing)
            turn_clear = sign * wrap_angle(clear - bearing)
            if o.extent and turn_clear > turn_cmd:
                cmd = clear  # Table 2's turn would not clear the edge
            over = math.radians(o.max_overturn_deg)
            if o.economy and turn_cmd > turn_clear + over:
                cmd = wrap_angle(clear + sign * over)
        self.side = side
        self.clear_since = t
        name = Manoeuvre.TURN_LEFT.value if side == "left" else Manoeuvre.TURN_RIGHT.value
        return Decision(name, cmd, g.d, g.theta, zone)
