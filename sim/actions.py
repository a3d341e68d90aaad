"""The ``fly`` and ``campaign`` commands as library actions: typed options in, a report out.

Each action validates its options (:class:`~quadavoid.errors.OptionsError` naming the field),
builds what it needs, flies, writes its outputs when the options name an output folder, and
returns a report whose ``to_dict()`` is the command's JSON. It never parses strings, prints or
exits; ``progress(stage, done, total)`` is called on long work.

    >>> from quadavoid.sim.actions import FlyOptions, fly
    >>> options = FlyOptions(scene="demo", vision="points", out=Path("flight"))
    >>> report = fly(options)  # doctest: +SKIP
    >>> report.success, report.to_dict()["min_clearance_m"]  # doctest: +SKIP
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadavoid.datasets.real_world import check_real_inputs, real_world
from quadavoid.datasets.world import World, load_world
from quadavoid.errors import OptionsError
from quadavoid.sim.campaign import (
    CampaignResult,
    check_campaign_outputs,
    run_campaign,
    write_campaign,
)
from quadavoid.sim.controllers import CONTROLLERS, check_controller_name
from quadavoid.sim.loop import LoopFlight, LoopOptions, fly_world
from quadavoid.sim.loop_output import write_loop_flight
from quadavoid.sim.output import check_outputs
from quadavoid.sim.vision import check_vision_mode
from quadavoid.sim.wind import Wind

Progress = Callable[[str, int, int], None]


def _positive(name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise OptionsError(name, f"must be a number, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise OptionsError(name, f"must be finite and > 0, got {value}")


# ---------------------------------------------------------------------------------------------
# fly
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FlyOptions:
    """One flight with vision in the loop, of a synthetic scene or a real one."""

    # A built-in scene name (demo, empty, poles), a .toml scene file, or a folder of real frames
    # that datasets.load_scene reads (then frames (I, J) are reconstructed and flown through).
    scene: str | Path = "demo"
    out: Path | None = None  # folder for flight.json and trajectory.csv; None writes nothing
    vision: str | None = None  # render, points or oracle; None: render (synthetic), points (real)
    controller: str = "fuzzy"  # a name in quadavoid.sim.controllers.CONTROLLERS
    wind: Wind = field(default_factory=Wind)  # Wind(), Wind.constant(v), Wind.gusts(sigma=, seed=)
    seed: int = 0  # vision noise and odometry (the wind carries its own seed)
    cruise_speed: float = 1.5  # m/s along the camera's optical axis
    camera_rate_hz: float = 10.0  # vision frames per second
    timeout_s: float = 90.0  # give up after this much simulated time [s]
    frames: tuple[int, int] = (0, 1)  # real scenes: the pair (I, J) to reconstruct
    baseline_m: float | None = None  # real scenes: metres between the pair (None: ground truth)
    goal_distance_m: float = 20.0  # real scenes: the goal this far ahead along the optical axis
    goal: tuple[float, float, float] | None = None  # real scenes: the goal (x, y, z) instead
    plot: bool = False  # also trajectory.png, our Fig. 10 (needs out)
    rerun: Path | None = None  # also a rerun recording (.rrd) here (needs out)
    force: bool = False  # replace existing outputs

    def __post_init__(self) -> None:
        if not str(self.scene):
            raise OptionsError("scene", "must name a scene, got an empty string")
        if self.vision is not None:
            check_vision_mode(self.vision)
        check_controller_name(self.controller)
        if not isinstance(self.wind, Wind):
            raise OptionsError("wind", f"must be a Wind, got {type(self.wind).__name__}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise OptionsError("seed", f"must be an integer, got {self.seed!r}")
        for name in ("cruise_speed", "camera_rate_hz", "timeout_s"):
            _positive(name, getattr(self, name))
        check_real_inputs(self.frames, self.baseline_m, self.goal_distance_m, self.goal)
        if self.out is None:
            for name in ("plot", "rerun"):
                if getattr(self, name):
                    raise OptionsError(name, "needs an output folder (out)")

    @property
    def real_scene(self) -> bool:
        """Whether ``scene`` is a folder of real frames (else a synthetic scene)."""
        return Path(self.scene).is_dir()

    @property
    def vision_mode(self) -> str:
        """The vision mode flown: the one given, else render (synthetic) or points (real)."""
        if self.vision is not None:
            return self.vision
        return "points" if self.real_scene else "render"

    def loop_options(self) -> LoopOptions:
        return LoopOptions(
            vision=self.vision_mode,
            controller=self.controller,
            camera_rate_hz=self.camera_rate_hz,
            cruise_speed=self.cruise_speed,
            timeout_s=self.timeout_s,
            seed=self.seed,
        )


@dataclass(frozen=True)
class FlyReport:
    """What ``fly`` did: the flight and the files written."""

    flight: LoopFlight
    outputs: dict[str, str]  # kind (flight, trajectory, plot, rerun) → path

    @property
    def success(self) -> bool:
        """The goal was reached without collision."""
        return self.flight.success

    def to_dict(self) -> dict[str, Any]:
        """flight.json's numbers plus ``outputs`` (JSON-ready)."""
        return dict(self.flight.summary(), outputs=dict(self.outputs))


