"""Scenarios (the paper's O → A → D mission of Fig. 10), the runner, and flight metrics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadavoid.datasets.world import World, builtin_scenes, load_world
from quadavoid.sim.params import Gains, MotorParams, QuadParams, SimOptions, SimulationError
from quadavoid.sim.simulate import ExitStatus, HeadingSource, SimResult, simulate
from quadavoid.sim.wind import Wind


@dataclass(frozen=True)
class Scenario:
    """A mission: take off from ``start`` and fly through ``waypoints`` in order.

    Fig. 10: O (0, 0, 0) → A (0, 0, 3) take-off ("OA"), then A → D (20, 20, 3). A world's
    mission (:func:`mission_scenario`) is this shape with the world's A and D; its obstacles are
    the closed loop's business (:func:`quadavoid.sim.loop.fly_world`), not the scenario's.
    """

    name: str
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)  # O [m]
    waypoints: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 3.0), (20.0, 20.0, 3.0))
    start_yaw: float = 0.0  # ψ at O [rad]; 0 puts the camera on the bearing 45°, toward D
    description: str = ""

    def __post_init__(self) -> None:
        wp = np.asarray(self.waypoints, dtype=float)
        if wp.ndim != 2 or wp.shape[1] != 3 or len(wp) == 0 or not np.all(np.isfinite(wp)):
            raise SimulationError(f"scenario {self.name!r}: waypoints must be finite (W, 3)")
        if np.shape(self.start) != (3,) or not np.all(np.isfinite(self.start)):
            raise SimulationError(f"scenario {self.name!r}: start must be 3 finite numbers")

    @property
    def goal(self) -> np.ndarray:
        return np.asarray(self.waypoints[-1], dtype=float)


def mission_scenario(world: World) -> Scenario:
    """The mission of ``world``: from the ground below A, take off to A, fly to D (Fig. 10)."""
    start = tuple(float(v) for v in world.path.start)
    goal = tuple(float(v) for v in world.path.goal)
    return Scenario(
        world.name,
        start=(start[0], start[1], 0.0),
        waypoints=(start, goal),
        start_yaw=world.path.yaw,
        description=world.description,
    )


def scene_names() -> list[str]:
    """The built-in scenes (``datasets/scenes/``) that :func:`get_scene` can fly: the ones
    without obstacles (a scenario is flown without vision or avoidance)."""
    return [n for n in builtin_scenes() if not load_world(n, textures=False).has_geometry]


def get_scene(name: str) -> Scenario:
    """The mission of the built-in obstacle-free scene ``name`` (``empty``: Fig. 10's path).

    An unknown name, or a scene with obstacles, raises with the known ones listed.
    """
    if name in builtin_scenes():
        world = load_world(name, textures=False)
        if not world.has_geometry:
            return mission_scenario(world)
    raise SimulationError(
        f"unknown scene {name!r}; known scenes: {', '.join(scene_names())} (scenes with "
        "obstacles are flown with vision in the loop: quadavoid.sim.loop.fly_world)"
    )


# Stage names of Fig. 10: OA departure, AB flight to the target, BC avoiding, CD to the target.
STAGES = ("OA", "AB", "BC", "CD")


@dataclass(frozen=True)
class FlightResult:
    """One vehicle's flight: the log, the stage of every row, and the summary numbers."""

    scenario: Scenario
    sim: SimResult
    stage: np.ndarray  # (N,) stage name per log row
    status: ExitStatus
    dt: float

    @property
    def t(self) -> np.ndarray:
        return self.sim.t

    @property
    def positions(self) -> np.ndarray:
        return self.sim.state[:, 0:3]

    @property
    def time_s(self) -> float:
        return float(self.sim.end_time[0])

    @property
    def path_length_m(self) -> float:
        p = self.positions
        p = p[np.all(np.isfinite(p), axis=1)]
        return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))

    @property
    def final_error_m(self) -> float:
        return float(np.linalg.norm(self.sim.final_state[0:3] - self.scenario.goal))

    def stage_times(self) -> dict[str, list[float]]:
        """``{stage: [t_start, t_end]}`` for each stage flown, in flight order."""
        out: dict[str, list[float]] = {}
        for name in STAGES:
            idx = np.flatnonzero(self.stage == name)
            if idx.size:
                end = min(idx[-1] + 1, len(self.t) - 1)
                out[name] = [float(self.t[idx[0]]), float(self.t[end])]
        return out

    def summary(self) -> dict:
        """The numbers of ``flight.json``."""
        s = self.sim.final_state
        return {
            "scene": self.scenario.name,
            "status": self.status.name.lower(),
            "success": self.status is ExitStatus.REACHED,
            "time_s": self.time_s,
            "path_length_m": self.path_length_m,
            "final_error_m": self.final_error_m,
            "final_position_m": [float(v) for v in s[0:3]],
            "final_speed_m_s": float(np.linalg.norm(s[3:6])),
            "max_tilt_deg": float(np.degrees(np.nanmax(np.abs(self.sim.state[:, 6:8])))),
            "goal_m": [float(v) for v in self.scenario.goal],
            "stages": self.stage_times(),
            "dt_s": self.dt,
            "steps": self.sim.steps,
        }


