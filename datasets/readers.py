"""Readers for the public dataset layouts, each converting to the project's conventions.

* ``kitti``: ``calib.txt``, ``image_0/``, ``poses.txt``, ``times.txt``. Poses are 3×4
  camera-to-world rows: already ``T_world_from_cam``.
* ``middlebury``: ``*_par.txt`` + images. K, R, t world-to-camera: inverted.
* ``vgg``: ``images/``, ``2D/*.P``, ``3D/p3d``. P = K[R|t] world-to-image: RQ-decomposed with
  OpenCV, then inverted.
* ``euroc``: ``mav0/cam0/{data.csv,data/,sensor.yaml}``, ``mav0/imu0/data.csv``. Nanosecond
  timestamps become seconds; ``T_BS`` (camera-to-body) is kept as ``T_body_from_cam``.
* ``folder``: images + ``--camera camera.yaml``.
* ``quadavoid``: ``scene.json``, ``images/``, ``camera.yaml``: the project's own layout.
* ``video``: a video file + ``--camera`` (``quadavoid.datasets.video``).
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from quadavoid.calib import (
    CalibrationError,
    Camera,
    ImageSizeUnknown,
    camera_from_kitti_calib,
    images_in,
    is_image_file,
    read_camera,
    read_euroc_sensor,
    read_middlebury_par,
)
from quadavoid.datasets.scene import (
    DatasetError,
    Frame,
    ImuSamples,
    Scene,
    image_size,
)
from quadavoid.datasets.video import VideoFrames, read_video
from quadavoid.datasets.world import Obstacle
from quadavoid.frames import invert_pose, pose_matrix

SCENE_FORMAT_VERSION = 1


def _images_in(folder: Path) -> list[Path]:
    if not folder.is_dir():
        raise DatasetError(f"folder not found: {folder}")
    return images_in(folder)


def _numbers(path: Path, per_line: int) -> np.ndarray:
    """Whitespace-separated numbers, ``per_line`` per non-empty line, all finite."""
    if not path.is_file():
        raise DatasetError(f"file not found: {path}")
    rows = [line.split() for line in path.read_text().splitlines() if line.strip()]
    for i, row in enumerate(rows, 1):
        if len(row) != per_line:
            raise DatasetError(f"{path}: line {i} has {len(row)} numbers, expected {per_line}")
    try:
        arr = np.array(rows, dtype=np.float64).reshape(len(rows), per_line)
    except ValueError as exc:
        raise DatasetError(f"{path}: not numbers: {exc}") from exc
    if not np.all(np.isfinite(arr)):
        bad = int(np.argmax(~np.all(np.isfinite(arr), axis=1))) + 1
        raise DatasetError(f"{path}: non-finite value on line {bad}")
    return arr


def _same_size(camera: Camera, paths: list[Path]) -> None:
    """The camera's size must be the first image's; other frames are checked by ``verify``."""
    w, h = image_size(paths[0])
    if (w, h) != camera.image_size:
        raise DatasetError(
            f"{paths[0].name} is {w}x{h} but the camera is {camera.width}x{camera.height}"
        )


# ------------------------------------------------------------------------------------------


def read_kitti(root: Path, camera: Camera | None = None) -> Scene:
    """KITTI odometry: the left gray camera (``image_0``, P0). Poses, if present, are already
    ``T_world_from_cam`` (camera 0 of frame 0 is the world)."""
    images = _images_in(root / "image_0")
    if not images:
        raise DatasetError(f"{root / 'image_0'} has no images")
    if camera is None:
        try:
            camera = camera_from_kitti_calib(root / "calib.txt", image_size(images[0]), "P0")
        except CalibrationError as exc:
            raise DatasetError(str(exc)) from exc
    _same_size(camera, images)
    poses = None
    if (root / "poses.txt").is_file():
        rows = _numbers(root / "poses.txt", 12)
        if len(rows) != len(images):
            raise DatasetError(
                f"{root / 'poses.txt'} has {len(rows)} poses for {len(images)} images in image_0/"
            )
        poses = pose_matrix(rows.reshape(-1, 3, 4)[:, :, :3], rows.reshape(-1, 3, 4)[:, :, 3])
    times = None
    if (root / "times.txt").is_file():
        times = _numbers(root / "times.txt", 1)[:, 0]
        if len(times) != len(images):
            raise DatasetError(
                f"{root / 'times.txt'} has {len(times)} times for {len(images)} images"
            )
    frames = tuple(
        Frame(
            p.name,
            p,
            None if times is None else float(times[i]),
            None if poses is None else poses[i],
        )
        for i, p in enumerate(images)
    )
    return Scene(
        root, "kitti", camera, frames, provenance={"source": "KITTI odometry", "camera": "P0"}
    )


def read_middlebury(root: Path, camera: Camera | None = None) -> Scene:
    """Middlebury multi-view: ``*_par.txt`` lists K, R, t (x_cam = R x_world + t) per image."""
    pars = sorted(root.glob("*_par.txt"))
    if len(pars) != 1:
        raise DatasetError(f"{root}: expected one *_par.txt, found {len(pars)}")
    try:
        views = read_middlebury_par(pars[0])
    except CalibrationError as exc:
        raise DatasetError(str(exc)) from exc
    frames = []
    size = None
    for name, (K, R, t) in views.items():
        path = root / name
        if size is None:
            size = image_size(path)
        cam = Camera(K, np.zeros(0), *size, name=name)
        T_cam_from_world = pose_matrix(R, t)
        frames.append(Frame(name, path, None, invert_pose(T_cam_from_world), cam))
    shared = camera or frames[0].camera
    assert shared is not None
    # Keep per-frame cameras only where they differ from the shared one.
    frames = [
        f
        if camera is None and f.camera != shared
        else Frame(f.name, f.path, None, f.T_world_from_cam)
        for f in frames
    ]
    return Scene(
        root,
        "middlebury",
        shared,
        tuple(frames),
        provenance={"source": "Middlebury multi-view", "par": pars[0].name},
    )


def decompose_projection(P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K (K[2,2] = 1, positive focal lengths), R, t of ``P ~ K [R | t]``.

    ``cv2.decomposeProjectionMatrix`` does the RQ decomposition; its K may carry negative
    diagonal entries (the RQ factorisation is unique only up to signs) and P's overall scale and
    sign are arbitrary, so both are fixed here: a diagonal ±1 moved between K and R, and the
    sign of P chosen so that det(R) = +1.
    """
    P = np.asarray(P, dtype=np.float64)
    if np.linalg.det(P[:, :3]) < 0:
        P = -P
    K, R, C_h, *_ = cv2.decomposeProjectionMatrix(P)
    S = np.diag(np.sign(np.diag(K)))
    K, R = K @ S, S @ R  # K R is unchanged since S² = I
    K = K / K[2, 2]
    C = C_h[:3, 0] / C_h[3, 0]
    t = -R @ C
    return K, R, t