def fly_world_of(options: FlyOptions, progress: Progress | None = None) -> World:
    """The world ``options`` name: a real scene's reconstructed cloud or a synthetic scene."""
    if options.real_scene:
        if options.vision_mode == "render":
            raise OptionsError(
                "vision", "render needs a synthetic scene (a real scene has only its cloud)"
            )
        if progress is not None:
            progress("reconstructing", 0, 1)
        world = real_world(
            options.scene,
            options.frames,
            baseline_m=options.baseline_m,
            goal_distance_m=options.goal_distance_m,
            goal=options.goal,
        )
        if progress is not None:
            progress("reconstructing", 1, 1)
        return world
    for name in ("goal", "baseline_m"):
        if getattr(options, name) is not None:
            raise OptionsError(
                name, "applies to a real scene folder only (a synthetic scene's is in its file)"
            )
    return load_world(options.scene, textures=options.vision_mode == "render")


def fly(options: FlyOptions, progress: Progress | None = None) -> FlyReport:
    """Fly one scene with vision in the loop (take off O → A, then avoid on A → D); write
    flight.json, trajectory.csv (and trajectory.png, the .rrd) when ``options.out`` is set."""
    loop_options = options.loop_options()
    if options.out is not None:  # fail before flying
        check_outputs(
            Path(options.out), plot=options.plot, rerun_path=options.rerun, force=options.force
        )
    world = fly_world_of(options, progress)
    flight = fly_world(
        world,
        loop_options,
        wind=options.wind,
        keep_frames=options.rerun is not None,
        progress=progress,
    )
    written: dict[str, str] = {}
    if options.out is not None:
        written = write_loop_flight(
            flight, options.out, plot=options.plot, rerun_path=options.rerun, force=options.force
        )
    return FlyReport(flight, written)


# ---------------------------------------------------------------------------------------------
# campaign
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CampaignOptions:
    """Random scenes, each flown by every controller on the same scene, wind and noise."""

    out: Path | None = None  # folder for flights.csv, summary.json, campaign.png; None: none
    scenes: int = 20  # number of random scenes
    seed: int = 0  # campaign seed: scene i depends on (seed, i) only
    vision: str = "points"  # points, render or oracle
    workers: int = 1  # local worker processes (results do not depend on it)
    distribution: str | Path = "default"  # a distribution name or .toml file (datasets/)
    controllers: tuple[str, ...] = tuple(CONTROLLERS)  # flown on every scene, in this order
    force: bool = False  # replace existing outputs

    def __post_init__(self) -> None:
        for name in ("scenes", "workers"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise OptionsError(name, f"must be an integer ≥ 1, got {v!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise OptionsError("seed", f"must be an integer, got {self.seed!r}")
        check_vision_mode(self.vision)
        if not self.controllers:
            raise OptionsError("controllers", "must name at least one controller")
        for name in self.controllers:
            check_controller_name(name, "controllers")
        if len(set(self.controllers)) != len(self.controllers):
            raise OptionsError("controllers", f"names one twice: {', '.join(self.controllers)}")


@dataclass(frozen=True)
class CampaignReport:
    """What ``campaign`` did: every flight's row, the summary, the files written."""

    result: CampaignResult
    outputs: dict[str, str]  # kind (flights, plot, summary) → path

    def to_dict(self) -> dict[str, Any]:
        """summary.json's numbers plus ``outputs`` (JSON-ready)."""
        return dict(self.result.summary, outputs=dict(self.outputs))


def campaign(options: CampaignOptions, progress: Progress | None = None) -> CampaignReport:
    """Fly ``options.scenes`` random scenes with every controller; write the results when
    ``options.out`` is set. ``progress("flying", done, total)`` after each flight."""
    if options.out is not None:
        check_campaign_outputs(Path(options.out), force=options.force)
    total = options.scenes * len(options.controllers)
    done = 0

    def on_flight(_row: dict[str, Any]) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress("flying", done, total)

    result = run_campaign(
        options.scenes,
        seed=options.seed,
        vision=options.vision,
        workers=options.workers,
        controllers=options.controllers,
        distribution=options.distribution,
        on_flight=on_flight,
    )
    written: dict[str, str] = {}
    if options.out is not None:
        written = write_campaign(result, options.out, force=options.force)
    return CampaignReport(result, written)


__all__ = [
    "CampaignOptions",
    "CampaignReport",
    "FlyOptions",
    "FlyReport",
    "campaign",
    "fly",
    "fly_world_of",
]
