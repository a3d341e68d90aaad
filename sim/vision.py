"""Vision in the loop (the C → S blocks of Fig. 9): what the vehicle's camera tells it.

Three sources of obstacle points in the base frame behind one interface
(:class:`VisionSource`: ``observe(t, state) -> VisionFrame``), chosen by name from :data:`VISION`.
Oracle and points vision ask the world (:class:`quadavoid.datasets.World`) for its surface
points, render vision draws its quads:

* :class:`OracleVision` — the true obstacle surfaces (an upper bound: no noise, no field of view);
* :class:`PointsVision` — the obstacles' 3-D keypoints projected into the real camera (field of
  view, occlusion by obstacle faces, pixel noise, dropout), matched between consecutive frames
  and triangulated with the paper's Eq. 4 from the *odometry's* relative pose, then taken to the
  base frame with Eq. 6 — the reconstruction without images, for fast campaigns;
* :class:`RenderVision` — the world rendered from the true pose through the mount of Eq. 6,
  then the whole of ``recon``: SIFT, matching, eight-point/RANSAC, pose, Eq. 4, Eq. 6, with the
  metric scale from the odometry's baseline.

The odometry is simulated: the true pose with seeded noise (:class:`Odometry`), never the truth
itself. Every source is deterministic for a seed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from quadavoid.calib import Camera
from quadavoid.datasets.world import Obstacle, World
from quadavoid.errors import OptionsError
from quadavoid.frames import (
    invert_pose,
    points_in_base_from_cam,
    pose_matrix,
    rotation_from_euler,
    world_from_cam,
)
from quadavoid.recon.pose import projection_from_KRt, triangulate_linear
from quadavoid.sim.params import SimulationError


@dataclass(frozen=True)
class VisionFrame:
    """What one camera frame yields."""

    t: float
    points_in_base: np.ndarray  # (N, 3) obstacle points, earth frame, metres
    ok: bool  # False: no usable estimate this frame (too few matches, no parallax, …)
    reason: str = ""  # why not ok
    pixels: np.ndarray | None = None  # (M, 2) keypoints seen in the image, for display
    image: np.ndarray | None = None  # the rendered image (render vision only)
    T_world_from_cam: np.ndarray | None = None  # (4, 4) the odometry's camera pose estimate


def body_pose(state: np.ndarray) -> np.ndarray:
    """``T_world_from_body`` (4, 4) of a simulator state (16,)."""
    return pose_matrix(rotation_from_euler(*state[6:9]), state[0:3])


@dataclass
class Odometry:
    """A drifting pose estimate: the truth plus a seeded random walk (IMU/odometry stand-in).

    Each frame adds position noise proportional to the distance flown (``position_frac``) plus a
    floor (``position_floor``), and attitude noise; the estimate therefore drifts like real
    odometry. Triangulation uses the *relative* pose between consecutive estimates.
    """

    rng: np.random.Generator
    position_frac: float = 0.01  # σ of the position error added per frame, fraction of the step
    position_floor: float = 0.002  # m, σ floor per frame
    # rad per frame, per axis. A MEMS gyro's angle random walk (~0.2°/√h) integrates to
    # 0.001° per 0.1 s; 0.02° also covers bias and vibration. At 0.1° per frame the relative
    # rotation between frames 1 m apart is off by ~0.3°: 2 px at f = 400 px, which swamps the
    # parallax of points near the flight axis (1 m depth errors at 8 m, measured).
    attitude_sigma: float = np.radians(0.02)
    _drift_p: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _drift_a: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _last_true: np.ndarray | None = None

    def update(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(attitude (3,), position (3,)) estimated for the current true ``state``."""
        p = state[0:3]
        step = 0.0 if self._last_true is None else float(np.linalg.norm(p - self._last_true))
        self._last_true = p.copy()
        sigma = self.position_floor + self.position_frac * step
        self._drift_p = self._drift_p + self.rng.normal(0.0, sigma, 3)
        self._drift_a = self._drift_a + self.rng.normal(0.0, self.attitude_sigma, 3)
        return state[6:9] + self._drift_a, p + self._drift_p