def read_vgg(root: Path, camera: Camera | None = None) -> Scene:
    """Oxford VGG multi-view: ``2D/00N.P`` per image ``images/00N.jpg``, points in ``3D/p3d``.

    VGG's frame is a projective-then-metric reconstruction: not metric, not gravity aligned, so
    the scene is marked ``metric = False``. Each view has its own K.
    """
    images = _images_in(root / "images")
    if not images:
        raise DatasetError(f"{root / 'images'} has no images")
    size = image_size(images[0])
    frames = []
    for path in images:
        pfile = root / "2D" / f"{path.stem}.P"
        P = _numbers(pfile, 4)
        if P.shape != (3, 4):
            raise DatasetError(f"{pfile}: expected a 3x4 matrix, got {P.shape[0]} rows")
        K, R, t = decompose_projection(P)
        cam = Camera(K, np.zeros(0), *size, name=path.name)
        frames.append(Frame(path.name, path, None, invert_pose(pose_matrix(R, t)), cam))
    points = _numbers(root / "3D" / "p3d", 3) if (root / "3D" / "p3d").is_file() else None
    return Scene(
        root,
        "vgg",
        camera or frames[0].camera,  # type: ignore[arg-type]
        tuple(frames),
        points_in_world=points,
        metric=False,
        provenance={
            "source": "Oxford VGG multi-view",
            "units": "VGG reconstruction frame, not metric",
        },
    )


