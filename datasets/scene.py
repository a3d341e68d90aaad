"""The scene model: the one way every stage reads images, cameras and ground truth.

A :class:`Scene` is an ordered list of frames (images read lazily), the camera that took them,
and what is known about them: ``T_world_from_cam`` poses (4×4, metres where the source is metric),
timestamps (s), IMU samples, 3-D points, and where the data came from. Every reader converts its
source's conventions into these, so nothing downstream knows about KITTI or EuRoC.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadavoid.calib import Camera, ImageError, read_image
from quadavoid.errors import QuadavoidError


class DatasetError(QuadavoidError):
    """A scene cannot be found, read, recognised or written."""


@dataclass(frozen=True)
class ImuSamples:
    """IMU readings in the IMU's own frame: t (N,) s, gyro (N, 3) rad/s, accel (N, 3) m/s²."""

    t: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    T_body_from_imu: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass(frozen=True)
class Frame:
    """One image of a scene."""

    name: str  # file name, unique within the scene
    path: Path  # where the image is
    timestamp: float | None = None  # seconds
    T_world_from_cam: np.ndarray | None = None  # (4, 4) ground-truth pose, if known
    camera: Camera | None = None  # only where a frame's intrinsics differ from the scene's
    depth_path: Path | None = None  # synthetic scenes: true depth (z along the axis) per pixel


@dataclass(frozen=True)
class Scene:
    """An ordered image sequence with its camera and ground truth."""

    root: Path
    format: str  # which reader made it (kitti, middlebury, vgg, euroc, folder, quadavoid)
    camera: Camera
    frames: tuple[Frame, ...]
    imu: ImuSamples | None = None
    points_in_world: np.ndarray | None = None  # (M, 3) known 3-D points (VGG, synthetic)
    T_body_from_cam: np.ndarray | None = None  # (4, 4) camera mount, where the source gives it
    metric: bool = True  # poses and points in metres (False: known up to a similarity)
    obstacles: tuple[Any, ...] = ()  # synthetic scenes: world.Obstacle true geometry
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.frames:
            raise DatasetError(f"{self.root}: the scene has no frames")
        names = [f.name for f in self.frames]
        if len(set(names)) != len(names):
            raise DatasetError(f"{self.root}: frame names are not unique")

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def names(self) -> list[str]:
        return [f.name for f in self.frames]

    @property
    def has_poses(self) -> bool:
        return all(f.T_world_from_cam is not None for f in self.frames)

    @property
    def poses(self) -> np.ndarray | None:
        """(N, 4, 4) ``T_world_from_cam`` of every frame, or None if any is unknown."""
        if not self.has_poses:
            return None
        return np.stack([f.T_world_from_cam for f in self.frames])  # type: ignore[misc]

    @property
    def timestamps(self) -> np.ndarray | None:
        """(N,) seconds, or None if any is unknown."""
        if any(f.timestamp is None for f in self.frames):
            return None
        return np.array([f.timestamp for f in self.frames], dtype=np.float64)

    def relative_pose(self, i: int, j: int) -> tuple[np.ndarray, np.ndarray]:
        """Ground-truth (R, t) of camera j from camera i: x_j = R x_i + t.

        ``T_cam_j_from_cam_i = inv(T_world_from_cam_j) · T_world_from_cam_i`` (a general inverse:
        the poses of KITTI and Middlebury are orthonormal to their 7 printed digits only).
        Raises DatasetError when the scene has no poses.
        """
        a, b = self.frames[i].T_world_from_cam, self.frames[j].T_world_from_cam
        if a is None or b is None:
            raise DatasetError(f"{self.root}: frames {i} and {j} have no ground-truth pose")
        T = np.linalg.inv(b) @ a
        return T[:3, :3], T[:3, 3]

    def camera_of(self, i: int) -> Camera:
        """The camera of frame ``i`` (its own where it has one, else the scene's)."""
        return self.frames[i].camera or self.camera

    def image(self, i: int) -> np.ndarray:
        """Frame ``i`` as an 8-bit grayscale image (H, W), read now."""
        return read_frame(self.frames[i].path)

    def image_bgr(self, i: int) -> np.ndarray:
        """Frame ``i`` as an 8-bit BGR image (H, W, 3), read now."""
        return read_frame(self.frames[i].path, color=True)

    def depth(self, i: int) -> np.ndarray | None:
        """True depth (H, W) float32 metres of frame ``i`` (synthetic scenes), inf where empty."""
        path = self.frames[i].depth_path
        if path is None:
            return None
        with np.load(path) as data:
            return data["depth"]

    def summary(self) -> dict[str, Any]:
        """What the scene holds, JSON-ready (``quadavoid dataset info``)."""
        ts = self.timestamps
        poses = self.poses
        return {
            "root": str(self.root),
            "format": self.format,
            "frames": len(self),
            "first": self.frames[0].name,
            "last": self.frames[-1].name,
            "camera": self.camera.to_dict(),
            "per_frame_cameras": any(f.camera is not None for f in self.frames),
            "poses": poses is not None,
            "metric": self.metric,
            "path_length": None
            if poses is None
            else float(np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1).sum()),
            "duration_s": None if ts is None else float(ts[-1] - ts[0]),
            "imu_samples": 0 if self.imu is None else len(self.imu),
            "points": 0 if self.points_in_world is None else len(self.points_in_world),
            "obstacles": [o.name for o in self.obstacles],
            "depth_maps": all(f.depth_path is not None for f in self.frames),
            "provenance": self.provenance,
        }


def read_frame(path: Path, *, color: bool = False) -> np.ndarray:
    """A frame's image file as 8-bit gray (or BGR), or a DatasetError naming the file."""
    try:
        return read_image(path, color=color)
    except ImageError as exc:
        raise DatasetError(f"frame {exc}") from exc


def image_size(path: Path) -> tuple[int, int]:
    """(width, height) of an image file."""
    h, w = read_frame(path).shape
    return w, h