def segment_hits_prism(
    start: np.ndarray, ends: np.ndarray, ob: Obstacle, shrink: float = 1e-3
) -> np.ndarray:
    """(M,) whether the segments start → ends[i] pass through the solid prism ``ob``.

    Cyrus–Beck clipping against the prism's half-spaces (one per footprint edge, plus the floor
    and roof); the last ``shrink`` metres of each segment are left out so that a point on the
    prism's own surface does not occlude itself.
    """
    d = ends - start  # (M, 3)
    length = np.linalg.norm(d, axis=1)
    s_max = np.clip(1.0 - shrink / np.maximum(length, 1e-12), 0.0, 1.0)
    enter = np.zeros(len(ends))
    leave = s_max.copy()
    foot = ob.footprint
    planes = []
    for k in range(len(foot)):
        a, b = foot[k], foot[(k + 1) % len(foot)]
        e = b - a
        n = np.array([e[1], -e[0], 0.0])
        planes.append((n, float(n[:2] @ a)))  # inside: n·x ≤ c
    planes.append((np.array([0.0, 0.0, 1.0]), ob.z_max))
    planes.append((np.array([0.0, 0.0, -1.0]), -ob.z_min))
    for n, c in planes:
        num = c - n @ start  # (scalar) > 0 when the start is inside this half-space
        den = d @ n  # (M,)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = num / den
        entering = den < 0
        leaving = den > 0
        parallel_out = (den == 0) & (num < 0)
        enter = np.where(entering, np.maximum(enter, s), enter)
        leave = np.where(leaving, np.minimum(leave, s), leave)
        leave = np.where(parallel_out, -1.0, leave)
    return enter < leave


def in_view(
    points: np.ndarray, T_world_from_cam: np.ndarray, camera: Camera, min_depth: float = 0.2
) -> tuple[np.ndarray, np.ndarray]:
    """The field of view: which points (N, 3) lie in front of the lens (depth > ``min_depth``)
    and project inside the image, and their distorted pixels (N, 2) (NaN where behind)."""
    T_cw = invert_pose(T_world_from_cam)
    pc = points @ T_cw[:3, :3].T + T_cw[:3, 3]  # camera frame
    seen = pc[:, 2] > min_depth
    pixels = np.full((len(points), 2), np.nan)
    if seen.any():
        pixels[seen] = camera.project(pc[seen])
        u, v = pixels[:, 0], pixels[:, 1]
        with np.errstate(invalid="ignore"):
            seen &= (u >= 0) & (u <= camera.width - 1) & (v >= 0) & (v <= camera.height - 1)
    return seen, pixels


def visible(
    points: np.ndarray,
    normals: np.ndarray | None,
    T_world_from_cam: np.ndarray,
    camera: Camera,
    obstacles: tuple[Obstacle, ...],
    min_depth: float = 0.2,
) -> tuple[np.ndarray, np.ndarray]:
    """Which keypoints the camera sees, and their distorted pixels (M, 2).

    A point is seen when it is in the field of view (:func:`in_view`), its face turns towards
    the camera (where ``normals`` are known), and no obstacle (its own included) stands between
    it and the lens.
    """
    centre = T_world_from_cam[:3, 3]
    seen, pixels = in_view(points, T_world_from_cam, camera, min_depth)
    if normals is not None:  # points on faces: only faces turned towards the camera are seen
        seen &= np.einsum("ij,ij->i", normals, centre - points) > 0
    idx = np.flatnonzero(seen)
    for ob in obstacles:
        if idx.size == 0:
            break
        blocked = segment_hits_prism(centre, points[idx], ob)
        seen[idx[blocked]] = False
        idx = idx[~blocked]
    return seen, pixels


class OracleVision:
    """The true obstacle surfaces, densely sampled: what perfect vision would report."""

    name = "oracle"
    accumulates = False  # every frame is the whole truth: nothing to remember

    def __init__(self, world: World, density: float = 8.0, seed: int = 0):
        self.points = world.surface_points(density, np.random.default_rng(seed)).points

    def observe(self, t: float, state: np.ndarray) -> VisionFrame:
        return VisionFrame(t, self.points, True)


