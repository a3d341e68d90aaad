"""The controllers the closed loop asks once per camera frame, behind one interface.

``decide(t, state, points) -> Decision``: ``t`` the time [s], ``state`` the simulator's state
(16,) (position ``state[0:3]``, yaw ψ ``state[8]``), ``points`` (N, 3) the obstacle points in the
base frame that vision (and the loop's memory) gives. The decision's ``heading`` is the
commanded direction of travel — the camera's optical axis, rad counter-clockwise from +x — or
None to hand back to the simulator's waypoint logic (fly to the goal).

* :class:`FuzzyController` (``fuzzy``) — the paper's section 4: the obstacle zone of Fig. 4,
  computed once per frame, its side (α1 > α2, held by a hysteresis), Table 2's fuzzy heading;
* :class:`StraightController` (``none``) — the baseline that flies straight to the goal and
  does not look;
* :class:`PotentialController` (``potential``) — a reactive baseline on the same points: the goal
  attracts, every point within ``influence_m`` repels with Khatib's (1/ρ − 1/ρ₀)/ρ² law;
* :class:`VfhController` (``vfh``) — VFH+ (Ulrich & Borenstein 1998) on the same points
  (:mod:`quadavoid.avoidance.vfh`);
* :class:`~quadavoid.sim.fuzzy_plus.FuzzyPlusController` (``fuzzy-plus``) — the paper's zone,
  Fig. 4 and Table 2 plus switchable additions (side feasibility, the extent A/C, hysteresis
  between consecutive obstacles, the obstacle's top, economy, the flown-path check, braking
  and the final approach).

They live in ``sim`` rather than ``avoidance`` because they speak the simulator's language
(its state layout, time, the yaw → optical-axis mount); ``avoidance`` stays the paper's pure
geometry and fuzzy logic. A controller is chosen once, by name, from :data:`CONTROLLERS`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from quadavoid.avoidance import (
    AvoidanceError,
    CompiledEngine,
    Manoeuvre,
    Zone,
    ZoneGeometry,
    ZoneOptions,
    command_from_zone,
    obstacle_zone,
)
from quadavoid.avoidance.vfh import VfhOptions, vfh_step
from quadavoid.errors import OptionsError
from quadavoid.frames import heading_from_yaw
from quadavoid.progress import Laps
from quadavoid.sim.fuzzy_plus import FuzzyPlusController, FuzzyPlusOptions
from quadavoid.sim.params import SimulationError

FLY_TO_TARGET = Manoeuvre.FLY_TO_TARGET.value


@dataclass(frozen=True)
class Decision:
    """What a controller decided for one camera frame."""

    name: str  # fly_to_target, turn_left, turn_right (fuzzy) or repel (potential)
    heading: float | None  # commanded optical-axis heading [rad, earth]; None: fly to the goal
    d: float = math.nan  # Fig. 4's d [m], NaN without a zone
    theta: float = math.nan  # Fig. 4's θ [rad], NaN without a zone
    zone: Zone | None = None  # the obstacle zone the decision rests on (fuzzy only)
    time_s: dict[str, float] = field(default_factory=dict)  # wall time per stage, when timed
    cpu_s: dict[str, float] = field(default_factory=dict)  # process CPU time per stage
    # The speed to fly the heading at [m/s], when slower than the cruise; None: cruise.
    speed: float | None = None


class Controller(Protocol):
    """One decision per camera frame (see the module docstring)."""

    # Whether the controller uses vision; the loop does not ask vision for one that does not.
    looks: bool

    def decide(self, t: float, state: np.ndarray, points: np.ndarray) -> Decision: ...


def _check(owner: str, name: str, value: float, *, positive: bool) -> None:
    bound = "> 0" if positive else "≥ 0"
    if not (math.isfinite(value) and (value > 0 if positive else value >= 0)):
        raise OptionsError(f"{owner}.{name}", f"must be finite and {bound}, got {value}")


@dataclass(frozen=True)
class FuzzyOptions:
    """The paper's controller in the loop: the side hysteresis and the zone's corridor."""

    commit_release_s: float = 1.0  # keep the chosen side until clear for this long [s]
    switch_margin_deg: float = 10.0  # change sides only when the other leads by this [deg]
    # The zone (avoidance.ZoneOptions): corridor half-width and the narrowest gap flown
    # through. The vehicle is 0.6 m across and turns with a ~3 m radius at cruise speed (yaw
    # slew 0.5 rad/s at 1.5 m/s), so it keeps 2 m from the line R→T and treats gaps under 2 m as
    # closed, where the avoidance module's defaults (1.5 m / 1 m) are for a slower turn.
    corridor_half_width_m: float = 2.0
    min_gap_m: float = 2.0

    def __post_init__(self) -> None:
        _check("fuzzy", "commit_release_s", self.commit_release_s, positive=False)
        _check("fuzzy", "switch_margin_deg", self.switch_margin_deg, positive=False)
        _check("fuzzy", "corridor_half_width_m", self.corridor_half_width_m, positive=True)
        _check("fuzzy", "min_gap_m", self.min_gap_m, positive=False)

    def zone_options(self) -> ZoneOptions:
        return ZoneOptions(
            corridor_half_width_m=self.corridor_half_width_m, min_gap_m=self.min_gap_m
        )


class FuzzyController:
    """Section 4 once per frame: zone → side → Table 2 → heading of travel.

    The α1 > α2 rule picks a side once per obstacle: noisy points near a tie would otherwise
    flip the turn frame by frame. Once the vehicle turns one way it keeps to that side while
    the other side leads by less than ``switch_margin_deg``, until no turn was commanded for
    ``commit_release_s``; the next obstacle then gets a fresh choice. The forced side is applied
    to the same zone the frame computed (:func:`~quadavoid.avoidance.command_from_zone`).
    """

    looks = True

    def __init__(self, goal: np.ndarray, options: FuzzyOptions | None = None, engine=None):
        self.goal = np.asarray(goal, dtype=np.float64)
        self.options = options or FuzzyOptions()
        self.engine = engine or CompiledEngine()
        self.zone_options = self.options.zone_options()
        if self.zone_options.backend == "open3d":
            # Its import takes seconds: at start-up, not in the first frame of the flight.
            from quadavoid.deps import import_open3d

            import_open3d()
        self.side: str | None = None  # the side committed to, "left" or "right"
        self.clear_since = -math.inf  # the last time a turn was commanded [s]

    def decide(self, t: float, state: np.ndarray, points: np.ndarray) -> Decision:
        if self.side is not None and t - self.clear_since >= self.options.commit_release_s:
            self.side = None  # clear long enough: the next obstacle gets a fresh choice
        position = state[0:3]
        lap = Laps()
        try:
            zone = obstacle_zone(
                points, position, heading_from_yaw(state[8]), self.goal, self.zone_options
            )
            lap("zone")
            command = command_from_zone(
                zone, position, self.goal, self.engine, self._forced_side(zone.geometry)
            )
        except AvoidanceError as exc:
            raise SimulationError(f"avoidance failed at t={t:.2f} s: {exc}") from exc
        lap("control")
        g = zone.geometry
        d, theta = (g.d, g.theta) if g is not None else (math.nan, math.nan)
        if command.manoeuvre is Manoeuvre.FLY_TO_TARGET:
            return Decision(FLY_TO_TARGET, None, d, theta, zone, lap.times, lap.cpu)
        self.side = "right" if command.manoeuvre is Manoeuvre.TURN_RIGHT else "left"
        self.clear_since = t
        return Decision(
            command.manoeuvre.value, command.heading_cmd, d, theta, zone, lap.times, lap.cpu
        )

    def _forced_side(self, g: ZoneGeometry | None) -> str | None:
        """The committed side where the zone's own choice differs but does not clearly lead
        (the first choice may rest on a few points); None lets the α1 > α2 rule decide."""
        if g is None or self.side is None or g.turn == self.side:
            return None
        lead = g.alpha1 - g.alpha2 if g.turn == "right" else g.alpha2 - g.alpha1
        return self.side if lead < math.radians(self.options.switch_margin_deg) else None


class StraightController:
    """The baseline without avoidance: always fly to the goal."""

    looks = False

    def decide(self, t: float, state: np.ndarray, points: np.ndarray) -> Decision:
        return Decision(FLY_TO_TARGET, None)


@dataclass(frozen=True)
class PotentialOptions:
    """The potential-field baseline."""

    influence_m: float = 6.0  # ρ₀, the range of the repulsion [m]
    repulsion: float = 10.0  # gain of the repulsion
    # The final approach, as VfhOptions.approach_m: within this of the goal, with the straight
    # line to it clear of the points by clearance_m (0.3 m vehicle + 0.5 m), fly to the goal
    # (the field's cruise has no stopping rule). 0: never.
    approach_m: float = 6.0
    clearance_m: float = 0.8
    vertical_margin_m: float = 1.0  # approach: points beyond altitude ± this do not block it

    def __post_init__(self) -> None:
        _check("potential", "influence_m", self.influence_m, positive=True)
        _check("potential", "repulsion", self.repulsion, positive=False)
        _check("potential", "approach_m", self.approach_m, positive=False)
        _check("potential", "clearance_m", self.clearance_m, positive=False)
        _check("potential", "vertical_margin_m", self.vertical_margin_m, positive=True)


def clear_approach(
    points: np.ndarray, position: np.ndarray, goal: np.ndarray, reach_m: float,
    clearance_m: float, band_m: float,
) -> bool:  # fmt: skip
    """True when the goal is within ``reach_m`` (horizontally) and no point within ``band_m``
    of the altitude lies closer than ``clearance_m`` to the straight segment to it."""
    p, g = np.asarray(position, dtype=np.float64), np.asarray(goal, dtype=np.float64)
    seg = g[:2] - p[:2]
    length = float(np.hypot(*seg))
    if length > reach_m:
        return False
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.abs(pts[:, 2] - p[2]) <= band_m, :2] - p[:2]
    if len(pts) == 0:
        return True
    along = np.clip(pts @ seg / max(length**2, 1e-12), 0.0, 1.0)
    gap = np.hypot(*(pts - along[:, None] * seg).T)
    return bool(gap.min() >= clearance_m)


def potential_heading(
    points: np.ndarray, position: np.ndarray, target: np.ndarray, influence: float, gain: float
) -> float | None:
    """Heading of the attractive + repulsive force in the horizontal plane, or None if no
    point is within ``influence`` (then the goal alone decides: fly to the target)."""
    if len(points) == 0:
        return None
    rel = position[:2] - points[:, :2]  # (N, 2) away from each point
    rho = np.linalg.norm(rel, axis=1)
    near = (rho < influence) & (rho > 1e-6)
    if not near.any():
        return None
    to_goal = target[:2] - position[:2]
    attract = to_goal / max(np.linalg.norm(to_goal), 1e-9)
    r = rho[near]
    push = gain * (1.0 / r - 1.0 / influence) / r**2  # Khatib 1986, per point
    # Normalised by the point count so that a densely seen obstacle does not push harder.
    repel = (push[:, None] * rel[near] / r[:, None]).sum(axis=0) / max(near.sum(), 1) * 10.0
    # A repulsion straight against the attraction is the field's local minimum in front of a
    # symmetric obstacle; a circulating term perpendicular to the attraction (sign from the
    # side the repulsion already leans to, left on a tie) slides the vehicle round it.
    side = 1.0 if attract[0] * repel[1] - attract[1] * repel[0] >= 0 else -1.0
    swirl = 0.5 * np.linalg.norm(repel) * side * np.array([-attract[1], attract[0]])
    total = attract + repel + swirl
    return math.atan2(total[1], total[0])


class PotentialController:
    """The potential-field baseline: cruise along the sum of attraction and repulsion; fly to
    the goal when no point is within the influence range, or within ``approach_m`` of the
    goal with the line to it clear (:func:`clear_approach`)."""

    looks = True

    def __init__(self, goal: np.ndarray, options: PotentialOptions | None = None):
        self.goal = np.asarray(goal, dtype=np.float64)
        self.options = options or PotentialOptions()

    def decide(self, t: float, state: np.ndarray, points: np.ndarray) -> Decision:
        o = self.options
        p = state[0:3]
        if clear_approach(points, p, self.goal, o.approach_m, o.clearance_m, o.vertical_margin_m):
            return Decision(FLY_TO_TARGET, None)
        heading = potential_heading(points, p, self.goal, o.influence_m, o.repulsion)
        return Decision(FLY_TO_TARGET if heading is None else "repel", heading)


class VfhController:
    """VFH+ once per frame: histograms → candidates → the least-cost direction of travel.

    The binary histogram's previous frame (the τ_low/τ_high hysteresis) and the previously
    chosen sector (the μ3 term) are the controller's state. With nothing blocked in the binary
    histogram, or within ``approach_m`` of the goal with the line to it clear by r_r+s
    (:func:`clear_approach`), it flies to the goal; otherwise it cruises along the chosen
    direction.
    """

    looks = True

    def __init__(self, goal: np.ndarray, options: VfhOptions | None = None):
        self.goal = np.asarray(goal, dtype=np.float64)
        self.options = options or VfhOptions()
        self.binary: np.ndarray | None = None
        self.sector: int | None = None

    def decide(self, t: float, state: np.ndarray, points: np.ndarray) -> Decision:
        try:
            step = vfh_step(
                points, state[0:3], heading_from_yaw(state[8]), self.goal,
                self.binary, self.sector, self.options,
            )  # fmt: skip
        except AvoidanceError as exc:
            raise SimulationError(f"VFH+ failed at t={t:.2f} s: {exc}") from exc
        self.binary, self.sector = step.binary, step.sector
        o = self.options
        if not step.blocked or clear_approach(
            points, state[0:3], self.goal, o.approach_m, o.r_rs, o.vertical_margin_m
        ):
            return Decision(FLY_TO_TARGET, None)
        return Decision("steer", step.direction)


@dataclass(frozen=True)
class ControllerOptions:
    """Every controller's parameters; each factory takes the part it needs."""

    fuzzy: FuzzyOptions = field(default_factory=FuzzyOptions)
    potential: PotentialOptions = field(default_factory=PotentialOptions)
    vfh: VfhOptions = field(default_factory=VfhOptions)
    fuzzy_plus: FuzzyPlusOptions = field(default_factory=FuzzyPlusOptions)


