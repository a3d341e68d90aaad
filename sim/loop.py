"""The closed loop of Fig. 9: camera → reconstruction → obstacle zone → fuzzy → yaw → PID → plant.

:func:`fly_world` flies a world's mission (take-off O → A, then A → D) with a vision source
(:mod:`quadavoid.sim.vision`) and a controller (:mod:`quadavoid.sim.controllers`: the paper's
fuzzy one or a baseline) asked once per camera frame.

A frame where vision fails keeps the last estimate for ``hold_s``; past that the controller
sees no points (the obstacle memory is bounded, never stale for long). The flight itself always
runs to its end. Collisions are judged against the world's geometry (:meth:`World.clearance`)
with the vehicle as a sphere of ``radius_m``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quadavoid.calib import Camera
from quadavoid.datasets.world import World
from quadavoid.errors import OptionsError
from quadavoid.progress import Laps
from quadavoid.sim.controllers import (
    Controller,
    ControllerOptions,
    Decision,
    check_controller_name,
    make_controller,
)
from quadavoid.sim.params import Gains, SimOptions, SimulationError
from quadavoid.sim.scenario import FlightResult, fly_scenario, mission_scenario
from quadavoid.sim.simulate import Steer
from quadavoid.sim.vision import (
    RenderVisionOptions,
    VisionFrame,
    VisionSource,
    check_vision_mode,
    in_view,
    make_vision,
)
from quadavoid.sim.wind import Wind

Progress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class LoopOptions:
    """How the loop runs (vision rate, memory, safety radius) and which controller flies."""

    vision: str = "render"  # render, points or oracle (quadavoid.sim.vision.VISION)
    controller: str = "fuzzy"  # a name in quadavoid.sim.controllers.CONTROLLERS
    camera_rate_hz: float = 10.0  # frames per second the vision source is asked for
    hold_s: float = 1.0  # a failed frame reuses the last points for at most this long [s]
    memory_s: float = 1.0  # points from frames this recent are kept together [s]
    out_of_view_memory_s: float = 5.0  # points now outside the field of view are kept this long
    radius_m: float = 0.3  # the vehicle as a sphere: closer than this to an obstacle collides
    cruise_speed: float = 1.5  # m/s along the optical axis
    timeout_s: float = 90.0  # simulated time limit [s]
    pixel_sigma: float = 0.5  # points vision: detection noise [px]
    dropout: float = 0.2  # points vision: fraction of visible keypoints missed per frame
    seed: int = 0  # vision noise and odometry
    controller_options: ControllerOptions = field(default_factory=ControllerOptions)
    # render vision: correspondences (klt or sift), keyframe baseline, range
    render: RenderVisionOptions = field(default_factory=RenderVisionOptions)

    def __post_init__(self) -> None:
        check_vision_mode(self.vision)
        if not isinstance(self.render, RenderVisionOptions):
            raise OptionsError("render", f"must be RenderVisionOptions, got {self.render!r}")
        check_controller_name(self.controller)
        for name in ("camera_rate_hz", "radius_m", "cruise_speed", "timeout_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise OptionsError(name, f"must be finite and > 0, got {v}")
        for name in ("hold_s", "memory_s", "out_of_view_memory_s", "pixel_sigma"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise OptionsError(name, f"must be finite and ≥ 0, got {v}")
        if not (0.0 <= self.dropout < 1.0):
            raise OptionsError("dropout", f"must be in [0, 1), got {self.dropout}")


@dataclass(frozen=True)
class FrameRecord:
    """One camera frame of the loop: what vision gave and what the controller decided."""

    t: float  # [s]
    ok: bool  # vision gave an estimate (True when the controller does not look)
    reason: str  # why not ok
    points: np.ndarray  # (N, 3) the points the decision used (memory included), base frame
    decision: Decision
    frame: VisionFrame | None = None  # the vision frame itself, kept only when asked
    # Wall time of this frame per stage [s]: the vision source's own stages (render vision:
    # render, detect, track, match, undistort, ransac, homography, pose, refine, triangulate,
    # eq6), "memory" (PointMemory.update), the controller's ("zone", "control") or "decide".
    time_s: dict[str, float] = field(default_factory=dict)
    cpu_s: dict[str, float] = field(default_factory=dict)  # process CPU time, same stages [s]

    @property
    def num_points(self) -> int:
        return len(self.points)


@dataclass(frozen=True)
class LoopLog:
    """The loop's record, one :class:`FrameRecord` per camera frame, with column helpers."""

    records: tuple[FrameRecord, ...] = ()

    def __len__(self) -> int:
        return len(self.records)

    def __iter__(self) -> Iterator[FrameRecord]:
        return iter(self.records)

    @property
    def failures(self) -> int:
        return sum(not r.ok for r in self.records)

    @property
    def t(self) -> np.ndarray:
        return np.array([r.t for r in self.records])

    @property
    def decisions(self) -> list[str]:
        return [r.decision.name for r in self.records]

    @property
    def heading_cmd(self) -> np.ndarray:
        """(F,) the commanded optical-axis heading [rad]; NaN where flying to the goal."""
        return np.array([math.nan if r.decision.heading is None else r.decision.heading
                         for r in self.records])  # fmt: skip

    @property
    def speed_cmd(self) -> np.ndarray:
        """(F,) the commanded speed [m/s] where the controller braked; NaN where it cruised."""
        return np.array([math.nan if r.decision.speed is None else r.decision.speed
                         for r in self.records])  # fmt: skip

    @property
    def d(self) -> np.ndarray:
        return np.array([r.decision.d for r in self.records])

    @property
    def frames(self) -> list[VisionFrame]:
        """The vision frames kept (``keep_frames``), for display."""
        return [r.frame for r in self.records if r.frame is not None]