def _read_csv(path: Path, columns: int) -> list[list[str]]:
    if not path.is_file():
        raise DatasetError(f"file not found: {path}")
    rows = []
    for i, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip() or line.startswith("#"):
            continue
        row = [c.strip() for c in line.split(",")]
        if len(row) != columns:
            raise DatasetError(f"{path}: line {i} has {len(row)} fields, expected {columns}")
        rows.append(row)
    return rows


def _nanoseconds(text: str, path: Path, row: int) -> int:
    """An integer timestamp in nanoseconds (EuRoC's ``#timestamp [ns]`` column)."""
    try:
        return int(text)
    except ValueError:
        raise DatasetError(
            f"{path}: frame {row}: timestamp must be an integer of nanoseconds, got {text!r}"
        ) from None


def read_euroc(root: Path, camera: Camera | None = None) -> Scene:
    """EuRoC MAV (ASL layout): ``mav0/cam0`` frames, camera, ``T_BS`` and ``mav0/imu0`` samples.

    Timestamps are converted from nanoseconds to seconds since the first frame's epoch value
    (kept as is: seconds since 1970, float64 keeps microseconds). ``T_BS`` is camera-to-body.
    """
    mav = root / "mav0" if (root / "mav0").is_dir() else root
    cam_dir = mav / "cam0"
    try:
        sensor_cam, T_BS = read_euroc_sensor(cam_dir / "sensor.yaml")
    except CalibrationError as exc:
        raise DatasetError(str(exc)) from exc
    camera = camera or sensor_cam
    rows = _read_csv(cam_dir / "data.csv", 2)
    if not rows:
        raise DatasetError(f"{cam_dir / 'data.csv'} lists no frames")
    frames = tuple(
        Frame(name, cam_dir / "data" / name, _nanoseconds(ts, cam_dir / "data.csv", k) * 1e-9)
        for k, (ts, name) in enumerate(rows, 1)
    )
    _same_size(camera, [frames[0].path])
    imu = None
    if (mav / "imu0" / "data.csv").is_file():
        imu_csv = mav / "imu0" / "data.csv"
        try:
            data = np.array(_read_csv(imu_csv, 7), dtype=np.float64).reshape(-1, 7)
        except ValueError as exc:
            raise DatasetError(f"{imu_csv}: IMU samples are not numbers: {exc}") from exc
        if not np.all(np.isfinite(data)):
            raise DatasetError(f"{imu_csv}: non-finite IMU values")
        imu = ImuSamples(data[:, 0] * 1e-9, data[:, 1:4], data[:, 4:7])
    return Scene(
        root,
        "euroc",
        camera,
        frames,
        imu=imu,
        T_body_from_cam=T_BS,
        provenance={"source": "EuRoC MAV", "camera": "cam0"},
    )


def read_folder(root: Path, camera: Camera | None = None) -> Scene:
    """A plain folder of images, in file-name order; the camera must be given."""
    images = _images_in(root)
    if not images:
        raise DatasetError(f"no images in {root}")
    if camera is None:
        if (root / "camera.yaml").is_file():
            camera = _read_camera(root / "camera.yaml")
        else:
            raise DatasetError(
                f"{root} is a plain image folder without camera.yaml: give a camera (the "
                "camera option, a camera YAML file)"
            )
    _same_size(camera, images)
    return Scene(root, "folder", camera, tuple(Frame(p.name, p) for p in images))


def _read_camera(path: Path, image_size: tuple[int, int] | None = None) -> Camera:
    try:
        return read_camera(path, image_size)
    except CalibrationError as exc:
        raise DatasetError(str(exc)) from exc


