"""Camera calibration from chessboard views (Zhang's method through ``cv2.calibrateCamera``).

The paper calibrated with Bouguet's MATLAB toolbox; OpenCV implements the same model (pinhole,
radial k1 k2 k3 and tangential p1 p2) and the same estimator.
"""

from __future__ import annotations

import glob
import os
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from quadavoid import checks
from quadavoid.calib.camera import CalibrationError, Camera
from quadavoid.calib.camera_files import write_camera
from quadavoid.calib.chessboard import Board, find_corners
from quadavoid.calib.images import IMAGE_SUFFIXES, ImageError, images_in, read_image
from quadavoid.errors import OptionsError
from quadavoid.fileio import write_with_atomic

MIN_VIEWS = 3  # Zhang's method needs at least three views of a plane for K with skew fixed


@dataclass(frozen=True)
class CalibrationOptions:
    """How to calibrate. Thresholds are in pixels."""

    board: Board  # the target seen in every view
    fix_aspect: bool = False  # force fx = fy (OpenCV's CALIB_FIX_ASPECT_RATIO)
    max_view_error_px: float | None = None  # drop views whose RMS exceeds this, then recalibrate
    fix_k3: bool = False  # hold k3 at zero (few or near-frontal views make it unstable)

    def __post_init__(self) -> None:
        if not isinstance(self.board, Board):
            raise OptionsError("board", f"must be a Board, got {self.board!r}")
        checks.boolean(self, "fix_aspect")
        checks.boolean(self, "fix_k3")
        if self.max_view_error_px is not None:
            checks.positive(self, "max_view_error_px")

    @property
    def cv_flags(self) -> int:
        flags = 0
        if self.fix_aspect:
            flags |= cv2.CALIB_FIX_ASPECT_RATIO
        if self.fix_k3:
            flags |= cv2.CALIB_FIX_K3
        return flags


@dataclass(frozen=True)
class View:
    """One calibration image: a name for reports and its 8-bit grayscale pixels."""

    name: str
    gray: np.ndarray  # (H, W) uint8


@dataclass(frozen=True)
class ViewReport:
    """What happened to one view."""

    name: str
    corners_found: bool
    used: bool  # in the final calibration
    rms_px: float | None  # RMS reprojection error of its corners under the final model
    note: str = ""  # detector used, or why the view was dropped


@dataclass(frozen=True)
class CalibrationResult:
    camera: Camera
    rms_px: float  # RMS over all corners of the used views (what cv2.calibrateCamera returns)
    views: tuple[ViewReport, ...]
    board: Board
    flags: int
    rvecs: np.ndarray  # (V, 3) board-to-camera Rodrigues vectors of the used views
    tvecs: np.ndarray  # (V, 3) board-to-camera translations, metres
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def views_used(self) -> int:
        return sum(v.used for v in self.views)

    @property
    def views_rejected(self) -> list[str]:
        return [v.name for v in self.views if not v.used]

    def summary(self) -> dict[str, Any]:
        """The JSON report of the ``calibrate`` command."""
        return {
            "rms_px": self.rms_px,
            "camera_matrix": self.camera.K.tolist(),
            "dist_coeffs": self.camera.dist.tolist(),
            "image_size": [self.camera.width, self.camera.height],
            "views_used": self.views_used,
            "views_rejected": self.views_rejected,
            "board": self.board.to_dict(),
            "views": [
                {"name": v.name, "used": v.used, "rms_px": v.rms_px, "note": v.note}
                for v in self.views
            ],
        }


# ------------------------------------------------------------------------------------------
# Inputs
# ------------------------------------------------------------------------------------------


def expand_image_paths(patterns: Iterable[str | os.PathLike[str]]) -> list[Path]:
    """Files named by ``patterns``: files as given, folders' images sorted, globs expanded.

    Raises CalibrationError when nothing matches or a named file does not exist.
    """
    paths: list[Path] = []
    for item in patterns:
        text = os.fspath(item)
        p = Path(text)
        if p.is_dir():
            found = images_in(p)
            if not found:
                raise CalibrationError(f"no images ({', '.join(IMAGE_SUFFIXES)}) in folder {p}")
            paths.extend(found)
        elif glob.has_magic(text):
            found = sorted(Path(q) for q in glob.glob(text) if Path(q).is_file())
            if not found:
                raise CalibrationError(f"no files match {text!r}")
            paths.extend(found)
        elif p.is_file():
            paths.append(p)
        else:
            raise CalibrationError(f"no such file or folder: {p}")
    if not paths:
        raise CalibrationError("no images given")
    unique: dict[Path, Path] = {}  # a file named twice (a folder and a glob) is used once
    for q in paths:
        unique.setdefault(q.resolve(), q)
    return list(unique.values())