@dataclass(frozen=True)
class LoopFlight:
    """A closed-loop flight: the simulator's result, the loop's log, and the safety metrics."""

    world: World
    options: LoopOptions
    flight: FlightResult
    log: LoopLog
    clearance: np.ndarray  # (N,) distance of the vehicle's centre to the nearest obstacle [m]

    @property
    def min_clearance_m(self) -> float:
        finite = self.clearance[np.isfinite(self.clearance)]
        return float(finite.min()) if finite.size else float("inf")

    @property
    def collision(self) -> bool:
        return self.min_clearance_m < self.options.radius_m

    @property
    def straight_line_m(self) -> float:
        s = self.flight.scenario
        legs = np.diff(np.vstack([s.start, np.asarray(s.waypoints)]), axis=0)
        return float(np.linalg.norm(legs, axis=1).sum())

    @property
    def reached(self) -> bool:
        return self.flight.status.name == "REACHED"

    @property
    def success(self) -> bool:
        return self.reached and not self.collision

    def summary(self) -> dict[str, Any]:
        """``flight.json``."""
        base = self.flight.summary()
        base.update(
            {
                "scene": self.world.name,
                "vision": self.options.vision,
                # how render vision paired pixels (klt or sift); None for the other sources
                "correspondences": self.options.render.correspondences
                if self.options.vision == "render"
                else None,
                "controller": self.options.controller,
                "status": "collided" if self.reached and self.collision else base["status"],
                "success": self.success,
                "collision": self.collision,
                "collision_model": f"sphere of radius {self.options.radius_m} m against "
                + self.world.collision_model,
                # None when the scene has nothing to hit (JSON has no infinity).
                "min_clearance_m": self.min_clearance_m if self.world.has_geometry else None,
                "straight_line_m": self.straight_line_m,
                "path_ratio": base["path_length_m"] / self.straight_line_m,
                "vision_frames": len(self.log),
                "vision_failures": self.log.failures,
                # frames whose decision slowed the vehicle below the cruise speed
                "braked_frames": int(np.isfinite(self.log.speed_cmd).sum()),
                "obstacles": [o.name for o in self.world.obstacles],
            }
        )
        # A world that judges against other geometry than the one vision sees (a real
        # sequence's judge set) says so, with both clearances named.
        metrics = getattr(self.world, "flight_metrics", None)
        if metrics is not None:
            base.update(metrics(self.flight.positions, self.flight.dt))
        return base


class PointMemory:
    """The obstacle points the controller is given: recent frames together, failures bridged.

    Points from frames within ``memory_s`` are kept together (a frame sees only part of an
    obstacle) while vision has succeeded within ``hold_s``; past that, points still in the field
    of view of the frame and of its keyframe are dropped (they must be seen again), while points
    outside either (beside or behind the camera as it turns: they cannot be triangulated again)
    are kept for ``out_of_view_memory_s``.
    """

    def __init__(self, options: LoopOptions, camera: Camera, accumulates: bool):
        self.options = options
        self.camera = camera
        self.accumulates = accumulates
        self.recent: list[tuple[float, np.ndarray]] = []  # (t, points (N, 3)) per frame
        self.last_ok_t = -math.inf

    def update(self, t: float, frame: VisionFrame) -> np.ndarray:
        """Take in ``frame`` and return the points (N, 3) to decide on at time ``t``."""
        o = self.options
        if frame.ok and frame.estimated:  # a frame between estimates only ages the memory
            self.last_ok_t = t
            self.recent.append((t, frame.points_in_base))
        if not self.accumulates:
            self.recent = self.recent[-1:]
        horizon = o.memory_s if t - self.last_ok_t <= o.hold_s else 0.0
        kept = [(ti, p) for ti, p in self.recent if t - ti <= horizon]
        old = [
            (ti, p)
            for ti, p in self.recent
            if horizon < t - ti <= o.out_of_view_memory_s and len(p)
        ]
        if old and frame.T_world_from_cam is not None:
            # One field-of-view test for every older frame's points at once. A point can be
            # seen again only where both views of the triangulation see it: one the keyframe
            # did not see (beside the vehicle before a turn) is kept as out of view.
            pts = np.concatenate([p for _, p in old])
            seen, _ = in_view(pts, frame.T_world_from_cam, self.camera, 0.1)
            if frame.T_world_from_key is not None:
                seen &= in_view(pts, frame.T_world_from_key, self.camera, 0.1)[0]
            splits = np.cumsum([len(p) for _, p in old])[:-1]
            for (ti, p), s in zip(old, np.split(seen, splits), strict=True):
                if not s.all():
                    kept.append((ti, p[~s]))
            kept.sort(key=lambda e: e[0])
        self.recent = kept
        return np.concatenate([p for _, p in kept]) if kept else np.zeros((0, 3))


