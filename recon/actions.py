"""The ``reconstruct`` action: a scene's frame pairs to poses, points and output files.

Typed options in, a report out; it never parses argument strings, prints or exits. The scene is
read with :func:`quadavoid.datasets.load_scene` (any layout it knows, or an image folder with a
camera file).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from quadavoid import checks
from quadavoid.errors import OptionsError, OutputExistsError
from quadavoid.fileio import check_writable, staged_dir
from quadavoid.progress import ProgressFn, Stage
from quadavoid.recon.features import FeatureOptions
from quadavoid.recon.sequence import SequenceReport, frame_pairs, reconstruct_sequence
from quadavoid.recon.twoview import TwoViewOptions
from quadavoid.reports import json_ready

CHECKS = ("pycolmap",)  # reference libraries the results can be cross-checked against
MODES = ("auto", "pairs", "sequence")


@dataclass(frozen=True)
class ReconstructOptions:
    """What to reconstruct, how, and where the outputs go."""

    scene: Path  # a dataset folder in any layout load_scene reads, a folder of images, a video
    camera: Path | None = None  # camera file replacing (or supplying) the scene's calibration
    # Frame pairs (i, j), 0-based with i < j; None: each chosen frame with the next one.
    pairs: tuple[tuple[int, int], ...] | None = None
    all_pairs: bool = False  # with pairs None: every pair of the chosen frames instead
    step: int = 1  # with pairs None: use frames 0, step, 2·step, …
    two_view: TwoViewOptions = field(default_factory=TwoViewOptions)  # method, RANSAC, seed
    # SIFT settings. A first octave of None is chosen by the frames' size in the sequence mode
    # (SequenceOptions.features) and is -1 in the pairs mode, whose figures are measured there.
    features: FeatureOptions = field(default_factory=FeatureOptions)
    baseline_m: float | None = None  # |t| of every pair, metres, where there is no ground truth
    attitude_deg: tuple[float, float, float] | None = None  # body φ, θ, ψ at image 1 (Eq. 6)
    position_m: tuple[float, float, float] | None = None  # body x, y, z at image 1 (Eq. 6)
    check: str | None = None  # "pycolmap": also run pycolmap on the same pairs and compare
    verbose: bool = False  # let pycolmap's own log through (with check)
    # reconstruction.json, per-pair PLY and COLMAP models; the folder is written whole (built
    # beside it, then renamed), so it must be absent or empty unless force replaces it
    out_dir: Path | None = None
    rerun_path: Path | None = None  # a rerun recording (.rrd); may lie inside out_dir
    force: bool = False  # replace existing outputs (out_dir as a whole)
    # "pairs": independent two-view models; "sequence": one model of the whole sequence
    # (recon.sfm: tracks, registration, N-view triangulation, bundle adjustment); "auto": the
    # sequence for 3 frames or more (or with refine_distortion), unless pairs, all_pairs or
    # step choose pairs.
    mode: str = "auto"
    overlap: int = 5  # sequence: match each frame with its next `overlap` frames
    video: Any = None  # a video scene: datasets.VideoFrames (start, end, every); None: all
    # sequence: the bundle adjustments also refine the lens distortion; None: when the camera
    # has none (SequenceOptions.refine_distortion)
    refine_distortion: bool | None = None

    def __post_init__(self) -> None:
        for name in ("scene", "camera", "out_dir", "rerun_path"):
            value = getattr(self, name)
            if not (isinstance(value, Path) or (value is None and name != "scene")):
                raise OptionsError(name, f"must be a Path, got {value!r}")
        if self.pairs is not None:
            _check_pairs(self.pairs)
            if self.all_pairs:
                raise OptionsError("all_pairs", "and pairs exclude each other: give one")
        checks.boolean(self, "all_pairs")
        checks.integer(self, "step", minimum=1)
        if not isinstance(self.two_view, TwoViewOptions):
            raise OptionsError("two_view", f"must be TwoViewOptions, got {self.two_view!r}")
        if not isinstance(self.features, FeatureOptions):
            raise OptionsError("features", f"must be FeatureOptions, got {self.features!r}")
        if self.baseline_m is not None:
            checks.positive(self, "baseline_m")
        if self.attitude_deg is not None:
            checks.vector(self, "attitude_deg", 3)
        if self.position_m is not None:
            checks.vector(self, "position_m", 3)
        if (self.attitude_deg is None) != (self.position_m is None):
            missing = "position_m" if self.position_m is None else "attitude_deg"
            raise OptionsError(missing, "is needed too: attitude_deg and position_m go together")
        if self.check is not None:
            checks.one_of(self, "check", CHECKS)
        checks.boolean(self, "verbose")
        checks.boolean(self, "force")
        checks.one_of(self, "mode", MODES)
        checks.integer(self, "overlap", minimum=1)
        if self.refine_distortion is not None:
            checks.boolean(self, "refine_distortion")
        if self.refine_distortion is True and (
            self.mode == "pairs" or (self.mode == "auto" and self.chooses_pairs)
        ):
            why = "" if self.mode == "pairs" else " (choosing pairs or a step asks for pairs)"
            raise OptionsError("refine_distortion", "applies to the sequence mode only" + why)
        if self.video is not None:
            from quadavoid.datasets.video import VideoFrames

            if not isinstance(self.video, VideoFrames):
                raise OptionsError("video", f"must be VideoFrames or None, got {self.video!r}")
        if self.mode == "sequence" and (self.pairs is not None or self.all_pairs):
            raise OptionsError("pairs", "apply to the pairs mode only (sequence uses every frame)")
        if self.mode == "sequence" and self.step != 1:
            raise OptionsError("step", "applies to the pairs mode only (sequence uses every frame)")

    @property
    def chooses_pairs(self) -> bool:
        """Whether options only the pairs mode has are given (they choose it under "auto")."""
        return self.pairs is not None or self.all_pairs or self.step != 1

    def mode_for(self, frames: int) -> str:
        """The mode a scene of `frames` frames is reconstructed in."""
        if self.mode != "auto":
            return self.mode
        if self.chooses_pairs:
            return "pairs"
        return "sequence" if frames >= 3 or self.refine_distortion is True else "pairs"

    @property
    def pairs_text(self) -> str:
        """The pair selection as the report states it: consecutive, all, or I:J[,I:J…]."""
        if self.pairs is not None:
            return ",".join(f"{i}:{j}" for i, j in self.pairs)
        return "all" if self.all_pairs else "consecutive"


def _check_pairs(pairs: Any) -> None:
    if not isinstance(pairs, tuple) or not pairs:
        raise OptionsError("pairs", f"must be a non-empty tuple of (i, j) pairs, got {pairs!r}")
    seen = set()
    for pair in pairs:
        if (
            not isinstance(pair, tuple)
            or len(pair) != 2
            or not all(isinstance(k, int | np.integer) and not isinstance(k, bool) for k in pair)
        ):
            raise OptionsError("pairs", f"each pair must be two frame indices (i, j), got {pair!r}")
        i, j = pair
        if i < 0 or j < 0:
            raise OptionsError("pairs", f"frame indices must be >= 0, got ({i}, {j})")
        if i >= j:
            raise OptionsError(
                "pairs", f"each pair must have i < j (the earlier frame first), got ({i}, {j})"
            )
        if (i, j) in seen:
            raise OptionsError("pairs", f"pair ({i}, {j}) is given twice")
        seen.add((i, j))


@dataclass(frozen=True)
class ReconstructReport:
    """What ``reconstruct`` computed and wrote; ``to_dict()`` is reconstruction.json's content
    (without the file list when nothing was written)."""

    pairs: tuple[dict[str, Any], ...]  # one JSON-ready summary per pair, in order
    summary: dict[str, Any]  # pairs_ok, pairs_failed, error medians and p90s, times
    scene: dict[str, Any]  # root, format, frames, camera, ground_truth
    options: dict[str, Any]  # the options that shaped the numbers
    files: dict[str, Any] | None = None  # what was written under out_dir
    rerun: str | None = None  # the recording written
    sequence: SequenceReport | None = field(default=None, repr=False, compare=False)  # arrays

    @property
    def pairs_ok(self) -> int:
        return int(self.summary["pairs_ok"])

    @property
    def failure_reasons(self) -> list[str]:
        """The distinct reasons of the failed pairs, sorted."""
        return sorted({p["reason"] for p in self.pairs if p["status"] != "ok"})

    def to_dict(self) -> dict[str, Any]:
        doc: dict[str, Any] = {
            "pairs": list(self.pairs),
            "summary": self.summary,
            "scene": self.scene,
            "options": self.options,
        }
        if self.rerun is not None:
            doc["rerun"] = self.rerun
        if self.files is not None:
            doc["files"] = self.files
        return doc


def reconstruct(
    options: ReconstructOptions, progress: ProgressFn | None = None
) -> ReconstructReport:
    """Reconstruct the chosen pairs of ``options.scene`` and write the requested outputs.

    Progress stage: "reconstructing pairs" (one per pair). A pair that cannot be reconstructed
    is reported failed with its reason; the report says how many succeeded.

    Raises:
        OutputExistsError: an output exists and ``force`` is not set (checked before any work).
        DatasetError: the scene cannot be read.
        ReconstructionError: a pair outside the scene, a step leaving fewer than two frames.
    """
    from quadavoid.datasets import load_scene  # the recon library itself never reads datasets

    out = options.out_dir
    # The output folder is built beside its target and published whole, so it must be free
    # (absent, or an empty folder) unless force replaces it; checked before any work.
    replace_out = out is not None and (options.force or _empty_folder(out))
    if out is not None and out.exists() and not replace_out:
        raise OutputExistsError(f"{out} already exists")
    rerun_in_out = (
        out is not None
        and options.rerun_path is not None
        and options.rerun_path.resolve().is_relative_to(out.resolve())
    )
    if options.rerun_path is not None and not rerun_in_out:
        check_writable(options.rerun_path, force=options.force)
    if options.check == "pycolmap":
        from quadavoid.deps import import_pycolmap

        import_pycolmap(min_log_level=0 if options.verbose else 2)
    scene = load_scene(options.scene, camera=options.camera, video=options.video)
    if options.mode_for(len(scene)) == "sequence":
        return _reconstruct_model(options, scene, progress)
    if options.features.first_octave is None:
        options = replace(options, features=replace(options.features, first_octave=-1))
    pairs = frame_pairs(len(scene), options.pairs, options.step, options.all_pairs)
    poses = scene.poses
    attitude = None if options.attitude_deg is None else np.radians(options.attitude_deg)
    position = None if options.position_m is None else np.asarray(options.position_m, float)
    report = reconstruct_sequence(
        scene.image,
        scene.names,
        scene.camera,
        pairs,
        options=options.two_view,
        feature_options=options.features,
        T_world_from_cam=poses,
        baseline_m=options.baseline_m,
        attitude=attitude,
        position=position,
        check_pycolmap=options.check == "pycolmap",
        on_pair=Stage(progress, "reconstructing pairs", len(pairs)),
    )
    if poses is not None and not scene.metric:
        for rep in report.pairs:
            rep.scale_source = "ground truth (scene units, not metres)"
    doc = report.to_dict()
    tv, fo = options.two_view, options.features
    result = ReconstructReport(
        pairs=tuple(json_ready(doc["pairs"])),
        summary=json_ready(doc["summary"]),
        scene={
            "root": str(scene.root),
            "format": scene.format,
            "frames": len(scene),
            "camera": scene.camera.to_dict(),
            "ground_truth": poses is not None,
        },
        options={
            "max_features": fo.max_features,
            "contrast_threshold": fo.contrast_threshold,
            "first_octave": fo.first_octave,
            "method": tv.method,
            "estimator": tv.estimator,
            "max_error_px": tv.max_error_px,
            "min_confidence": tv.min_confidence,
            "seed": tv.seed,
            "pairs": options.pairs_text,
            "step": options.step,
            "baseline_m": options.baseline_m,
            "attitude_deg": _floats(options.attitude_deg),
            "position_m": _floats(options.position_m),
        },
        sequence=report,
    )
    if out is None:
        rerun = _write_rerun(options.rerun_path, report, scene, options.force)
        return replace(result, rerun=rerun)
    from quadavoid.fileio import staged_dir
    from quadavoid.recon.export import write_outputs

    with staged_dir(out, force=replace_out) as tmp:
        rerun_file = options.rerun_path
        if rerun_in_out:
            rerun_file = tmp / options.rerun_path.resolve().relative_to(out.resolve())
        rerun = _write_rerun(rerun_file, report, scene, options.force)
        if rerun is not None:
            rerun = str(options.rerun_path)
        files = write_outputs(
            tmp,
            report,
            scene.camera,
            scene.image_bgr,
            replace(result, rerun=rerun).to_dict(),
            force=False,
            published_as=out,
        )
    return replace(result, rerun=rerun, files=files)


def _write_rerun(path: Path | None, report: SequenceReport, scene: Any, force: bool) -> str | None:
    if path is None:
        return None
    from quadavoid.recon.export import write_rerun

    write_rerun(path, report.pairs, scene.camera, report.features, scene.image_bgr, force=force)
    return str(path)


def _empty_folder(path: Path) -> bool:
    return path.is_dir() and not path.is_symlink() and not any(path.iterdir())


def _floats(values: tuple[float, ...] | None) -> list[float] | None:
    return None if values is None else [float(v) for v in values]


def _reconstruct_model(options: ReconstructOptions, scene: Any, progress: ProgressFn | None) -> Any:
    """Sequence mode of :func:`reconstruct` (its output checks done, ``scene`` read): one
    model of the whole sequence (:func:`recon.sfm.reconstruct_sequence_model`), its outputs in
    ``out_dir`` (sparse/, points.ply, trajectory.tum, sequence.json). Returns its
    :class:`~quadavoid.recon.sfm.SequenceModelReport`.
    """
    from quadavoid.recon.sfm import SequenceOptions, reconstruct_sequence_model

    attitude = None
    if options.attitude_deg is not None:
        attitude = tuple(float(a) for a in np.radians(options.attitude_deg))

    def run(out_dir: Path | None, rerun_path: Path | None) -> Any:
        seq_options = SequenceOptions(
            overlap=options.overlap,
            features=options.features,
            two_view=options.two_view,
            baseline_m=options.baseline_m,
            attitude_rad=attitude,
            position_m=options.position_m,
            check_pycolmap=options.check == "pycolmap",
            out_dir=out_dir,
            rerun_path=rerun_path,
            force=True,
            seed=options.two_view.seed,
            refine_distortion=options.refine_distortion,
        )
        return reconstruct_sequence_model(scene, options=seq_options, progress=progress)

    out, rerun = options.out_dir, options.rerun_path
    # A recording asked inside the output folder is written with it (one elsewhere was checked
    # free by reconstruct).
    rel = None
    if rerun is not None and out is not None and rerun.resolve().is_relative_to(out.resolve()):
        rel = rerun.resolve().relative_to(out.resolve())
    if out is None:
        return run(None, rerun)
    # The folder is built beside its target and published whole, like the pairs mode's.
    with staged_dir(out, force=options.force) as staging:
        report = run(staging, rerun if rel is None else staging / rel)
        prefix = str(staging)
        report.files = {
            k: str(options.out_dir) + v[len(prefix) :] if v.startswith(prefix) else v
            for k, v in report.files.items()
        }
    return report