def read_views(
    paths: Sequence[Path],
    on_view: Callable[[str], None] | None = None,
    *,
    skip_bad: bool = False,
    warnings: list[str] | None = None,
) -> list[View]:
    """Read images as 8-bit grayscale, checking every one decodes and all share one size.

    A missing, undecodable or truncated image raises CalibrationError naming the file; with
    ``skip_bad`` it is left out instead and one warning naming it is appended to ``warnings``.
    """
    views: list[View] = []
    for path in paths:
        try:
            gray = read_image(path)
        except ImageError as exc:
            if not skip_bad:
                raise CalibrationError(f"cannot use {path}: {exc}") from exc
            if warnings is not None:
                warnings.append(f"skipped {path}: {exc}")
            if on_view:
                on_view(path.name)
            continue
        if views and gray.shape != views[0].gray.shape:
            h0, w0 = views[0].gray.shape
            h, w = gray.shape
            raise CalibrationError(
                f"images differ in size: {views[0].name} is {w0}x{h0} but {path.name} is {w}x{h}"
            )
        views.append(View(path.name, gray))
        if on_view:
            on_view(path.name)
    return views


# ------------------------------------------------------------------------------------------
# Calibration
# ------------------------------------------------------------------------------------------


def calibrate_camera(
    views: Sequence[View],
    options: CalibrationOptions,
    on_view: Callable[[str], None] | None = None,
) -> CalibrationResult:
    """Detect the board in every view, calibrate, and drop views over the error bound.

    Views above ``options.max_view_error_px`` are dropped one at a time, worst first, with a
    recalibration after each drop: one bad view inflates the errors of the good ones, so
    dropping all views over the bound at once would discard views that are fine.

    Raises:
        CalibrationError: no views, mixed sizes, no board in any view, or fewer than
            ``MIN_VIEWS`` usable views.
    """
    if not views:
        raise CalibrationError("no images given")
    shape = views[0].gray.shape
    for v in views:
        if v.gray.shape != shape:
            raise CalibrationError(f"images differ in size: {views[0].name} and {v.name}")
    height, width = shape

    board = options.board
    corners: dict[int, np.ndarray] = {}
    notes: dict[int, str] = {}
    for i, v in enumerate(views):
        found, how = find_corners(v.gray, board)
        notes[i] = how
        if found is not None:
            corners[i] = found
        if on_view:
            on_view(v.name)
    if not corners:
        raise CalibrationError(
            f"no {board.cols}x{board.rows} chessboard found in any of the {len(views)} images "
            "(check the board size: it counts inner corners)"
        )

    active = sorted(corners)
    dropped: dict[int, str] = {}
    while True:
        if len(active) < MIN_VIEWS:
            raise CalibrationError(
                f"only {len(active)} usable view(s) with the board found"
                f"{' after dropping views over max_view_error_px' if dropped else ''}; "
                f"calibration needs at least {MIN_VIEWS}"
            )
        fit = _calibrate(active, corners, board, (width, height), options.cv_flags)
        errors = fit["per_view"]
        worst = int(np.argmax(errors))
        bound = options.max_view_error_px
        if bound is None or errors[worst] <= bound:
            break
        idx = active.pop(worst)
        dropped[idx] = f"dropped: {errors[worst]:.3f} px > {bound:g} px"

    camera = Camera(fit["K"], fit["dist"], width, height)
    per_view = dict(zip(active, fit["per_view"], strict=True))
    reports = []
    obj = board.object_points()
    for i, v in enumerate(views):
        if i in per_view:
            reports.append(ViewReport(v.name, True, True, float(per_view[i]), notes[i]))
        elif i in dropped:
            # Report the dropped view's error under the final model, so the table shows why.
            err = _view_rms_free_pose(obj, corners[i], camera)
            reports.append(ViewReport(v.name, True, False, err, dropped[i]))
        else:
            reports.append(ViewReport(v.name, False, False, None, notes[i]))
    return CalibrationResult(
        camera=camera,
        rms_px=float(fit["rms"]),
        views=tuple(reports),
        board=board,
        flags=options.cv_flags,
        rvecs=np.asarray(fit["rvecs"]).reshape(-1, 3),
        tvecs=np.asarray(fit["tvecs"]).reshape(-1, 3),
    )