# name → factory(goal (3,), options): the one place a controller name is turned into an object.
CONTROLLERS: dict[str, Callable[[np.ndarray, ControllerOptions], Controller]] = {
    "fuzzy": lambda goal, o: FuzzyController(goal, o.fuzzy),
    "none": lambda goal, o: StraightController(),
    "potential": lambda goal, o: PotentialController(goal, o.potential),
    "vfh": lambda goal, o: VfhController(goal, o.vfh),
    "fuzzy-plus": lambda goal, o: FuzzyPlusController(goal, o.fuzzy_plus),
}


# What a campaign flies unless told otherwise: the paper's controller and the two cheapest
# baselines (``vfh`` and ``fuzzy-plus`` are asked for by name).
CAMPAIGN_CONTROLLERS = ("fuzzy", "none", "potential")


def check_controller_name(name: str, field_name: str = "controller") -> None:
    """Raise :class:`OptionsError` (naming ``field_name``) unless ``name`` is registered."""
    if name not in CONTROLLERS:
        raise OptionsError(
            field_name,
            f"names an unknown controller {name!r}; known: {', '.join(CONTROLLERS)}",
        )


def make_controller(
    name: str, goal: np.ndarray, options: ControllerOptions | None = None
) -> Controller:
    """The controller registered as ``name`` in :data:`CONTROLLERS`, flying to ``goal``."""
    check_controller_name(name)
    return CONTROLLERS[name](np.asarray(goal, dtype=np.float64), options or ControllerOptions())
