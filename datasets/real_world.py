"""Real captured scenes as worlds to fly through: the points reconstructed from two real frames.

The pair (I, J) of a scene that :func:`quadavoid.datasets.load_scene` reads is reconstructed by
``recon`` (SIFT, the eight-point algorithm in RANSAC, pose, Eq. 4); the metric scale comes from
the scene's ground truth (the distance between the two camera centres) or from ``baseline_m``.
The vehicle is placed where camera I was, through the mount of Eq. 6: the camera is taken as
level at capture (true of KITTI's car-mounted camera, not of every dataset), so body attitude is
(0, 0, 0) and the points go to the base frame by Eq. 6. The goal lies ``goal_distance_m`` ahead
along the optical axis (or is given). The reconstructed cloud is the obstacle: collisions are
judged against its points (the only geometry known), and points vision projects them into the
camera (field of view and noise; no occlusion, since a cloud has no surfaces).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quadavoid.calib import Camera
from quadavoid.datasets.scene import DatasetError
from quadavoid.datasets.world import CameraPath, Obstacle, Quad, SurfacePoints
from quadavoid.errors import OptionsError
from quadavoid.frames import base_from_cam, points_in_base_from_cam

FLIGHT_HEIGHT_M = 3.0  # where camera I is put in the base frame: the altitude of the paper's A
LEVEL = np.zeros(3)  # body attitude (φ, θ, ψ) at capture: the camera is taken as level


@dataclass(frozen=True)
class CloudWorld:
    """A world whose only geometry is a point cloud (a :class:`~quadavoid.datasets.World`)."""

    name: str
    description: str
    camera: Camera
    path: CameraPath
    cloud: np.ndarray  # (N, 3) base frame, metres
    source: str
    info: dict[str, Any] = field(default_factory=dict)
    tree: Any = field(init=False, repr=False, compare=False)  # KD-tree of the cloud

    obstacles: tuple[Obstacle, ...] = field(default=(), init=False)  # the cloud is the obstacle
    quads: tuple[Quad, ...] = field(default=(), init=False)  # no faces: it cannot be rendered
    collision_model = "the reconstructed cloud (the only geometry of a real scene)"

    def __post_init__(self) -> None:
        from scipy.spatial import cKDTree

        cloud = np.asarray(self.cloud, dtype=np.float64).reshape(-1, 3)
        object.__setattr__(self, "cloud", cloud)
        object.__setattr__(self, "tree", cKDTree(cloud))

    def flight_metrics(self, positions: np.ndarray, dt: float) -> dict[str, Any]:
        """What flight.json adds for this world: how sure the pair's pose was."""
        return {
            k: self.info[k]
            for k in ("pose_status", "pose_confidence", "pose_reason")
            if k in self.info
        }

    @property
    def has_geometry(self) -> bool:
        return len(self.cloud) > 0

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Distance (N,) from points to the nearest cloud point (inf for an empty cloud)."""
        pts = np.atleast_2d(points)
        if not self.has_geometry:
            return np.full(len(pts), np.inf)
        d, _ = self.tree.query(pts)
        return d

    def surface_points(self, density: float, rng: np.random.Generator) -> SurfacePoints:
        """The reconstructed points themselves (``density`` and ``rng`` are not needed)."""
        return SurfacePoints(self.cloud, None)


def real_world(
    path: str | os.PathLike[str],
    frames: tuple[int, int] = (0, 1),
    *,
    baseline_m: float | None = None,
    goal_distance_m: float = 20.0,
    goal: tuple[float, float, float] | None = None,
    camera: Camera | str | os.PathLike[str] | None = None,
    video: Any = None,
) -> CloudWorld:
    """Reconstruct frames (I, J) of a real scene into a :class:`CloudWorld` to fly through.

    Args:
        path: a scene folder :func:`~quadavoid.datasets.load_scene` reads.
        frames: (I, J), the pair to reconstruct; the vehicle starts where camera I was.
        baseline_m: metres between the two cameras; None takes it from metric ground truth.
        goal_distance_m: the goal lies this far ahead along camera I's optical axis ...
        goal: ... unless given, (x, y, z) in the base frame (camera I is at (0, 0, 3)).
        camera: overrides the scene's camera (a Camera or a camera file).
        video: a video scene's frame choice (``datasets.video.VideoFrames``); frames (I, J)
            count the chosen frames.
    Raises:
        OptionsError: a malformed argument (the field is named).
        DatasetError: the scene cannot serve (frames out of range, no metric poses, the pair
            does not reconstruct).
    """
    from quadavoid.datasets.readers import load_scene
    from quadavoid.recon import ReconstructionError, extract_features, reconstruct_pair

    check_real_inputs(frames, baseline_m, goal_distance_m, goal)
    i, j = int(frames[0]), int(frames[1])
    scene = load_scene(path, camera=camera, video=video)
    n = len(scene)
    if not (i < n and j < n):
        raise DatasetError(f"frames ({i}, {j}): the scene has frames 0..{n - 1}")
    cam = scene.camera_of(i)
    if scene.camera_of(j) != cam:
        raise DatasetError(f"frames {i} and {j} have different cameras")
    if baseline_m is None:
        if scene.poses is None or not scene.metric:
            raise DatasetError("the scene has no metric ground-truth poses: give baseline_m")
        baseline_m = float(np.linalg.norm(scene.poses[j][:3, 3] - scene.poses[i][:3, 3]))
        if not baseline_m > 0:
            raise DatasetError(f"frames {i} and {j} were taken at the same place")
    try:
        _, result = reconstruct_pair(
            extract_features(scene.image(i)), extract_features(scene.image(j)), cam
        )
    except ReconstructionError as exc:
        raise DatasetError(f"frames ({i}, {j}) do not reconstruct: {exc}") from exc
    # An uncertain pose (recon.confidence) is flown, not refused: the first pair of a drive
    # is often uncertain only because a homography explains most matches (the road ahead),
    # which weakens the translation direction, not the rotation. flight.json says so
    # (pose_status, pose_confidence, pose_reason), so a result on such a cloud is never
    # mistaken for one on a certain pose.
    if not result.has_pose:
        raise DatasetError(f"frames ({i}, {j}) do not reconstruct: {result.reason}")
    X1 = result.points_in_cam1 * (baseline_m / np.linalg.norm(result.t_cam2_from_cam1))
    start = np.array([0.0, 0.0, FLIGHT_HEIGHT_M])
    cloud = points_in_base_from_cam(X1, LEVEL, start)  # Eq. 6 at camera I
    axis = base_from_cam(LEVEL)[:, 2]  # camera I's optical axis in the base frame
    end = start + goal_distance_m * axis if goal is None else np.asarray(goal, dtype=np.float64)
    return CloudWorld(
        name=f"{scene.root.name}[{i}:{j}]",
        description=f"{len(cloud)} points reconstructed from frames {i}:{j} of {scene.root}",
        camera=cam,
        path=CameraPath(start, end, 2, 0.0),
        cloud=cloud,
        source=str(scene.root),
        info={
            "frames": [i, j],
            "baseline_m": baseline_m,
            "points": len(cloud),
            "inliers": int(result.inlier_mask.sum()),
            "pose_status": result.status,
            "pose_confidence": None
            if result.assessment is None
            else float(result.assessment.confidence),
            "pose_reason": result.reason,
        },
    )


def check_real_inputs(
    frames: tuple[int, int],
    baseline_m: float | None,
    goal_distance_m: float,
    goal: tuple[float, float, float] | None,
) -> None:
    """Raise :class:`OptionsError` naming the field unless :func:`real_world`'s arguments are
    well formed (what the scene itself must satisfy is checked once it is read)."""
    if (
        not isinstance(frames, tuple | list)
        or len(frames) != 2
        or not all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in frames)
    ):
        raise OptionsError("frames", f"must be two frame indices (I, J), got {frames!r}")
    i, j = int(frames[0]), int(frames[1])
    if i < 0 or j < 0 or i == j:
        raise OptionsError("frames", f"must be two different indices ≥ 0, got ({i}, {j})")
    if baseline_m is not None and not (_is_number(baseline_m) and baseline_m > 0):
        raise OptionsError("baseline_m", f"must be finite and > 0, got {baseline_m!r}")
    if not (_is_number(goal_distance_m) and goal_distance_m > 0):
        raise OptionsError("goal_distance_m", f"must be finite and > 0, got {goal_distance_m!r}")
    if goal is not None:
        end = np.asarray(goal, dtype=np.float64) if _numbers(goal) else np.zeros(0)
        if end.shape != (3,) or not np.all(np.isfinite(end)):
            raise OptionsError("goal", f"must be 3 finite numbers (x, y, z), got {goal!r}")
        if math.hypot(end[0], end[1]) < 1e-6:  # the start is (0, 0, FLIGHT_HEIGHT_M)
            raise OptionsError("goal", f"must lie away from the start (0, 0), got {goal!r}")


def _is_number(v: object) -> bool:
    real = isinstance(v, int | float | np.floating | np.integer) and not isinstance(v, bool)
    return real and math.isfinite(v)


def _numbers(values: object) -> bool:
    return isinstance(values, tuple | list) and all(_is_number(v) for v in values)