def _calibrate(
    active: list[int],
    corners: dict[int, np.ndarray],
    board: Board,
    size: tuple[int, int],
    flags: int,
) -> dict[str, Any]:
    obj = board.object_points().astype(np.float32)
    object_points = [obj] * len(active)
    image_points = [corners[i].astype(np.float32).reshape(-1, 1, 2) for i in active]
    # With CALIB_FIX_ASPECT_RATIO OpenCV keeps the fx/fy ratio of the initial K: start at 1.
    K0 = np.eye(3)
    try:
        rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(
            object_points, image_points, size, K0, None, flags=flags
        )
    except cv2.error as exc:
        raise CalibrationError(f"cv2.calibrateCamera failed: {exc.err}") from exc
    if not np.isfinite(rms):
        raise CalibrationError("calibration diverged (non-finite error); check the views")
    per_view = []
    for obj_i, img_i, r, t in zip(object_points, image_points, rvecs, tvecs, strict=True):
        proj, _ = cv2.projectPoints(obj_i, r, t, K, dist)
        per_view.append(float(np.sqrt(np.mean(np.sum((proj - img_i) ** 2, axis=-1)))))
    return {
        "rms": rms,
        "K": K,
        "dist": dist.reshape(-1),
        "rvecs": rvecs,
        "tvecs": tvecs,
        "per_view": np.asarray(per_view),
    }


def _view_rms_free_pose(obj: np.ndarray, img: np.ndarray, camera: Camera) -> float:
    ok, r, t = cv2.solvePnP(obj, img, camera.K, camera.dist)
    if not ok:
        return float("nan")
    proj, _ = cv2.projectPoints(obj, r, t, camera.K, camera.dist)
    return float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=-1))))


# ------------------------------------------------------------------------------------------
# Output
# ------------------------------------------------------------------------------------------


def save_camera(
    path: str | os.PathLike[str], camera: Camera, *, force: bool, format: str = "opencv"
) -> Path:
    """Write a bare camera model (OpenCV YAML, or ``format`` of ``CAMERA_FORMATS``), atomically,
    never clobbering without ``force``."""
    return write_with_atomic(path, lambda tmp: write_camera(tmp, camera, format), force=force)


def save_calibration(
    path: str | os.PathLike[str], result: CalibrationResult, *, force: bool, format: str = "opencv"
) -> Path:
    """Write a calibration as OpenCV YAML in the layout of OpenCV's calibration sample.

    Besides the camera it records ``avg_reprojection_error``, per-view errors and names (used
    views, in order), the rejected views, the board and the flags, and the board poses as
    ``extrinsic_parameters`` rows (rvec, tvec) like OpenCV's sample. A COLMAP or ROS
    ``format`` holds the camera alone (those formats have no place for the rest).
    """
    if format != "opencv":
        return save_camera(path, result.camera, force=force, format=format)
    used = [v for v in result.views if v.used]
    extra: dict[str, Any] = {
        "calibration_time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "nframes": len(used),
        "board_width": result.board.cols,
        "board_height": result.board.rows,
        "square_size": result.board.square,
        "flags": result.flags,
        "fix_aspect_ratio": bool(result.flags & cv2.CALIB_FIX_ASPECT_RATIO),
        "avg_reprojection_error": result.rms_px,
        "per_view_reprojection_errors": np.array([[v.rms_px] for v in used], dtype=np.float64),
        "view_names": [v.name for v in used],
        "extrinsic_parameters": np.hstack([result.rvecs, result.tvecs]),
    }
    if result.views_rejected:
        extra["rejected_views"] = result.views_rejected
    return write_with_atomic(
        path, lambda tmp: write_camera(tmp, result.camera, "opencv", extra), force=force
    )