class PointsVision:
    """Keypoints projected into the camera, matched frame to frame, triangulated by Eq. 4."""

    name = "points"
    accumulates = True  # each frame sees part of the obstacles: keep recent frames together

    def __init__(
        self,
        world: World,
        seed: int = 0,
        density: float = 6.0,  # keypoints per m² of obstacle face (SIFT finds ~this on texture)
        pixel_sigma: float = 0.5,  # px, detection noise per frame
        dropout: float = 0.2,  # fraction of visible keypoints not detected in a frame
        # Fewest matched (then well-triangulated) keypoints that make a frame an estimate. The
        # pose comes from the odometry, not from the matches, so the eight-point minimum does
        # not apply; a thin pole shows only 3–7 keypoints inside the altitude slab, and a floor
        # of 8 dropped exactly those frames (3 of the 200 seed-0 collisions). The zone's
        # clustering (4 points within 1 m over the remembered frames) still rejects strays.
        min_points: int = 3,
        min_baseline: float = 1.0,  # m back to the keyframe (see RenderVision for why)
        min_angle_deg: float = 1.0,  # ray angle below which a point's depth is dropped
        odometry: Odometry | None = None,
    ):
        self.world = world
        self.camera = world.camera
        self.rng = np.random.default_rng(seed)
        surface = world.surface_points(density, self.rng)  # a real scene: its cloud
        self.points, self.normals = surface.points, surface.normals
        self.pixel_sigma = pixel_sigma
        self.dropout = dropout
        self.min_points = min_points
        self.min_baseline = min_baseline
        self.min_angle = np.radians(min_angle_deg)
        self.odometry = odometry or Odometry(np.random.default_rng(seed + 1))
        self._history: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

    def observe(self, t: float, state: np.ndarray) -> VisionFrame:
        attitude_est, position_est = self.odometry.update(state)
        T_true = world_from_cam(body_pose(state))
        seen, pixels = visible(self.points, self.normals, T_true, self.camera, self.world.obstacles)
        seen &= self.rng.random(len(seen)) >= self.dropout
        noisy = pixels + self.rng.normal(0.0, self.pixel_sigma, pixels.shape)
        T_est = world_from_cam(pose_matrix(rotation_from_euler(*attitude_est), position_est))
        key = _keyframe(self._history, position_est, self.min_baseline)
        self._history.append((seen, noisy, T_est, attitude_est, position_est))
        _trim(self._history, position_est, self.min_baseline)
        shown = noisy[seen]
        if key is None:
            return VisionFrame(
                t, np.zeros((0, 3)), False, "no keyframe far enough back", shown, None, T_est
            )
        seen0, pix0, T0_est, att0, _ = key
        both = np.flatnonzero(seen & seen0)
        if both.size == 0:
            # No obstacle keypoint in view: a valid observation of a clear path.
            return VisionFrame(t, np.zeros((0, 3)), True, "", shown, None, T_est)
        if both.size < self.min_points:
            return VisionFrame(
                t, np.zeros((0, 3)), False, f"{both.size} matches", shown, None, T_est
            )
        # Camera 1 = the keyframe: x2 = R x1 + t from the odometry's two pose estimates.
        T21 = invert_pose(T_est) @ T0_est
        cam = self.camera
        x1 = cam.undistort_pixels(pix0[both])
        x2 = cam.undistort_pixels(noisy[both])
        M1 = projection_from_KRt(cam.K, np.eye(3), np.zeros(3))
        M2 = projection_from_KRt(cam.K, T21[:3, :3], T21[:3, 3])
        X1 = triangulate_linear(M1, M2, x1, x2)  # Eq. 4, camera-1 frame
        z2 = X1 @ T21[2, :3] + T21[2, 3]
        # Ray angle at the point: below min_angle its depth says nothing (see RenderVision).
        c2 = -T21[:3, :3].T @ T21[:3, 3]  # camera 2's centre in camera 1
        r1 = X1 / np.linalg.norm(X1, axis=1, keepdims=True)
        r2 = X1 - c2
        r2 /= np.linalg.norm(r2, axis=1, keepdims=True)
        angle = np.arccos(np.clip(np.sum(r1 * r2, axis=1), -1.0, 1.0))
        keep = (X1[:, 2] > 0.2) & (z2 > 0.2) & (X1[:, 2] < 40.0) & (angle >= self.min_angle)
        if keep.sum() < self.min_points:
            return VisionFrame(
                t, np.zeros((0, 3)), False, "too few well-triangulated points", shown, None, T_est
            )
        pts = points_in_base_from_cam(X1[keep], att0, T0_est[:3, 3])  # Eq. 6
        return VisionFrame(t, pts, True, "", shown, None, T_est)


def _keyframe(history: list, position: np.ndarray, min_baseline: float):
    """The most recent earlier frame at least ``min_baseline`` behind ``position``, or None."""
    for entry in reversed(history):
        if np.linalg.norm(position - entry[-1]) >= min_baseline:
            return entry
    return None


def _trim(history: list, position: np.ndarray, min_baseline: float) -> None:
    """Drop frames that no later keyframe search can pick (keep one past the baseline)."""
    while len(history) > 2 and np.linalg.norm(position - history[1][-1]) >= min_baseline:
        history.pop(0)


