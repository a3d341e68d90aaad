"""The ``calibrate`` action: chessboard images (or the built-in synthetic views) to a camera file.

Typed options in, a report out; it never parses argument strings, prints or exits.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadavoid import checks
from quadavoid.calib.calibrate import (
    CalibrationOptions,
    CalibrationResult,
    calibrate_camera,
    expand_image_paths,
    read_views,
    save_calibration,
)
from quadavoid.calib.camera import Camera
from quadavoid.calib.camera_files import CAMERA_FORMATS
from quadavoid.calib.chessboard import Board
from quadavoid.calib.synthetic import synthetic_views
from quadavoid.errors import InputError, OptionsError
from quadavoid.fileio import check_writable
from quadavoid.progress import ProgressFn, Stage
from quadavoid.reports import json_ready


@dataclass(frozen=True)
class CalibrateOptions:
    """What to calibrate and where the camera model goes."""

    images: tuple[Path, ...] = ()  # image files, folders of images or glob patterns
    demo: bool = False  # calibrate the built-in synthetic views instead (known ground truth)
    board: tuple[int, int] = (9, 6)  # inner corners (cols, rows), OpenCV's patternSize
    square_m: float = 0.025  # side of one square, metres (sets the extrinsics' unit only)
    out: Path = Path("camera.yaml")  # camera model to write, in ``format``
    fix_aspect: bool = False  # force fx = fy
    max_view_error_px: float | None = None  # drop views whose RMS exceeds this, recalibrate
    skip_bad: bool = False  # leave out unreadable images (one warning each) instead of failing
    force: bool = False  # replace an existing ``out``
    format: str = "opencv"  # camera file format: opencv (YAML/XML/JSON by suffix), colmap, ros

    def __post_init__(self) -> None:
        if not isinstance(self.images, tuple) or not all(
            isinstance(p, str | Path) for p in self.images
        ):
            raise OptionsError("images", f"must be a tuple of paths, got {self.images!r}")
        for name in ("demo", "fix_aspect", "skip_bad", "force"):
            checks.boolean(self, name)
        if self.demo and self.images:
            raise OptionsError("images", "and demo exclude each other: give one, not both")
        if not isinstance(self.board, tuple) or len(self.board) != 2:
            raise OptionsError("board", f"must be (cols, rows) inner corners, got {self.board!r}")
        try:
            Board(self.board[0], self.board[1], self.square_m)
        except OptionsError as exc:  # Board's field names are cols, rows, square
            if exc.field == "square":
                raise OptionsError("square_m", str(exc)[len("square ") :]) from None
            raise OptionsError("board", str(exc)) from None
        if self.format not in CAMERA_FORMATS:
            raise OptionsError(
                "format", f"must be one of {', '.join(CAMERA_FORMATS)}, got {self.format!r}"
            )
        if not isinstance(self.out, Path):
            raise OptionsError("out", f"must be a Path, got {self.out!r}")
        # the threshold's own checks, under this class's field name
        CalibrationOptions(self.target, max_view_error_px=self.max_view_error_px)

    @property
    def target(self) -> Board:
        """The chessboard as :class:`Board`."""
        return Board(self.board[0], self.board[1], self.square_m)


@dataclass(frozen=True)
class CalibrateReport:
    """What ``calibrate`` found and wrote."""

    result: CalibrationResult  # the camera, per-view errors and board poses
    out: Path  # the camera file written
    ground_truth: Camera | None = None  # the camera that rendered the demo views
    warnings: tuple[str, ...] = field(default=())  # one per image skipped with skip_bad

    def to_dict(self) -> dict[str, Any]:
        """The JSON report: the calibration summary, ``out``, ``warnings`` and, for the demo,
        ``ground_truth``."""
        doc = self.result.summary()
        doc["out"] = str(self.out)
        doc["warnings"] = list(self.warnings)
        if self.ground_truth is not None:
            doc["ground_truth"] = {
                "camera_matrix": self.ground_truth.K.tolist(),
                "dist_coeffs": self.ground_truth.dist.tolist(),
            }
        return json_ready(doc)


def calibrate(options: CalibrateOptions, progress: ProgressFn | None = None) -> CalibrateReport:
    """Calibrate from the chessboard views and write the camera model to ``options.out``.

    Progress stages: "reading images" (one per file), "finding corners" (one per view).

    Raises:
        OutputExistsError: ``out`` exists and ``force`` is not set (checked before any work).
        CalibrationError: no images, an unreadable image (without ``skip_bad``), mixed sizes,
            no board found, fewer than three usable views.
    """
    check_writable(options.out, force=options.force)  # fail before the long work, not after it
    if options.out.is_dir():
        raise InputError(f"{options.out} is a folder; the camera model is a file")
    calib_options = CalibrationOptions(
        board=options.target,
        fix_aspect=options.fix_aspect,
        max_view_error_px=options.max_view_error_px,
    )
    truth = None
    warnings: list[str] = []
    if options.demo:
        synthetic = synthetic_views(calib_options.board)
        views, truth = synthetic.views, synthetic.camera
    else:
        paths = expand_image_paths(options.images)
        views = read_views(
            paths,
            on_view=Stage(progress, "reading images", len(paths)),
            skip_bad=options.skip_bad,
            warnings=warnings,
        )
    result = calibrate_camera(
        views, calib_options, on_view=Stage(progress, "finding corners", len(views))
    )
    save_calibration(options.out, result, force=options.force, format=options.format)
    return CalibrateReport(result, options.out, truth, tuple(warnings))