def _camera_for(path: Path, root: Path) -> Camera:
    """A camera file given for the scene at ``root`` (a folder or a video). A file that records
    no image size (OpenCV's stereo sample, KITTI's calib.txt) takes the size of the scene's
    first image; the readers then hold every frame to it."""
    try:
        return read_camera(path)
    except ImageSizeUnknown as exc:
        size = _first_image_size(root)
        if size is None:
            raise DatasetError(f"{exc} (and {root} has no readable image to take it from)") from exc
        return _read_camera(path, size)
    except CalibrationError as exc:
        raise DatasetError(str(exc)) from exc


def _first_image_size(root: Path) -> tuple[int, int] | None:
    """(w, h) of a video's frames, or of the first image in ``root`` or, failing that, in its
    sub-folders in name order; None when there is none."""
    if root.is_file():
        cap = cv2.VideoCapture(str(root), cv2.CAP_FFMPEG)
        try:
            w = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
            h = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        finally:
            cap.release()
        return (w, h) if w > 0 and h > 0 else None
    for folder in (root, *sorted(p for p in root.rglob("*") if p.is_dir())):
        for path in images_in(folder):
            try:
                return image_size(path)
            except DatasetError:
                continue  # an undecodable file: the reader reports it
    return None


def read_quadavoid(root: Path, camera: Camera | None = None) -> Scene:
    """The project's own normalized layout (written by ``quadavoid dataset import``/``synth``)."""
    meta_path = root / "scene.json"
    try:
        meta = json.loads(meta_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise DatasetError(f"cannot read {meta_path}: {exc}") from exc
    if not isinstance(meta, dict):
        raise DatasetError(f"{meta_path}: expected a JSON object, got {type(meta).__name__}")
    version = meta.get("format_version")
    if version != SCENE_FORMAT_VERSION:
        raise DatasetError(
            f"{meta_path}: format_version {version!r}, this quadavoid reads {SCENE_FORMAT_VERSION}"
        )
    camera = camera or _read_camera(root / meta.get("camera", "camera.yaml"))
    frames = []
    if not isinstance(meta.get("frames", []), list):
        raise DatasetError(f"{meta_path}: frames must be a list")
    for i, f in enumerate(meta.get("frames", [])):
        try:
            pose = (
                None
                if f.get("T_world_from_cam") is None
                else np.asarray(f["T_world_from_cam"], float)
            )
            if pose is not None and (pose.shape != (4, 4) or not np.all(np.isfinite(pose))):
                raise DatasetError(f"{meta_path}: frame {i} has a bad pose")
            cam = None if f.get("camera") is None else Camera.from_dict(f["camera"])
            ts = f.get("timestamp")
            if ts is not None and not (
                isinstance(ts, int | float) and not isinstance(ts, bool) and np.isfinite(ts)
            ):
                raise DatasetError(f"{meta_path}: frame {i}: timestamp must be seconds, got {ts!r}")
            frames.append(
                Frame(
                    Path(f["image"]).name,
                    root / f["image"],
                    f.get("timestamp"),
                    pose,
                    cam,
                    None if f.get("depth") is None else root / f["depth"],
                )
            )
        except (AttributeError, KeyError, TypeError, ValueError, CalibrationError) as exc:
            raise DatasetError(f"{meta_path}: frame {i} is malformed: {exc}") from exc
    if not frames:
        raise DatasetError(f"{meta_path} lists no frames")
    points = None
    try:
        if meta.get("points"):
            points = np.load(root / meta["points"])
            if points.ndim != 2 or points.shape[1] != 3 or not np.all(np.isfinite(points)):
                raise DatasetError(f"{root / meta['points']}: points must be (M, 3) finite")
        imu = None
        if meta.get("imu"):
            with np.load(root / meta["imu"]) as d:
                imu = ImuSamples(d["t"], d["gyro"], d["accel"], d["T_body_from_imu"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise DatasetError(f"{meta_path}: cannot read its points or IMU file: {exc}") from exc
    T_bc = meta.get("T_body_from_cam")
    if T_bc is not None:
        try:
            T_bc = np.asarray(T_bc, dtype=np.float64)
        except (TypeError, ValueError):
            T_bc = np.zeros(0)
        if T_bc.shape != (4, 4) or not np.all(np.isfinite(T_bc)):
            raise DatasetError(f"{meta_path}: T_body_from_cam must be a finite 4x4 matrix")
    try:
        obstacles = tuple(
            Obstacle(
                o["name"], o["kind"], np.asarray(o["footprint"], float), o["z_min"], o["z_max"]
            )
            for o in meta.get("obstacles", [])
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise DatasetError(f"{meta_path}: malformed obstacle: {exc}") from exc
    return Scene(
        root,
        "quadavoid",
        camera,
        tuple(frames),
        imu=imu,
        points_in_world=points,
        T_body_from_cam=T_bc,
        metric=bool(meta.get("metric", True)),
        obstacles=obstacles,
        provenance=meta.get("provenance", {}),
    )


READERS: dict[str, Callable[[Path, Camera | None], Scene]] = {
    "quadavoid": read_quadavoid,
    "kitti": read_kitti,
    "middlebury": read_middlebury,
    "vgg": read_vgg,
    "euroc": read_euroc,
    "folder": read_folder,
}


def detect_format(root: Path) -> str:
    """Which reader understands ``root``, by the files only that layout has."""
    if (root / "scene.json").is_file():
        return "quadavoid"
    if (root / "calib.txt").is_file() and (root / "image_0").is_dir():
        return "kitti"
    if any(root.glob("*_par.txt")):
        return "middlebury"
    if (root / "2D").is_dir() and any((root / "2D").glob("*.P")):
        return "vgg"
    if (root / "mav0" / "cam0").is_dir() or ((root / "cam0" / "data.csv").is_file()):
        return "euroc"
    if any(is_image_file(p) for p in root.iterdir()):
        return "folder"
    raise DatasetError(f"{root}: no known dataset layout ({', '.join(READERS)}) and no images")


def load_scene(
    path: str | os.PathLike[str],
    format: str | None = None,
    camera: Camera | str | os.PathLike[str] | None = None,
    video: VideoFrames | None = None,
) -> Scene:
    """Read the scene at ``path``, auto-detecting its layout unless ``format`` names one.

    Args:
        path: the dataset's folder, or a video file.
        format: one of ``READERS`` to force a reader.
        camera: a Camera or a camera file (any format ``quadavoid.calib.read_camera`` reads)
            that replaces the dataset's own calibration
            (required for a plain image folder without ``camera.yaml``).
        video: which frames (start, end, every) make the scene, of a video file (``path`` a
            file OpenCV's FFmpeg backend reads) or of a folder's frames; None: all of them.
    Raises:
        DatasetError: missing or empty folder, unknown layout, unreadable video, unreadable
            calibration, pose files of the wrong length or with non-finite values, mismatched
            image sizes.
    """
    root = Path(path)
    if not root.exists():
        raise DatasetError(f"scene folder not found: {root}")
    cam = _camera_for(Path(camera), root) if isinstance(camera, str | os.PathLike) else camera
    if not root.is_dir():
        if format not in (None, "video"):
            raise DatasetError(f"{root} is not a folder (format {format} reads folders)")
        return read_video(root, cam, video)
    if not any(root.iterdir()):
        raise DatasetError(f"scene folder {root} is empty")
    if format is None:
        format = detect_format(root)
    if format not in READERS:
        raise DatasetError(f"unknown format {format!r}; known formats: {', '.join(READERS)}")
    scene = READERS[format](root, cam)
    if video is None or video.is_default:
        return scene
    chosen = scene.frames[video.start : video.end : video.every]
    if not chosen:
        raise DatasetError(
            f"{root} has {len(scene)} frames; start {video.start}, end {video.end}, every "
            f"{video.every} chose none"
        )
    return dataclasses.replace(scene, frames=chosen)