def fly_scenario(
    scenario: Scenario | str = "empty",
    *,
    quad: QuadParams | None = None,
    motor: MotorParams | None = None,
    gains: Gains | None = None,
    options: SimOptions | None = None,
    wind: Wind | None = None,
    heading_source: HeadingSource | None = None,
) -> FlightResult:
    """Fly ``scenario`` (a :class:`Scenario` or a scene name): one vehicle, from rest on the ground.

    ``heading_source(t, state) -> heading | None`` is how the avoidance controller steers: a
    heading (rad, the camera's optical axis in the earth frame) makes the vehicle cruise along
    it ("BC"); None hands back to the waypoint logic ("AB" before any avoidance, "CD" after).
    """
    if isinstance(scenario, str):
        scenario = get_scene(scenario)
    quad = quad or QuadParams()
    options = options or SimOptions()
    x0 = np.zeros(16)
    x0[0:3] = scenario.start
    x0[8] = scenario.start_yaw
    result = simulate(
        x0,
        waypoints=np.asarray(scenario.waypoints, dtype=float),
        quad=quad,
        motor=motor,
        gains=gains,
        options=options,
        wind=wind,
        heading_source=heading_source,
    )
    wp = np.nan_to_num(result.aux[:, 12], nan=0.0)
    stage = np.where(wp < 1, "OA", "AB").astype("<U2")
    # Fig. 10's stages follow each other: BC runs from the first to the last row flown under
    # an avoidance heading (brief returns to the target in between are part of avoiding), CD
    # from there to the end.
    avoid_rows = np.flatnonzero((wp >= 1) & result.avoiding)
    if avoid_rows.size:
        rows = np.arange(len(stage))
        stage[(wp >= 1) & (rows >= avoid_rows[0]) & (rows <= avoid_rows[-1])] = "BC"
        stage[(wp >= 1) & (rows > avoid_rows[-1])] = "CD"
    return FlightResult(
        scenario=scenario,
        sim=result,
        stage=stage,
        status=result.exit_status(),
        dt=options.dt,
    )


def step_metrics(t: np.ndarray, y: np.ndarray, y0: float, y1: float, band: float = 0.02) -> dict:
    """Rise time (10 → 90 %), settling time (last exit from ±band of the step), overshoot (%).

    ``t`` starts at the step; ``y`` is the response; the step goes from ``y0`` to ``y1``.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    span = y1 - y0
    if span == 0:
        raise SimulationError("step_metrics needs y1 != y0")
    frac = (y - y0) / span
    i10 = int(np.argmax(frac >= 0.1))
    i90 = int(np.argmax(frac >= 0.9))
    rise = float(t[i90] - t[i10]) if frac.max() >= 0.9 else float("nan")
    outside = np.flatnonzero(np.abs(frac - 1.0) > band)
    if outside.size == 0:
        settle = 0.0
    elif outside[-1] == len(t) - 1:
        settle = float("nan")  # never settled within the record
    else:
        settle = float(t[outside[-1] + 1] - t[0])
    overshoot = float(max(0.0, frac.max() - 1.0) * 100.0)
    return {"rise_s": rise, "settling_s": settle, "overshoot_pct": overshoot}
