"""Camera files in the formats other tools write: OpenCV, COLMAP, ROS, EuRoC, KITTI.

:func:`read_camera` recognises the format from the file itself and returns a :class:`Camera`
(OpenCV's pixel convention and distortion vector); :func:`write_camera` writes one of
``CAMERA_FORMATS``:

* ``opencv``: FileStorage YAML, XML or JSON (by the suffix) with the keys of OpenCV's
  calibration sample (``camera_matrix``, ``distortion_coefficients``, ``image_width``, …).
* ``colmap``: a COLMAP ``cameras.txt`` (``CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]``). COLMAP
  puts the centre of the top-left pixel at (0.5, 0.5), OpenCV at (0, 0): the principal point is
  shifted by +0.5 on writing and −0.5 on reading, as in the COLMAP models the project exports.
  Read: SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, FULL_OPENCV; written: the
  smallest of PINHOLE, OPENCV, FULL_OPENCV that holds the distortion.
* ``ros``: the ``camera_info`` YAML of ROS's ``camera_calibration_parsers`` (``camera_matrix``,
  ``distortion_model`` plumb_bob or rational_polynomial, ``distortion_coefficients``,
  ``rectification_matrix``, ``projection_matrix`` as ``rows``/``cols``/``data`` maps). A
  ``CameraInfo`` message dumped as YAML (``width``, ``height``, ``K``/``k``, ``D``/``d``) is read
  too.

Also read: a EuRoC ``sensor.yaml`` and, given the image size, a KITTI ``calib.txt`` (P0).
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from quadavoid.calib.camera import (
    CalibrationError,
    Camera,
    ImageSizeUnknown,
    _storage,
    camera_from_kitti_calib,
    read_camera_yaml,
    read_euroc_sensor,
    write_camera_yaml,
)

CAMERA_FORMATS = ("opencv", "colmap", "ros")

# COLMAP model -> (parameter count, function of the parameters giving fx, fy, cx, cy, dist)
_COLMAP_MODELS: dict[str, int] = {
    "SIMPLE_PINHOLE": 3,  # f, cx, cy
    "PINHOLE": 4,  # fx, fy, cx, cy
    "SIMPLE_RADIAL": 4,  # f, cx, cy, k
    "RADIAL": 5,  # f, cx, cy, k1, k2
    "OPENCV": 8,  # fx, fy, cx, cy, k1, k2, p1, p2
    "FULL_OPENCV": 12,  # fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6
}

# ROS distortion models and the number of OpenCV coefficients each holds
_ROS_MODELS = {"plumb_bob": 5, "rational_polynomial": 8}


# ------------------------------------------------------------------------------------------
# Reading
# ------------------------------------------------------------------------------------------


def read_camera(path: str | os.PathLike[str], image_size: tuple[int, int] | None = None) -> Camera:
    """The camera in ``path``, whichever of the formats above it is in.

    Args:
        path: a camera file.
        image_size: (w, h), for files that do not record it (OpenCV's stereo sample, KITTI).
    Raises:
        CalibrationError: the file is missing, unreadable, in no known format, or holds a
            camera model without an OpenCV equivalent; the message names the file.
    """
    p = Path(path)
    if not p.is_file():
        raise CalibrationError(f"camera file not found: {p}")
    head = _head(p)
    if p.suffix.lower() == ".txt":
        first = next((ln for ln in head.splitlines() if ln.strip() and ln[0] != "#"), "")
        if first.split(":")[0].strip() in ("P0", "P1", "P2", "P3", "P_rect_00"):
            if image_size is None:
                raise ImageSizeUnknown(f"{p} is a KITTI calib.txt: it needs the image size")
            return camera_from_kitti_calib(p, image_size)
        return read_colmap_cameras(p)
    with _storage(p, "a camera file (OpenCV YAML/XML/JSON, ROS camera_info)") as fs:
        kind = _kind(fs)
    if kind == "euroc":
        return read_euroc_sensor(p)[0]
    if kind == "ros":
        return read_ros_camera_info(p)
    return read_camera_yaml(p, image_size)


def _head(p: Path) -> str:
    try:
        with p.open("rb") as f:
            raw = f.read(4096)
    except OSError as exc:
        raise CalibrationError(f"cannot read {p}: {exc.strerror or exc}") from exc
    if b"\0" in raw:
        raise CalibrationError(f"{p} is not a camera file: it holds binary data")
    return raw.decode("utf-8", errors="replace")


def _kind(fs: cv2.FileStorage) -> str:
    if not fs.getNode("camera_model").empty() and not fs.getNode("T_BS").empty():
        return "euroc"
    if not fs.getNode("distortion_model").empty():
        return "ros"
    for key in ("K", "k"):
        if fs.getNode(key).isSeq():
            return "ros"  # a CameraInfo message
    node = fs.getNode("camera_matrix")
    if node.isMap() and node.getNode("dt").empty() and not node.getNode("data").empty():
        return "ros"  # rows/cols/data without OpenCV's element type
    return "opencv"


def read_colmap_cameras(path: str | os.PathLike[str], camera_id: int | None = None) -> Camera:
    """One camera of a COLMAP ``cameras.txt`` (the first, or ``camera_id``)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CalibrationError(f"cannot read {p}: {exc}") from exc
    rows = [
        ln.split() for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")
    ]
    if not rows:
        raise CalibrationError(f"{p} lists no camera (expected COLMAP's cameras.txt)")
    for n, row in enumerate(rows, 1):
        if len(row) < 4 or not row[0].isdigit():
            raise CalibrationError(
                f"{p}: line {n} is not 'CAMERA_ID MODEL WIDTH HEIGHT PARAMS…' (COLMAP's "
                f"cameras.txt): {' '.join(row)[:60]!r}"
            )
        if camera_id is None or int(row[0]) == camera_id:
            return _colmap_camera(p, row)
    raise CalibrationError(f"{p} has no camera {camera_id}; it has {[int(r[0]) for r in rows]}")


def _colmap_camera(p: Path, row: list[str]) -> Camera:
    cam_id, model = row[0], row[1]
    if model.isdigit():  # COLMAP's binary ids are not written in text models
        raise CalibrationError(f"{p}: camera {cam_id}: model must be a name, got {model}")
    if model not in _COLMAP_MODELS:
        raise CalibrationError(
            f"{p}: camera {cam_id}: model {model} is not OpenCV's pinhole model; readable models: "
            + ", ".join(_COLMAP_MODELS)
        )
    try:
        width, height = int(row[2]), int(row[3])
        v = [float(x) for x in row[4:]]
    except ValueError as exc:
        raise CalibrationError(f"{p}: camera {cam_id}: not numbers: {exc}") from exc
    if len(v) != _COLMAP_MODELS[model]:
        raise CalibrationError(
            f"{p}: camera {cam_id}: {model} takes {_COLMAP_MODELS[model]} parameters, got {len(v)}"
        )
    if model in ("SIMPLE_PINHOLE", "SIMPLE_RADIAL", "RADIAL"):
        fx = fy = v[0]
        cx, cy = v[1], v[2]
        radial = v[3:]
        dist = np.array([*radial, *([0.0] * (2 - len(radial))), 0.0, 0.0]) if radial else []
    else:
        fx, fy, cx, cy = v[:4]
        dist = v[4:]
    K = np.array([[fx, 0.0, cx - 0.5], [0.0, fy, cy - 0.5], [0.0, 0.0, 1.0]])
    try:
        return Camera(K, np.asarray(dist, dtype=np.float64), width, height, name=p.stem)
    except CalibrationError as exc:
        raise CalibrationError(f"{p}: camera {cam_id}: {exc}") from exc


def read_ros_camera_info(path: str | os.PathLike[str]) -> Camera:
    """A ROS ``camera_info`` YAML (the calibration file, or a ``CameraInfo`` message dump)."""
    p = Path(path)
    with _storage(p, "a ROS camera_info YAML") as fs:
        msg = not fs.getNode("K").empty() or not fs.getNode("k").empty()
        w_key, h_key = ("width", "height") if msg else ("image_width", "image_height")
        width = _number(fs, p, w_key)
        height = _number(fs, p, h_key)
        model = fs.getNode("distortion_model").string() or "plumb_bob"
        if msg:
            k_key = "K" if not fs.getNode("K").empty() else "k"
            d_key = "D" if not fs.getNode("D").empty() else "d"
            K = _values(fs.getNode(k_key), p, k_key)
            D = [] if fs.getNode(d_key).empty() else _values(fs.getNode(d_key), p, d_key)
        else:
            K = _values(fs.getNode("camera_matrix").getNode("data"), p, "camera_matrix.data")
            node = fs.getNode("distortion_coefficients")
            D = [] if node.empty() else _values(node.getNode("data"), p, "distortion_coefficients")
    if model not in _ROS_MODELS:
        raise CalibrationError(
            f"{p}: distortion_model {model!r} is not OpenCV's pinhole model; readable: "
            + ", ".join(_ROS_MODELS)
        )
    if len(K) != 9:
        raise CalibrationError(f"{p}: the camera matrix must have 9 numbers, got {len(K)}")
    if D and len(D) not in (4, 5, 8):
        raise CalibrationError(f"{p}: {model} takes 5 (or 8) coefficients, got {len(D)}")
    try:
        return Camera(np.reshape(K, (3, 3)), np.asarray(D), int(width), int(height), name=p.stem)
    except CalibrationError as exc:
        raise CalibrationError(f"{p}: {exc}") from exc


def _number(fs: cv2.FileStorage, p: Path, key: str) -> int:
    node = fs.getNode(key)
    if node.empty() or not (node.isInt() or node.isReal()):
        raise CalibrationError(f"{p}: {key} must be a number")
    value = node.real()
    if value != int(value) or value <= 0:
        raise CalibrationError(f"{p}: {key} must be a positive integer, got {value}")
    return int(value)


def _values(node: cv2.FileNode, p: Path, key: str) -> list[float]:
    if node.empty() or not node.isSeq():
        raise CalibrationError(f"{p}: {key} must be a list of numbers")
    items = [node.at(i) for i in range(node.size())]
    if not all(it.isInt() or it.isReal() for it in items):
        raise CalibrationError(f"{p}: {key} must be a list of numbers")
    return [it.real() for it in items]


# ------------------------------------------------------------------------------------------
# Writing
# ------------------------------------------------------------------------------------------


def write_camera(
    path: str | os.PathLike[str],
    camera: Camera,
    format: str = "opencv",
    extra: dict[str, Any] | None = None,
) -> None:
    """Write ``camera`` at ``path`` in ``format`` (one of ``CAMERA_FORMATS``), in place.

    ``extra`` (calibration metadata) goes into OpenCV files only. For an atomic, no-clobber
    write use :func:`quadavoid.calib.save_camera`.
    """
    if format == "opencv":
        write_camera_yaml(path, camera, extra)
    elif format == "colmap":
        Path(path).write_text(colmap_cameras_text(camera), encoding="utf-8")
    elif format == "ros":
        Path(path).write_text(ros_camera_info_text(camera), encoding="utf-8")
    else:
        raise CalibrationError(f"unknown camera format {format!r}; known: {CAMERA_FORMATS}")


def colmap_model(camera: Camera) -> tuple[str, list[float]]:
    """The COLMAP model name and parameters (OpenCV's pixel convention) holding ``camera``."""
    d = np.zeros(8)
    d[: min(camera.dist.size, 8)] = camera.dist[:8]
    if camera.dist.size > 8 and np.any(camera.dist[8:] != 0):
        raise CalibrationError("COLMAP has no model for thin-prism or tilt distortion terms")
    fx, fy, cx, cy = camera.fx, camera.fy, camera.cx, camera.cy
    if camera.K[0, 1] != 0:
        raise CalibrationError("COLMAP's camera models have no skew; K[0,1] must be 0")
    if not camera.has_distortion:
        return "PINHOLE", [fx, fy, cx, cy]
    if np.all(d[4:] == 0):
        return "OPENCV", [fx, fy, cx, cy, *d[:4]]
    return "FULL_OPENCV", [fx, fy, cx, cy, *d]


def colmap_cameras_text(camera: Camera, camera_id: int = 1) -> str:
    """COLMAP ``cameras.txt`` text for one camera (principal point shifted by +0.5)."""
    model, params = colmap_model(camera)
    params = [*params[:2], params[2] + 0.5, params[3] + 0.5, *params[4:]]
    return (
        "# Camera list with one line of data per camera:\n"
        "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
        "# Number of cameras: 1\n"
        f"{camera_id} {model} {camera.width} {camera.height} "
        + " ".join(repr(float(v)) for v in params)
        + "\n"
    )


def ros_camera_info_text(camera: Camera, name: str | None = None) -> str:
    """ROS ``camera_info`` YAML text (``camera_calibration_parsers``' layout).

    The projection matrix of a monocular camera is ``[K | 0]`` and the rectification the
    identity, as ROS's monocular calibrator writes them.
    """
    n = camera.dist.size
    if n > 8 and np.any(camera.dist[8:] != 0):
        raise CalibrationError("ROS camera_info has no thin-prism or tilt distortion terms")
    model = "rational_polynomial" if n > 5 and np.any(camera.dist[5:8] != 0) else "plumb_bob"
    d = np.zeros(_ROS_MODELS[model])
    d[: min(n, d.size)] = camera.dist[: d.size]
    P = np.hstack([camera.K, np.zeros((3, 1))])

    def block(key: str, m: np.ndarray) -> str:
        rows, cols = (1, m.size) if m.ndim == 1 else m.shape
        data = ", ".join(repr(float(v)) for v in m.ravel())
        return f"{key}:\n  rows: {rows}\n  cols: {cols}\n  data: [{data}]\n"

    return (
        f"image_width: {camera.width}\n"
        f"image_height: {camera.height}\n"
        f"camera_name: {re.sub(r'[^A-Za-z0-9_.-]', '_', name or camera.name or 'camera')}\n"
        + block("camera_matrix", camera.K)
        + f"distortion_model: {model}\n"
        + block("distortion_coefficients", d)
        + block("rectification_matrix", np.eye(3))
        + block("projection_matrix", P)
    )