class _Pilot:
    """The heading source the simulator asks every decision period (see
    :data:`quadavoid.sim.HeadingSource`): a camera frame at the camera's rate, then a decision."""

    def __init__(
        self,
        world: World,
        options: LoopOptions,
        controller: Controller,
        vision: VisionSource,
        keep_frames: bool,
        progress: Progress | None,
    ):
        self.controller = controller
        self.vision = vision
        self.memory = PointMemory(options, world.camera, vision.accumulates)
        self.takeoff_z = float(world.path.start[2]) - 0.3
        self.period = 1.0 / options.camera_rate_hz
        self.timeout_s = options.timeout_s
        self.keep_frames = keep_frames
        self.progress = progress
        self.next_frame = 0.0
        self.command: float | Steer | None = None  # the last decision's, held between frames
        self.records: list[FrameRecord] = []

    def __call__(self, t: float, state: np.ndarray) -> float | Steer | None:
        if not self.records and state[2] < self.takeoff_z:
            return None  # still climbing to A: the mission's OA stage
        if t + 1e-9 < self.next_frame:
            return self.command
        self.next_frame = t + self.period
        times: dict[str, float] = {}
        cpu: dict[str, float] = {}
        if self.controller.looks:
            frame = self.vision.observe(t, state)
            times.update(frame.time_s)
            cpu.update(frame.cpu_s)
            lap = Laps()
            points = self.memory.update(t, frame)
            lap("memory")
            ok, reason = frame.ok, frame.reason
        else:
            frame, points, ok, reason = None, np.zeros((0, 3)), True, ""
            lap = Laps()
        decision = self.controller.decide(t, state, points)
        lap("decide")
        if decision.time_s:  # the controller's own split (zone, control)
            del lap.times["decide"], lap.cpu["decide"]
            lap.times.update(decision.time_s)
            lap.cpu.update(decision.cpu_s)
        times.update(lap.times)
        cpu.update(lap.cpu)
        kept = frame if self.keep_frames else None
        self.records.append(FrameRecord(t, ok, reason, points, decision, kept, times, cpu))
        if decision.heading is None or decision.speed is None:
            self.command = decision.heading
        else:
            self.command = Steer(decision.heading, decision.speed)
        if self.progress is not None:
            self.progress("flying", min(int(t), int(self.timeout_s)), int(self.timeout_s))
        return self.command


def check_mission(world: World, radius_m: float) -> None:
    """Refuse a mission that cannot be flown: start or goal inside the geometry, or no way to
    go (start and goal at the same horizontal place)."""
    start = np.asarray(world.path.start, dtype=float)
    goal = np.asarray(world.path.goal, dtype=float)
    if np.linalg.norm((goal - start)[:2]) < 1e-6:
        raise SimulationError(f"the start {start.tolist()} and goal {goal.tolist()} coincide")
    if world.has_geometry:
        clear = world.clearance(np.array([start, goal]))
        if clear[1] < radius_m:
            raise SimulationError(f"the goal {goal.tolist()} lies inside an obstacle")
        if clear[0] < radius_m:
            raise SimulationError(f"the start {start.tolist()} lies inside an obstacle")


def fly_world(
    world: World,
    options: LoopOptions | None = None,
    *,
    wind: Wind | None = None,
    keep_frames: bool = False,
    progress: Progress | None = None,
) -> LoopFlight:
    """Fly ``world``'s mission (O → A → D) closing the loop through vision and a controller.

    ``keep_frames`` keeps every vision frame (images, pixels) in the log, for display;
    ``progress(stage, done, total)`` is called once per camera frame with simulated seconds.
    """
    options = options or LoopOptions()
    check_mission(world, options.radius_m)
    scenario = mission_scenario(world)
    controller = make_controller(options.controller, world.path.goal, options.controller_options)
    vision = make_vision(
        options.vision, world, options.seed, options.pixel_sigma, options.dropout, options.render
    )
    pilot = _Pilot(world, options, controller, vision, keep_frames, progress)
    flight = fly_scenario(
        scenario,
        gains=Gains(cruise_speed=options.cruise_speed),
        options=SimOptions(timeout=options.timeout_s, decision_period=1.0 / 30.0),
        wind=wind,
        heading_source=pilot,
    )
    positions = flight.positions
    clearance = np.full(len(positions), np.inf)
    finite = np.all(np.isfinite(positions), axis=1)
    if world.has_geometry:
        clearance[finite] = world.clearance(positions[finite])
    return LoopFlight(world, options, flight, LoopLog(tuple(pilot.records)), clearance)