class RenderVision:
    """Rendered frames through the full reconstruction pipeline of ``recon``.

    Each new frame is paired with the most recent earlier frame at least ``min_baseline_m``
    behind it by the odometry (a keyframe), not simply the previous one: flying forward at
    1.5 m/s and 10 Hz, consecutive frames are 0.15 m apart, and a point 10 m ahead and 1 m off
    the flight line is then seen under 0.08° — its depth would be noise. Features are computed
    once per frame and reused by every pair the frame is in.
    """

    name = "render"
    accumulates = True

    def __init__(
        self,
        world: World,
        seed: int = 0,
        odometry: Odometry | None = None,
        method: str = "refined",
        min_baseline_m: float = 0.6,
        max_range_m: float = 25.0,
        drop_uncertain: bool = True,
    ):
        from quadavoid.datasets.render import Renderer, RenderOptions
        from quadavoid.recon import FeatureOptions, TwoViewOptions

        if not world.quads:
            raise SimulationError(
                f"render vision needs a world with faces to draw; {world.name} has none "
                "(a real scene's cloud): use points or oracle vision"
            )
        self.world = world
        self.camera = world.camera
        self.renderer = Renderer(world)
        self.render_options = RenderOptions()
        self.rng = np.random.default_rng(seed)
        self.odometry = odometry or Odometry(np.random.default_rng(seed + 1))
        self.feature_options = FeatureOptions()
        # 0.5° keeps points whose depth is known to ~10 % at 0.5 px noise and f = 400 px.
        self.two_view = TwoViewOptions(method=method, min_tri_angle_deg=0.5)
        self.min_baseline_m = min_baseline_m
        self.max_range_m = max_range_m
        # A pose whose status is "uncertain" (recon.confidence) gives no points: its depths
        # would carry its rotation error into the obstacle zone. False keeps them (the
        # behaviour before poses carried a confidence), for comparison.
        self.drop_uncertain = drop_uncertain
        self._history: list[tuple[Any, np.ndarray, np.ndarray]] = []

    def observe(self, t: float, state: np.ndarray) -> VisionFrame:
        from quadavoid.recon import ReconstructionError, extract_features, reconstruct_pair

        attitude_est, position_est = self.odometry.update(state)
        image = self.renderer.render(
            world_from_cam(body_pose(state)), self.render_options, self.rng
        ).image
        feats = extract_features(image, self.feature_options)
        T_est = world_from_cam(pose_matrix(rotation_from_euler(*attitude_est), position_est))
        key = _keyframe(self._history, position_est, self.min_baseline_m)
        self._history.append((feats, attitude_est, position_est))
        _trim(self._history, position_est, self.min_baseline_m)
        if key is None:
            return VisionFrame(
                t,
                np.zeros((0, 3)),
                False,
                "no keyframe far enough back",
                feats.keypoints,
                image,
                T_est,
            )
        f0, att0, pos0 = key
        baseline = float(np.linalg.norm(position_est - pos0))
        try:
            _, result = reconstruct_pair(f0, feats, self.camera, self.two_view)
        except ReconstructionError as exc:
            return VisionFrame(t, np.zeros((0, 3)), False, str(exc), feats.keypoints, image, T_est)
        if not (result.ok or (result.has_pose and not self.drop_uncertain)):
            why = f"uncertain: {result.reason}" if result.has_pose else result.reason
            return VisionFrame(t, np.zeros((0, 3)), False, why, feats.keypoints, image, T_est)
        # E gives t up to scale: the odometry's baseline makes it metric.
        X1 = result.points_in_cam1 * (baseline / np.linalg.norm(result.t_cam2_from_cam1))
        X1 = X1[np.linalg.norm(X1, axis=1) <= self.max_range_m]
        pts = points_in_base_from_cam(X1, att0, pos0)
        return VisionFrame(t, pts, True, "", feats.keypoints, image, T_est)


class VisionSource(Protocol):
    """What the loop asks of a vision source: one :class:`VisionFrame` per camera frame."""

    name: str
    # Whether a frame sees only part of the obstacles (recent frames are kept together) or the
    # whole truth at once (nothing to remember).
    accumulates: bool

    def observe(self, t: float, state: np.ndarray) -> VisionFrame: ...


# name → factory(world, seed, pixel_sigma, dropout); the noise levels apply to points vision.
VISION: dict[str, Callable[[World, int, float, float], VisionSource]] = {
    "render": lambda world, seed, pixel_sigma, dropout: RenderVision(world, seed=seed),
    "points": lambda world, seed, pixel_sigma, dropout: PointsVision(
        world, seed=seed, pixel_sigma=pixel_sigma, dropout=dropout
    ),
    "oracle": lambda world, seed, pixel_sigma, dropout: OracleVision(world, seed=seed),
}
VISION_MODES = tuple(VISION)


def check_vision_mode(mode: str) -> None:
    """Raise :class:`OptionsError` (field ``vision``) unless ``mode`` is in :data:`VISION`."""
    if mode not in VISION:
        raise OptionsError(
            "vision", f"names an unknown vision mode {mode!r}; known: {', '.join(VISION)}"
        )


def make_vision(
    mode: str, world: World, seed: int = 0, pixel_sigma: float = 0.5, dropout: float = 0.2
) -> VisionSource:
    """The vision source ``mode`` (one of :data:`VISION_MODES`) for ``world``."""
    check_vision_mode(mode)
    return VISION[mode](world, seed, pixel_sigma, dropout)
