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

import contextlib
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from quadavoid.datasets.real_world import check_real_inputs, real_world
from quadavoid.datasets.sequence_world import MissionOptions
from quadavoid.datasets.world import World, load_world
from quadavoid.errors import OptionsError
from quadavoid.fileio import atomic_path, staged_dir
from quadavoid.palette import check_figure_format
from quadavoid.sim.campaign import out_for_resume, run_campaign, run_campaign_folder
from quadavoid.sim.controllers import CAMPAIGN_CONTROLLERS, check_controller_name
from quadavoid.sim.executors import ExecutorOptions
from quadavoid.sim.journal import read_params, resumable, staging_dir
from quadavoid.sim.loop import LoopFlight, LoopOptions, fly_world
from quadavoid.sim.loop_output import write_loop_flight
from quadavoid.sim.vision import RenderVisionOptions, check_vision_mode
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
    # Real scenes flown through the sequence model (datasets.sequence_world) instead of one
    # pair: the start camera (a registered frame), and the goal as camera J's position (else
    # goal, else goal_distance_m ahead). A reconstruct output folder (with sparse/) is always
    # flown this way.
    start_frame: int | None = None
    goal_frame: int | None = None
    # Render vision's correspondences: "klt" (tracked keypoints) or "sift" (matched descriptors)
    correspondences: str = "klt"
    camera: Path | None = None  # real scenes: a camera file replacing (or supplying) the scene's
    video: Any = None  # a video scene: datasets.VideoFrames (start, end, every); None: all
    figure_format: str = "png"  # of the plot: png, svg or pdf (trajectory.<format>)

    def __post_init__(self) -> None:
        for name in ("start_frame", "goal_frame"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 0):
                raise OptionsError(name, f"must be a frame index ≥ 0, got {v!r}")
        if self.goal_frame is not None and self.goal is not None:
            raise OptionsError("goal_frame", "and goal name two goals: give one")
        if not str(self.scene):
            raise OptionsError("scene", "must name a scene, got an empty string")
        if self.vision is not None:
            check_vision_mode(self.vision)
        check_controller_name(self.controller)
        if not isinstance(self.wind, Wind):
            raise OptionsError("wind", f"must be a Wind, got {type(self.wind).__name__}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise OptionsError("seed", f"must be an integer >= 0, got {self.seed!r}")
        for name in ("cruise_speed", "camera_rate_hz", "timeout_s"):
            _positive(name, getattr(self, name))
        check_real_inputs(self.frames, self.baseline_m, self.goal_distance_m, self.goal)
        RenderVisionOptions(correspondences=self.correspondences)  # checks the name
        check_figure_format(self)
        if self.camera is not None and not isinstance(self.camera, Path):
            raise OptionsError("camera", f"must be a Path, got {self.camera!r}")
        if self.video is not None:
            from quadavoid.datasets.video import VideoFrames

            if not isinstance(self.video, VideoFrames):
                raise OptionsError("video", f"must be VideoFrames or None, got {self.video!r}")
        if self.out is None:
            for name in ("plot", "rerun"):
                if getattr(self, name):
                    raise OptionsError(name, "needs an output folder (out)")

    @property
    def real_scene(self) -> bool:
        """Whether ``scene`` is a folder of real frames or a video (else a synthetic scene)."""
        p = Path(self.scene)
        return p.is_dir() or (p.is_file() and p.suffix.lower() != ".toml")

    @property
    def sequence_model(self) -> bool:
        """Whether the real scene is flown through its sequence model (else one pair)."""
        if not self.real_scene:
            return False
        has_model = (Path(self.scene) / "sparse").is_dir()
        return has_model or self.start_frame is not None or self.goal_frame is not None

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
            render=RenderVisionOptions(correspondences=self.correspondences),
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
        if options.sequence_model:
            from quadavoid.datasets.sequence_world import load_real_scene, mission_world

            scene = load_real_scene(options.scene, baseline_m=options.baseline_m, progress=progress)
            return mission_world(
                scene,
                options.start_frame,
                goal_frame=options.goal_frame,
                goal_distance_m=options.goal_distance_m,
                goal=options.goal,
            )
        for name in ("start_frame", "goal_frame"):
            if getattr(options, name) is not None:
                raise OptionsError(name, "applies to a real scene folder only")
        if progress is not None:
            progress("reconstructing", 0, 1)
        world = real_world(
            options.scene,
            options.frames,
            baseline_m=options.baseline_m,
            goal_distance_m=options.goal_distance_m,
            goal=options.goal,
            camera=options.camera,
            video=options.video,
        )
        if progress is not None:
            progress("reconstructing", 1, 1)
        return world
    for name in ("goal", "baseline_m", "camera", "video", "start_frame", "goal_frame"):
        if getattr(options, name) is not None:
            raise OptionsError(
                name, "applies to a real scene folder only (a synthetic scene's is in its file)"
            )
    return load_world(options.scene, textures=options.vision_mode == "render")


@contextlib.contextmanager
def _flight_outputs(options: FlyOptions) -> Iterator[tuple[Path, Path | None] | None]:
    """Where one flight writes: ``(staging folder, rerun temp path)``, published on success.

    The folder ``out`` is built in a staging sibling and published whole; a recording outside
    it is written to a temporary sibling of its own and renamed after the folder. Both are
    claimed before the flight, so an unwritable path fails before any simulation.
    """
    if options.out is None:
        yield None
        return
    out = Path(options.out)
    rerun = None if options.rerun is None else Path(options.rerun)
    inside = rerun is not None and rerun.resolve().is_relative_to(out.resolve())
    with contextlib.ExitStack() as stack:
        rerun_tmp = None
        if rerun is not None and not inside:
            rerun_tmp = stack.enter_context(atomic_path(rerun, force=options.force))
        staging = stack.enter_context(staged_dir(out, force=options.force))
        if inside:
            rerun_tmp = staging / rerun.resolve().relative_to(out.resolve())
        yield staging, rerun_tmp


def fly(options: FlyOptions, progress: Progress | None = None) -> FlyReport:
    """Fly one scene with vision in the loop (take off O → A, then avoid on A → D); write
    flight.json, trajectory.csv (and trajectory.png, the .rrd) when ``options.out`` is set.

    The output folder is published whole when everything is written, or not at all."""
    loop_options = options.loop_options()
    with _flight_outputs(options) as targets:
        world = fly_world_of(options, progress)
        flight = fly_world(
            world,
            loop_options,
            wind=options.wind,
            keep_frames=options.rerun is not None,
            progress=progress,
        )
        written: dict[str, str] = {}
        if targets is not None:
            staging, rerun_tmp = targets
            final = {str(staging): str(options.out)}
            if rerun_tmp is not None:
                final[str(rerun_tmp)] = str(options.rerun)
            written = write_loop_flight(
                flight,
                staging,
                plot=options.plot,
                rerun_path=rerun_tmp,
                force=True,
                published=lambda p: _final_path(p, final),
                figure_format=options.figure_format,
            )
    return FlyReport(flight, written)


def _final_path(path: str, final: dict[str, str]) -> str:
    """A staged file's published path."""
    for staged, target in final.items():
        if path == staged or path.startswith(staged + "/"):
            return target + path[len(staged) :]
    return path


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
    # A Dask cluster instead of local processes: "local:K" (a LocalCluster of K workers) or a
    # scheduler address ("tcp://host:8786"). Results do not depend on it either.
    cluster: str | None = None
    distribution: str | Path = "default"  # a distribution name or .toml file (datasets/)
    controllers: tuple[str, ...] = CAMPAIGN_CONTROLLERS  # flown on every scene, in this order
    resume: bool = False  # continue the interrupted campaign of ``out`` (same parameters)
    force: bool = False  # replace existing outputs
    # A real campaign instead: blocked missions inside this sequence model (a reconstruct
    # output folder or a dataset folder, datasets.sequence_world), ``flights`` of them.
    real: Path | None = None
    flights: int = 30
    mission: MissionOptions = field(default_factory=MissionOptions)  # how missions are drawn

    figure_format: str = "png"  # of the plot: png, svg or pdf (campaign.<format>)
    # Render vision: a frame whose pose is "uncertain" gives no points (RenderVisionOptions).
    drop_uncertain: bool = True

    def __post_init__(self) -> None:
        check_figure_format(self)
        if not isinstance(self.drop_uncertain, bool):
            raise OptionsError(
                "drop_uncertain", f"must be True or False, got {self.drop_uncertain!r}"
            )
        if not self.drop_uncertain and self.vision != "render":
            raise OptionsError("drop_uncertain", "applies to render vision only")
        if isinstance(self.flights, bool) or not isinstance(self.flights, int) or self.flights < 1:
            raise OptionsError("flights", f"must be an integer ≥ 1, got {self.flights!r}")
        if self.real is not None and self.resume:
            raise OptionsError("resume", "applies to synthetic campaigns only (not real)")
        if self.real is not None and self.vision == "render":
            raise OptionsError("vision", "render needs a synthetic scene (a real one has points)")
        for name in ("scenes", "workers"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise OptionsError(name, f"must be an integer ≥ 1, got {v!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise OptionsError("seed", f"must be an integer ≥ 0, got {self.seed!r}")
        check_vision_mode(self.vision)
        if not self.controllers:
            raise OptionsError("controllers", "must name at least one controller")
        for name in self.controllers:
            check_controller_name(name, "controllers")
        if len(set(self.controllers)) != len(self.controllers):
            raise OptionsError("controllers", f"names one twice: {', '.join(self.controllers)}")
        if self.resume and self.out is None:
            raise OptionsError("resume", "needs the campaign's output folder (out)")
        self.executor()  # a bad cluster is an error before anything starts

    def executor(self) -> ExecutorOptions:
        """Where the flights run: the cluster if one is named, else ``workers`` processes."""
        if self.cluster is not None:
            return ExecutorOptions.from_cluster(self.cluster)
        return ExecutorOptions(workers=self.workers)


@dataclass(frozen=True)
class CampaignReport:
    """What ``campaign`` did: every flight's row, the summary, the files written."""

    result: Any  # CampaignResult, or RealCampaignResult for a real campaign
    outputs: dict[str, str]  # kind (flights, params, plot, summary) → path

    def to_dict(self) -> dict[str, Any]:
        """summary.json's numbers plus ``outputs`` (JSON-ready)."""
        return dict(self.result.summary, outputs=dict(self.outputs))


def campaign(options: CampaignOptions, progress: Progress | None = None) -> CampaignReport:
    """Fly ``options.scenes`` random scenes with every controller.

    With ``options.out`` the flights stream into the campaign's staging folder and the folder
    is published whole at the end (:func:`~quadavoid.sim.campaign.run_campaign_folder`); an
    interrupted campaign keeps its staging folder, which ``resume`` continues. Without ``out``
    nothing is written. ``progress(text, done, total)`` after each flight.
    """
    if options.real is not None:
        from quadavoid.datasets.sequence_world import load_real_scene
        from quadavoid.sim.real_campaign import run_real_campaign

        scene = load_real_scene(options.real, progress=progress)
        result = run_real_campaign(
            scene,
            options.flights,
            seed=options.seed,
            vision=options.vision,
            controllers=options.controllers,
            mission_options=options.mission,
            executor=options.executor(),
            out=options.out,
            force=options.force,
            progress=progress,
        )
        return CampaignReport(result, dict(result.outputs))
    common = dict(
        seed=options.seed,
        vision=options.vision,
        controllers=options.controllers,
        distribution=options.distribution,
        executor=options.executor(),
        progress=progress,
        drop_uncertain=options.drop_uncertain,
    )
    if options.out is None:
        result = run_campaign(options.scenes, **common)
        return CampaignReport(result, {})
    result = run_campaign_folder(
        options.out,
        options.scenes,
        resume=options.resume,
        force=options.force,
        figure_format=options.figure_format,
        **common,
    )
    return CampaignReport(result, dict(result.outputs))


# The settings a resumed campaign takes from its campaign.json when not given again; when
# neither given nor stored, CampaignOptions' defaults.
CAMPAIGN_DEFAULTS: dict[str, Any] = {
    f.name: f.default
    for f in fields(CampaignOptions)
    if f.name in ("scenes", "seed", "vision", "distribution", "controllers", "drop_uncertain")
}


def campaign_settings(resume: str | Path | None, **given: Any) -> dict[str, Any]:
    """The settings of :data:`CAMPAIGN_DEFAULTS`' keys: those ``given`` (not None), else those
    the interrupted campaign ``resume`` was started with, else the defaults. A value given
    again that differs from the stored one is refused later, naming the field."""
    unknown = set(given) - set(CAMPAIGN_DEFAULTS)
    if unknown:
        raise TypeError(f"not campaign settings: {sorted(unknown)}")
    base = dict(CAMPAIGN_DEFAULTS)
    if resume is not None and can_resume(resume):
        stored = read_params(staging_dir(out_for_resume(resume)))
        base.update({k: getattr(stored, k) for k in CAMPAIGN_DEFAULTS})
    return {k: base[k] if given.get(k) is None else given[k] for k in CAMPAIGN_DEFAULTS}


def can_resume(folder: str | Path) -> bool:
    """Whether an interrupted campaign of ``folder`` (its output or staging folder) is waiting
    to be resumed: its staging folder holds the campaign's parameters."""
    return resumable(staging_dir(out_for_resume(folder)))


__all__ = [
    "CAMPAIGN_DEFAULTS",
    "CampaignOptions",
    "CampaignReport",
    "FlyOptions",
    "FlyReport",
    "campaign",
    "campaign_settings",
    "can_resume",
    "fly",
    "fly_world_of",
]
