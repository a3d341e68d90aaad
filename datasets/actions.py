"""The ``dataset`` actions: list, fetch, import, synth, info and verify scenes.

Typed options in, a report out; none of them parses argument strings, prints or exits.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadavoid import checks
from quadavoid.datasets import layout, registry
from quadavoid.datasets.readers import READERS, load_scene
from quadavoid.datasets.render import RenderOptions
from quadavoid.datasets.synth import synthesize
from quadavoid.datasets.video import VideoFrames
from quadavoid.datasets.world import builtin_scenes, load_world
from quadavoid.errors import OptionsError
from quadavoid.fileio import check_writable
from quadavoid.progress import ProgressFn, Stage
from quadavoid.reports import json_ready


def _paths(obj: Any, *names: str, optional: tuple[str, ...] = ()) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, Path) or (value is None and name in optional)):
            raise OptionsError(name, f"must be a Path, got {value!r}")


def _scene_reader(obj: Any) -> None:
    """The common fields of actions that read a scene: format and camera."""
    if obj.format is not None and obj.format not in READERS:
        raise OptionsError(
            "format", f"names an unknown format {obj.format!r}; known formats: {', '.join(READERS)}"
        )
    _paths(obj, "camera", optional=("camera",))


def _video(obj: Any) -> None:
    if obj.video is not None and not isinstance(obj.video, VideoFrames):
        raise OptionsError("video", f"must be VideoFrames or None, got {obj.video!r}")


# ------------------------------------------------------------------------------------------
# list
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DatasetListReport:
    datasets: tuple[dict[str, Any], ...]  # registry entries (name, title, origin, license, …)
    synthetic_scenes: tuple[str, ...]  # names of the built-in synthetic scenes

    def to_dict(self) -> dict[str, Any]:
        return {"datasets": list(self.datasets), "synthetic_scenes": list(self.synthetic_scenes)}


def list_datasets() -> DatasetListReport:
    """The known public datasets and the built-in synthetic scenes."""
    return DatasetListReport(
        tuple(e.to_dict() for e in registry.REGISTRY.values()), tuple(builtin_scenes())
    )


# ------------------------------------------------------------------------------------------
# fetch
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FetchOptions:
    name: str  # registry name (see list_datasets)
    data_dir: Path  # where datasets live; the scene goes to data_dir/name
    mirror: str | None = None  # base URL serving the same archives (same checksums)
    allow_unverified: bool = False  # download archives whose checksum is not recorded
    force: bool = False  # replace an existing data_dir/name

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise OptionsError("name", f"must be a dataset name, got {self.name!r}")
        _paths(self, "data_dir")
        if self.mirror is not None and not isinstance(self.mirror, str):
            raise OptionsError("mirror", f"must be a URL, got {self.mirror!r}")
        checks.boolean(self, "allow_unverified")
        checks.boolean(self, "force")


@dataclass(frozen=True)
class FetchReport:
    name: str
    path: Path  # the scene folder, ready for load_scene
    format: str  # the reader that loads it
    archives: tuple[dict[str, Any], ...]  # {url, sha256, verified} per archive

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "path": str(self.path),
            "format": self.format,
            "archives": list(self.archives),
        }


def fetch(options: FetchOptions, progress: ProgressFn | None = None) -> FetchReport:
    """Download, verify and unpack a registry dataset into ``data_dir/name``.

    Progress stage: "downloading FILE" in bytes. A failure leaves nothing behind.
    """
    entry = registry.get_entry(options.name)
    if options.mirror is not None:
        entry = registry.with_mirror(entry, options.mirror)
    doc = registry.fetch(
        entry,
        options.data_dir,
        allow_unverified=options.allow_unverified,
        force=options.force,
        progress=progress,
    )
    return FetchReport(doc["name"], Path(doc["path"]), doc["format"], tuple(doc["archives"]))


# ------------------------------------------------------------------------------------------
# import
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ImportOptions:
    source: Path  # a dataset folder in any known layout, or a video file (with camera)
    out: Path  # folder to write the normalized scene to
    format: str | None = None  # force a reader (one of READERS) instead of detecting it
    camera: Path | None = None  # camera file replacing (or supplying) the calibration
    force: bool = False  # replace an existing ``out``
    video: VideoFrames | None = None  # a video source: which frames (None: all)

    def __post_init__(self) -> None:
        _paths(self, "source", "out")
        _scene_reader(self)
        checks.boolean(self, "force")
        _video(self)


@dataclass(frozen=True)
class SceneReport:
    """What a scene folder holds (``Scene.summary()``), and where it came from."""

    summary: dict[str, Any]  # root, format, frames, camera, poses, … (JSON-ready)
    source: Path | None = None  # import: the folder read
    source_format: str | None = None  # import: the reader that read it
    description: str | None = None  # synth: the world's description

    @property
    def frames(self) -> int:
        return int(self.summary["frames"])

    def to_dict(self) -> dict[str, Any]:
        return json_ready(self.summary)


def import_scene(options: ImportOptions, progress: ProgressFn | None = None) -> SceneReport:
    """Convert a dataset into the normalized layout at ``out`` (all or nothing).

    Progress stage: "importing frames" (one per frame).
    """
    check_writable(options.out, force=options.force)  # before reading anything
    scene = load_scene(options.source, options.format, options.camera, options.video)
    layout.import_scene(
        scene,
        options.out,
        force=options.force,
        on_frame=Stage(progress, "importing frames", len(scene)),
    )
    return SceneReport(load_scene(options.out).summary(), options.source, scene.format)


# ------------------------------------------------------------------------------------------
# synth
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SynthOptions:
    out: Path  # folder to write the scene to
    scene: str | Path = "demo"  # a built-in scene name or a .toml scene file
    frames: int | None = None  # frames along the path; None: the scene file's
    noise_sigma: float = 1.5  # additive Gaussian pixel noise, grey levels
    blur_sigma: float = 0.0  # Gaussian blur, pixels
    seed: int = 0  # seed of the pixel noise
    force: bool = False  # replace an existing ``out``

    def __post_init__(self) -> None:
        _paths(self, "out")
        if not isinstance(self.scene, str | Path) or not str(self.scene):
            raise OptionsError("scene", f"must be a scene name or file, got {self.scene!r}")
        if self.frames is not None:
            checks.integer(self, "frames", minimum=2)
        RenderOptions(self.noise_sigma, self.blur_sigma)  # checked under their own names
        checks.integer(self, "seed", minimum=0)
        checks.boolean(self, "force")

    @property
    def render_options(self) -> RenderOptions:
        return RenderOptions(noise_sigma=self.noise_sigma, blur_sigma=self.blur_sigma)


def synth(options: SynthOptions, progress: ProgressFn | None = None) -> SceneReport:
    """Render a synthetic world's path into a normalized scene with exact ground truth.

    Progress stage: "rendering WORLD" (one per frame).
    """
    check_writable(options.out, force=options.force)
    world = load_world(options.scene)
    n = world.path.frames if options.frames is None else options.frames
    synthesize(
        world,
        options.out,
        frames=n,
        options=options.render_options,
        seed=options.seed,
        force=options.force,
        on_frame=Stage(progress, f"rendering {world.name}", n),
    )
    return SceneReport(load_scene(options.out).summary(), description=world.description)


# ------------------------------------------------------------------------------------------
# info and verify
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SceneOptions:
    """A scene to read: ``info`` and ``verify``."""

    path: Path  # the scene folder
    format: str | None = None  # force a reader (one of READERS) instead of detecting it
    camera: Path | None = None  # camera YAML replacing (or supplying) the calibration

    def __post_init__(self) -> None:
        _paths(self, "path")
        _scene_reader(self)


def info(options: SceneOptions) -> SceneReport:
    """What a scene holds: frames, camera, poses, timestamps, IMU, points."""
    return SceneReport(load_scene(options.path, options.format, options.camera).summary())


@dataclass(frozen=True)
class VerifyReport:
    path: Path
    format: str
    frames: int
    problems: tuple[str, ...] = field(default=())  # one line per problem found
    checksums_checked: int = 0

    @property
    def ok(self) -> bool:
        return not self.problems

    def to_dict(self) -> dict[str, Any]:
        return {
            "path": str(self.path),
            "format": self.format,
            "frames": self.frames,
            "ok": self.ok,
            "problems": list(self.problems),
            "checksums_checked": self.checksums_checked,
        }


def verify(options: SceneOptions, progress: ProgressFn | None = None) -> VerifyReport:
    """Check every frame decodes at the camera's size, poses are finite, checksums match.

    Problems in the data are listed in the report (all of them), not raised.
    Progress stage: "verifying frames" (one per frame).
    """
    doc = layout.verify_scene(options.path, options.format, options.camera, progress=progress)
    return VerifyReport(
        Path(doc["path"]),
        doc["format"],
        doc["frames"],
        tuple(doc["problems"]),
        doc["checksums_checked"],
    )
