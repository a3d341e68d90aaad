"""The camera model every package shares: pinhole K plus OpenCV's distortion, with its I/O.

Convention (OpenCV's): pixel = K · distort(x/z, y/z), x right, y down, z along the optical axis;
``dist`` is OpenCV's vector (k1, k2, p1, p2[, k3[, k4, k5, k6]]). The on-disk format is OpenCV
FileStorage YAML with the keys of OpenCV's own calibration sample (``image_width``,
``image_height``, ``camera_matrix``, ``distortion_coefficients``), so ``cv2.FileStorage`` reads
what we write and we read what OpenCV writes.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from quadavoid.errors import QuadavoidError


class CalibrationError(QuadavoidError):
    """A calibration could not be computed, read or written."""


class ImageSizeUnknown(CalibrationError):
    """A camera file that records no image size (OpenCV's stereo sample, KITTI's calib.txt)
    was read without one."""


_DIST_LENGTHS = (0, 4, 5, 8, 12, 14)  # the lengths OpenCV's distortion models accept


@dataclass(frozen=True, eq=False)
class Camera:
    """A calibrated camera: intrinsics ``K`` (3×3), distortion ``dist`` (N,), image size in px."""

    K: np.ndarray  # (3, 3) float64, K[2, 2] == 1 (the paper's Eq. 2 prints 0 there: erratum 1)
    dist: np.ndarray  # (N,) float64, OpenCV order (k1, k2, p1, p2, k3, ...); N in _DIST_LENGTHS
    width: int
    height: int
    name: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        try:
            K = np.asarray(self.K, dtype=np.float64)
            dist = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise CalibrationError(f"camera matrix and distortion must be numbers: {exc}") from exc
        if K.shape != (3, 3):
            raise CalibrationError(f"camera matrix must be 3x3, got shape {K.shape}")
        if not (np.all(np.isfinite(K)) and np.all(np.isfinite(dist))):
            raise CalibrationError("camera matrix and distortion must be finite")
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise CalibrationError(
                f"focal lengths must be positive, got fx={K[0, 0]}, fy={K[1, 1]}"
            )
        if K[1, 0] != 0 or K[2, 0] != 0 or K[2, 1] != 0 or not np.isclose(K[2, 2], 1.0):
            raise CalibrationError(
                "camera matrix must be upper triangular with K[2,2] = 1, got\n" + str(K)
            )
        if dist.size not in _DIST_LENGTHS:
            raise CalibrationError(
                f"distortion must have one of {_DIST_LENGTHS} coefficients, got {dist.size}"
            )
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value <= 0:
                raise CalibrationError(f"image {name} must be a positive integer, got {value!r}")
        K.setflags(write=False)
        dist.setflags(write=False)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", dist)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    # -- accessors --------------------------------------------------------------------------
    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    @property
    def image_size(self) -> tuple[int, int]:
        """(width, height) in pixels, OpenCV's order."""
        return (self.width, self.height)

    @property
    def has_distortion(self) -> bool:
        return bool(np.any(self.dist != 0))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Camera):
            return NotImplemented
        return (
            self.image_size == other.image_size
            and np.array_equal(self.K, other.K)
            and np.array_equal(self.dist, other.dist)
        )

    __hash__ = None  # type: ignore[assignment]  # holds arrays: equal by value, not hashable

    def with_size(self, width: int, height: int) -> Camera:
        return Camera(self.K, self.dist, width, height, self.name)

    # -- geometry ---------------------------------------------------------------------------
    def normalized_from_pixels(self, pixels: np.ndarray) -> np.ndarray:
        """Undistorted normalized image coordinates (x/z, y/z) of distorted pixels.

        Args:
            pixels: (N, 2) pixel coordinates as observed (with lens distortion).
        Returns:
            (N, 2) float64 coordinates on the z = 1 plane of the camera frame.
        """
        pts = _as_points2(pixels)
        if pts.shape[0] == 0:
            return pts
        # The iterative solver with a tight criterion: OpenCV's default 5 iterations leave
        # ~0.1 px of error in the corners of a strongly distorted lens.
        # (OpenCV 4 spells it undistortPointsIter; OpenCV 5 takes the criteria directly.)
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)
        src = pts.reshape(-1, 1, 2)
        if hasattr(cv2, "undistortPointsIter"):
            out = cv2.undistortPointsIter(src, self.K, self.dist, None, None, criteria)
        else:
            out = cv2.undistortPoints(src, self.K, self.dist, None, None, None, criteria)
        return out.reshape(-1, 2).astype(np.float64)

    def undistort_pixels(self, pixels: np.ndarray) -> np.ndarray:
        """Pixels as an ideal pinhole camera with the same K would have seen them. (N,2)->(N,2)."""
        n = self.normalized_from_pixels(pixels)
        return n @ self.K[:2, :2].T + self.K[:2, 2]

    def project(self, points_in_cam: np.ndarray) -> np.ndarray:
        """Distorted pixel coordinates of 3-D points in the camera frame. (N,3)->(N,2)."""
        pts = np.asarray(points_in_cam, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ValueError(f"points_in_cam must be (N, 3), got {pts.shape}")
        if pts.shape[0] == 0:
            return np.zeros((0, 2))
        zero = np.zeros(3)
        uv, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), zero, zero, self.K, self.dist)
        return uv.reshape(-1, 2)

    # -- conversions ------------------------------------------------------------------------
    def to_pycolmap(self) -> Any:
        """The same camera as a ``pycolmap.Camera`` (PINHOLE, OPENCV or FULL_OPENCV).

        COLMAP's pixel convention puts the centre of the top-left pixel at (0.5, 0.5) while
        OpenCV's puts it at (0, 0); both libraries are used here with OpenCV pixel coordinates
        throughout, so K is passed through unchanged and matching coordinates must be given to
        pycolmap in the same convention.
        """
        from quadavoid.deps import import_pycolmap

        pycolmap = import_pycolmap()
        fx, fy, cx, cy = self.fx, self.fy, self.cx, self.cy
        d = np.zeros(8)
        d[: self.dist.size] = self.dist[:8]
        if self.dist.size > 8 and np.any(self.dist[8:] != 0):
            raise CalibrationError("pycolmap has no model for thin-prism or tilt distortion terms")
        if not self.has_distortion:
            model, params = "PINHOLE", [fx, fy, cx, cy]
        elif np.all(d[4:] == 0):
            model, params = "OPENCV", [fx, fy, cx, cy, *d[:4]]
        else:
            model, params = "FULL_OPENCV", [fx, fy, cx, cy, *d]
        return pycolmap.Camera(
            model=model, width=self.width, height=self.height, params=np.asarray(params)
        )

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description (lists of floats)."""
        return {
            "image_size": [self.width, self.height],
            "camera_matrix": self.K.tolist(),
            "dist_coeffs": self.dist.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Camera:
        try:
            w, h = data["image_size"]
            return cls(np.asarray(data["camera_matrix"]), np.asarray(data["dist_coeffs"]), w, h)
        except (KeyError, TypeError, ValueError) as exc:
            raise CalibrationError(f"not a camera description: {exc}") from exc


def _as_points2(pixels: np.ndarray) -> np.ndarray:
    pts = np.asarray(pixels, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"pixel coordinates must be (N, 2), got {pts.shape}")
    return pts


# ------------------------------------------------------------------------------------------
# OpenCV FileStorage YAML
# ------------------------------------------------------------------------------------------


def write_camera_yaml(
    path: str | os.PathLike[str], camera: Camera, extra: dict[str, Any] | None = None
) -> None:
    """Write ``camera`` (and ``extra`` scalars, arrays or string lists) as OpenCV FileStorage at
    ``path``: XML for a ``.xml`` suffix, JSON for ``.json``, YAML otherwise.

    This writes in place; use :func:`quadavoid.calib.save_camera` for an atomic, no-clobber write.
    """
    kind = {".xml": cv2.FILE_STORAGE_FORMAT_XML, ".json": cv2.FILE_STORAGE_FORMAT_JSON}.get(
        Path(path).suffix.lower(), cv2.FILE_STORAGE_FORMAT_YAML
    )
    fs = cv2.FileStorage(os.fspath(path), cv2.FILE_STORAGE_WRITE | kind)
    if not fs.isOpened():
        raise CalibrationError(f"cannot write {path}")
    try:
        fs.write("image_width", camera.width)
        fs.write("image_height", camera.height)
        fs.write("camera_matrix", camera.K)
        fs.write("distortion_coefficients", camera.dist.reshape(-1, 1))
        for key, value in (extra or {}).items():
            _write_node(fs, key, value)
    finally:
        fs.release()


def _write_node(fs: cv2.FileStorage, key: str, value: Any) -> None:
    if isinstance(value, bool):
        fs.write(key, int(value))
    elif isinstance(value, int | float | str):
        fs.write(key, value)
    elif isinstance(value, np.ndarray):
        fs.write(key, value.astype(np.float64))
    elif isinstance(value, list | tuple) and all(isinstance(v, str) for v in value):
        fs.startWriteStruct(key, cv2.FILE_NODE_SEQ)
        for v in value:
            fs.write("", v)
        fs.endWriteStruct()
    elif isinstance(value, list | tuple):
        fs.write(key, np.asarray(value, dtype=np.float64).reshape(len(value), -1))
    else:
        raise TypeError(f"cannot write {key!r} of type {type(value).__name__} to FileStorage")


def read_camera_yaml(
    path: str | os.PathLike[str], image_size: tuple[int, int] | None = None
) -> Camera:
    """Read a camera from OpenCV FileStorage YAML/XML.

    Accepts OpenCV's calibration-sample keys (``camera_matrix``, ``distortion_coefficients``,
    ``image_width``, ``image_height``) and the stereo-sample keys ``M1``/``D1`` (``M2``/``D2``
    are ignored). OpenCV's stereo sample writes no image size: pass ``image_size`` (w, h) for
    such files; a size in the file wins over it.

    Raises:
        CalibrationError: the file is missing, is not OpenCV YAML/XML, or a key holds the wrong
            kind of value; the message names the file and the key.
    """
    p = Path(path)
    with _storage(p, "an OpenCV YAML/XML camera file") as fs:
        K = _first_mat(fs, p, "camera_matrix", "M1", "K")
        dist = _first_mat(fs, p, "distortion_coefficients", "D1", "dist_coeffs")
        if K is None:
            raise CalibrationError(f"{p} has no camera_matrix")
        width = _int_node(fs, p, "image_width")
        height = _int_node(fs, p, "image_height")
        if width is None or height is None:
            size = fs.getNode("image_size")
            if not size.empty():
                w, h = _seq_node(size, 2, p, "image_size")
                width, height = _as_int(w, p, "image_size"), _as_int(h, p, "image_size")
        if (width is None or height is None) and image_size is not None:
            width, height = image_size
        if width is None or height is None:
            raise ImageSizeUnknown(f"{p} has no image_width/image_height: give the image size")
        try:
            return Camera(
                K, np.zeros(0) if dist is None else dist.reshape(-1), width, height, name=p.stem
            )
        except CalibrationError as exc:
            raise CalibrationError(f"{p}: {exc}") from exc


@contextlib.contextmanager
def _storage(p: Path, what: str) -> Iterator[cv2.FileStorage]:
    """``cv2.FileStorage`` opened for reading, or a CalibrationError naming the file.

    OpenCV's parser raises ``cv2.error`` (or, from its constructor, a ``SystemError`` wrapping
    one) on text that is not YAML/XML/JSON, and on nodes read as the wrong type.
    """
    if not p.is_file():
        raise CalibrationError(f"{what} not found: {p}")
    try:
        fs = cv2.FileStorage(os.fspath(p), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:
        raise CalibrationError(f"{p} is not {what}: OpenCV cannot parse it") from exc
    if not fs.isOpened():
        raise CalibrationError(f"{p} is not {what}")
    try:
        yield fs
    except cv2.error as exc:
        raise CalibrationError(f"{p} is not {what}: {exc.err}") from exc
    finally:
        fs.release()


def _first_mat(fs: cv2.FileStorage, p: Path, *keys: str) -> np.ndarray | None:
    for key in keys:
        node = fs.getNode(key)
        if node.empty():
            continue
        if not node.isMap():  # an !!opencv-matrix is a map of rows, cols, dt, data
            raise CalibrationError(f"{p}: {key} is not an OpenCV matrix")
        try:
            mat = node.mat()
        except cv2.error as exc:
            raise CalibrationError(f"{p}: {key} is not a valid OpenCV matrix: {exc.err}") from exc
        if mat is None:
            rows, cols = node.getNode("rows"), node.getNode("cols")
            if not rows.empty() and not cols.empty() and rows.real() * cols.real() == 0:
                return np.zeros((0, 1))  # an empty matrix: e.g. no distortion terms
            raise CalibrationError(f"{p}: {key} is not an OpenCV matrix")
        return np.asarray(mat, dtype=np.float64)
    return None


def _as_int(value: float, p: Path, key: str) -> int:
    if not (np.isfinite(value) and value == int(value)):
        raise CalibrationError(f"{p}: {key} must be an integer, got {value}")
    return int(value)


def _int_node(fs: cv2.FileStorage, p: Path, key: str) -> int | None:
    node = fs.getNode(key)
    if node.empty():
        return None
    if not (node.isInt() or node.isReal()):
        raise CalibrationError(f"{p}: {key} must be a number, got {node.string()!r}")
    return _as_int(node.real(), p, key)


# ------------------------------------------------------------------------------------------
# Calibrations shipped with public datasets
# ------------------------------------------------------------------------------------------


def camera_from_kitti_calib(
    path: str | os.PathLike[str], image_size: tuple[int, int], camera: str = "P0"
) -> Camera:
    """The rectified camera ``camera`` (P0..P3) of a KITTI odometry ``calib.txt``.

    KITTI images are rectified, so there is no distortion; K is the left 3×3 block of P
    (the fourth column holds the stereo baseline times fx).
    """
    p = Path(path)
    rows: dict[str, np.ndarray] = {}
    for line in _read_lines(p):
        key, _, values = line.partition(":")
        try:
            rows[key.strip()] = np.array(values.split(), dtype=np.float64)
        except ValueError as exc:
            raise CalibrationError(f"{p}: bad numbers on line {key!r}: {exc}") from exc
    if camera not in rows:
        raise CalibrationError(f"{p} has no {camera}; it has {sorted(rows)}")
    if rows[camera].size != 12:
        raise CalibrationError(f"{p}: {camera} has {rows[camera].size} numbers, expected 12")
    P = rows[camera].reshape(3, 4)
    if not np.all(np.isfinite(P)) or P[2, 2] == 0:
        raise CalibrationError(f"{p}: {camera} is not a finite projection matrix with P[2,2] != 0")
    return Camera(P[:, :3] / P[2, 2], np.zeros(0), *image_size, name=f"kitti-{camera}")


def read_middlebury_par(
    path: str | os.PathLike[str],
) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """All views of a Middlebury multi-view ``*_par.txt``: name -> (K, R, t).

    The file's first line is the view count, then one line per view:
    ``name k11..k33 r11..r33 t1 t2 t3`` with ``x_cam = R x_world + t`` (world-to-camera).
    """
    p = Path(path)
    lines = _read_lines(p)
    try:
        count = int(lines[0])
    except (IndexError, ValueError) as exc:
        raise CalibrationError(f"{p}: first line must be the number of views") from exc
    if len(lines) - 1 != count:
        raise CalibrationError(f"{p}: header says {count} views, file has {len(lines) - 1}")
    views = {}
    for line in lines[1:]:
        parts = line.split()
        if len(parts) != 22:
            raise CalibrationError(
                f"{p}: expected 22 fields per view, got {len(parts)}: {parts[0]}"
            )
        try:
            nums = np.array(parts[1:], dtype=np.float64)
        except ValueError as exc:
            raise CalibrationError(f"{p}: view {parts[0]}: not numbers: {exc}") from exc
        if not np.all(np.isfinite(nums)):
            raise CalibrationError(f"{p}: view {parts[0]} has non-finite values")
        views[parts[0]] = (nums[:9].reshape(3, 3), nums[9:18].reshape(3, 3), nums[18:21])
    return views


def camera_from_middlebury_par(
    path: str | os.PathLike[str], view: str, image_size: tuple[int, int]
) -> Camera:
    """The intrinsics of one view (an image file name) of a Middlebury ``*_par.txt``.

    Middlebury's images are undistorted, so the camera has no distortion terms.
    """
    views = read_middlebury_par(path)
    if view not in views:
        raise CalibrationError(f"{path} has no view {view!r}")
    return Camera(views[view][0], np.zeros(0), *image_size, name=view)


def read_euroc_sensor(path: str | os.PathLike[str]) -> tuple[Camera, np.ndarray]:
    """A EuRoC MAV ``sensor.yaml`` camera and its ``T_BS`` (4×4, camera-to-body: x_B = T_BS x_S).

    EuRoC's ``radial-tangential`` model is OpenCV's (k1, k2, p1, p2).
    """
    p = Path(path)
    with _storage(p, "a EuRoC sensor.yaml") as fs:
        model = fs.getNode("camera_model").string()
        dmodel = fs.getNode("distortion_model").string()
        if model != "pinhole" or dmodel not in ("radial-tangential", "radtan"):
            raise CalibrationError(
                f"{p}: unsupported camera model {model!r} / distortion {dmodel!r}; "
                "expected pinhole / radial-tangential"
            )
        fu, fv, cu, cv = _seq(fs, "intrinsics", 4, p)
        dist = _seq(fs, "distortion_coefficients", 4, p)
        w, h = (_as_int(v, p, "resolution") for v in _seq(fs, "resolution", 2, p))
        tbs = fs.getNode("T_BS")
        data = _seq_node(tbs.getNode("data"), 16, p, "T_BS.data")
        T_BS = np.asarray(data).reshape(4, 4)
    K = np.array([[fu, 0.0, cu], [0.0, fv, cv], [0.0, 0.0, 1.0]])
    try:
        return Camera(K, np.asarray(dist), w, h, name=p.parent.name), T_BS
    except CalibrationError as exc:
        raise CalibrationError(f"{p}: {exc}") from exc


def _seq(fs: cv2.FileStorage, key: str, n: int, p: Path) -> list[float]:
    return _seq_node(fs.getNode(key), n, p, key)


def _seq_node(node: cv2.FileNode, n: int, p: Path, key: str) -> list[float]:
    if node.empty() or not node.isSeq() or node.size() != n:
        raise CalibrationError(f"{p}: {key} must be a list of {n} numbers")
    items = [node.at(i) for i in range(n)]
    if not all(it.isInt() or it.isReal() for it in items):
        raise CalibrationError(f"{p}: {key} must be a list of {n} numbers")
    values = [it.real() for it in items]
    if not np.all(np.isfinite(values)):
        raise CalibrationError(f"{p}: {key} must be finite")
    return values


def _read_lines(p: Path) -> list[str]:
    if not p.is_file():
        raise CalibrationError(f"calibration file not found: {p}")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CalibrationError(f"cannot read {p}: {exc}") from exc
    return [line for line in text.splitlines() if line.strip()]
