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
  then correspondences (Lucas–Kanade tracks, ``recon.flow``, or SIFT matches) and the rest of
  ``recon``: eight-point/RANSAC, pose, Eq. 4, Eq. 6, with the metric scale from the odometry's
  baseline.

The odometry is simulated: the true pose with seeded noise (:class:`Odometry`), never the truth
itself. Every source is deterministic for a seed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from quadavoid import checks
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
from quadavoid.progress import Laps
from quadavoid.recon.features import FeatureOptions
from quadavoid.recon.flow import TrackerOptions
from quadavoid.recon.pose import (
    projection_from_KRt,
    ray_angles,
    triangulate_linear,
    triangulation_angles,
)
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
    time_s: dict[str, float] = field(default_factory=dict)  # wall time per stage (render vision)
    cpu_s: dict[str, float] = field(default_factory=dict)  # process CPU time per stage
    # |z − z_true| / z_true (N,) of the points against the renderer's depth (when measured)
    depth_rel_error: np.ndarray | None = None
    # False: a frame between two geometry frames (render vision's ``geometry_every``): it was
    # seen and tracked, and is ok, but carries no new estimate; the loop keeps what it has.
    estimated: bool = True
    # (4, 4) the odometry's pose of the keyframe, the other view the points are triangulated
    # from; None without one. Only what both views see can be confirmed (or refuted) here.
    T_world_from_key: np.ndarray | None = None


def _camera_pose(attitude: np.ndarray, position: np.ndarray) -> np.ndarray:
    """``T_world_from_cam`` (4, 4) of the camera on a body at an odometry estimate (attitude
    (3,) Euler angles, position (3,))."""
    return world_from_cam(pose_matrix(rotation_from_euler(*attitude), position))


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
    from quadavoid.datasets._prism import segments_through_prism

    return segments_through_prism(
        np.ascontiguousarray(start, dtype=np.float64),
        np.ascontiguousarray(ends, dtype=np.float64).reshape(-1, 3),
        np.ascontiguousarray(ob.footprint, dtype=np.float64),
        float(ob.z_min),
        float(ob.z_max),
        float(shrink),
    )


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
        # Ray angle below which a point's depth is dropped: the angle between the two rays as
        # observed (camera 2's bearing turned into camera 1 by the odometry's rotation), and
        # at the point Eq. 4 returns. Eq. 4 minimises an algebraic error: for nearly parallel
        # rays (far points near the direction of flight) pixel noise can put its solution
        # metres in front of the vehicle, off both rays, where the angle at the point is large
        # although the rays' own angle is a fraction of a degree (walls scene 1, seed 0: such
        # ghosts 1 m ahead turned the vehicle into a wall). A reprojection-error test would
        # also drop them, but it drops near points first: the odometry's centimetres of
        # position error are pixels at 1–2 m.
        min_angle_deg: float = 1.0,
        # Keypoints the keyframe did not see are triangulated against the earliest remembered
        # frame that saw them, at least this far back (m); min_angle still guards their depth.
        # Without it, after a turn the view ahead has no depth until the vehicle has flown
        # min_baseline in the new direction. ≥ min_baseline turns it off.
        track_baseline: float = 0.3,
        odometry: Odometry | None = None,
    ):
        self.world = world
        self.camera = world.camera
        self.rng = np.random.default_rng(seed)
        surface = world.surface_points(density, self.rng)  # a real scene: its cloud
        self.points, self.normals = surface.points, surface.normals
        # Occlusion among the points themselves, for worlds without faces that offer it
        # (hidden(points, seen, pixels, T_world_from_cam) -> (N,) bool); faces occlude in visible.
        self.hidden = getattr(world, "hidden", None)
        self.pixel_sigma = pixel_sigma
        self.dropout = dropout
        self.min_points = min_points
        self.min_baseline = min_baseline
        self.min_angle = np.radians(min_angle_deg)
        self.track_baseline = track_baseline
        self.odometry = odometry or Odometry(np.random.default_rng(seed + 1))
        self._history: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

    def observe(self, t: float, state: np.ndarray) -> VisionFrame:
        attitude_est, position_est = self.odometry.update(state)
        T_true = world_from_cam(body_pose(state))
        seen, pixels = visible(self.points, self.normals, T_true, self.camera, self.world.obstacles)
        if self.hidden is not None:  # a world of points hides them behind nearer ones
            seen &= ~self.hidden(self.points, seen, pixels, T_true)
        seen &= self.rng.random(len(seen)) >= self.dropout
        noisy = pixels + self.rng.normal(0.0, self.pixel_sigma, pixels.shape)
        T_est = _camera_pose(attitude_est, position_est)
        key = _keyframe(self._history, position_est, self.min_baseline)
        self._history.append((seen, noisy, T_est, attitude_est, position_est))
        _trim(self._history, position_est, self.min_baseline)
        shown = noisy[seen]
        if key is None:
            return VisionFrame(
                t, np.zeros((0, 3)), False, "no keyframe far enough back", shown, None, T_est
            )
        seen0, T0_est = key[0], key[2]

        def frame(points=None, ok=False, reason="") -> VisionFrame:
            pts = np.zeros((0, 3)) if points is None else points
            return VisionFrame(t, pts, ok, reason, shown, None, T_est, T_world_from_key=T0_est)

        if not seen.any():
            # No obstacle keypoint in view: a valid observation of a clear path.
            return frame(ok=True)
        # Each keypoint in view is triangulated against the keyframe when it saw it; one the
        # keyframe did not see (it came into view on a turn) against the earliest remembered
        # frame that did, at least track_baseline back, as a tracker triangulates a track
        # from its first sighting. None of them: the frame fails, and says nothing of the way.
        groups = [(key, np.flatnonzero(seen & seen0))]
        rest = seen & ~seen0
        if self.track_baseline < self.min_baseline:
            for entry in self._history[:-1]:  # oldest first: the longest baselines
                if not rest.any():
                    break
                if entry is key or np.linalg.norm(position_est - entry[-1]) < self.track_baseline:
                    continue
                take = rest & entry[0]
                groups.append((entry, np.flatnonzero(take)))
                rest &= ~take
        matched = sum(idx.size for _, idx in groups)
        if matched < self.min_points:
            return frame(reason=f"{matched} matches")
        pts = np.concatenate(
            [self._triangulate(entry, idx, noisy, T_est) for entry, idx in groups if idx.size]
        )
        if len(pts) < self.min_points:
            return frame(reason="too few well-triangulated points")
        return frame(pts, ok=True)

    def _triangulate(
        self, entry: tuple, idx: np.ndarray, noisy: np.ndarray, T_est: np.ndarray
    ) -> np.ndarray:
        """Eq. 4 for keypoints ``idx`` between an earlier frame ``entry`` (camera 1) and this
        one, then Eq. 6: the well-triangulated points (M, 3) in the base frame."""
        _, pix0, T0_est, att0, _ = entry
        # Camera 1 = the earlier frame: x2 = R x1 + t from the odometry's two pose estimates.
        T21 = invert_pose(T_est) @ T0_est
        cam = self.camera
        x1 = cam.undistort_pixels(pix0[idx])
        x2 = cam.undistort_pixels(noisy[idx])
        M1 = projection_from_KRt(cam.K, np.eye(3), np.zeros(3))
        M2 = projection_from_KRt(cam.K, T21[:3, :3], T21[:3, 3])
        X1 = triangulate_linear(M1, M2, x1, x2)  # Eq. 4, camera-1 frame
        z2 = X1 @ T21[2, :3] + T21[2, 3]
        # Ray angle, as observed and at the point: below min_angle its depth says nothing.
        R21 = T21[:3, :3]
        angle = np.minimum(
            triangulation_angles(R21, T21[:3, 3], X1),
            ray_angles(cam.K, R21, x1, x2),
        )
        keep = (X1[:, 2] > 0.2) & (z2 > 0.2) & (X1[:, 2] < 40.0) & (angle >= self.min_angle)
        return points_in_base_from_cam(X1[keep], att0, T0_est[:3, 3])  # Eq. 6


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


CORRESPONDENCES = ("klt", "sift")  # how render vision pairs pixels between two frames


@dataclass(frozen=True)
class RenderVisionOptions:
    """Render vision: how correspondences are found, and the pairing of frames.

    Either way the pair then goes through the same chain (``recon.estimate_two_view``:
    normalized eight-point in RANSAC, E, its SVD, Eq. 4) and Eq. 6.
    """

    # "klt": SIFT keypoints (detector only) followed frame to frame by pyramidal Lucas–Kanade
    # (recon.flow), detected again only where tracks thin out; "sift": SIFT keypoints and
    # descriptors on every frame, matched per pair (ratio test, mutual check).
    correspondences: str = "klt"
    features: FeatureOptions = field(default_factory=FeatureOptions)  # sift mode's SIFT
    tracker: TrackerOptions = field(default_factory=TrackerOptions)  # klt mode's tracker
    method: str = "refined"  # recon.TwoViewOptions.method
    # A frame is paired with the latest one this far behind [m], as points vision's keyframe.
    # Parallax, so depth precision, grows with the baseline; a shorter one leaves the vehicle
    # without depth for less time after a turn. Measured on the default scenes, seed 0
    # (README): the paper's fuzzy 96/100 at 1.0 m against 93/100 at 0.6 m (clearance p5
    # 0.37 m against 0.09 m), 27/30 at 1.5 m; the potential field 83/100 against 79/100. On
    # seed 1's scenes fuzzy reaches 93/100 either way.
    min_baseline_m: float = 1.0
    # The pair's pure-rotation test (recon.TwoViewOptions.check_rotation): the keyframe rule
    # already puts the two cameras min_baseline_m apart by the odometry, so it is off.
    check_rotation: bool = False
    refine_max_points: int = 200  # recon.TwoViewOptions.refine_max_points (0: all)
    max_range_m: float = 25.0  # points farther from the keyframe's camera are dropped [m]
    # Geometry (eight-point/RANSAC, pose, Eq. 4, Eq. 6) on one frame in this many; every frame
    # is still rendered and tracked (Lucas–Kanade needs the small steps between consecutive
    # frames) and the controller still decides on every frame, on the points the loop
    # remembers. A frame whose geometry fails is followed by another try on the next frame.
    # 1: geometry on every frame. A fixed 3 makes the warm demo loop about 3x real time but
    # costs scenes of the render campaign that 1 flies (benchmarks/bench_fly.py
    # --render-scenes 30): the cadence that matters near an obstacle is the next option's.
    geometry_every: int = 1
    # While the way ahead is clear, geometry on one frame in this many instead (never fewer
    # than geometry_every): "clear" means the last estimate put no point within
    # near_range_m (horizontally) of the vehicle inside the altitude slab ± near_slab_m, and
    # that estimate succeeded (a failed or uncertain pose is retried on the next frame). An
    # obstacle is then seen at most clear_geometry_every − 1 frames late, far from it; near
    # it every frame carries an estimate. 1: no adaptive cadence.
    clear_geometry_every: int = 3
    # An obstacle first seen far ahead (the zone looks 15 m ahead) brings back the full
    # cadence 3 m before the fuzzy decision distance (5 m, the peak of Table 2's "zero"):
    # 2 s of flight at 1.5 m/s.
    near_range_m: float = 8.0
    near_slab_m: float = 1.0  # the obstacle zone's altitude slab (avoidance.ZoneOptions) [m]
    # Compare each frame's points with the renderer's true depth (VisionFrame.depth_rel_error):
    # a diagnostic for benchmarks and tests; the vehicle never sees it.
    measure_depth: bool = False
    # A pose whose status is "uncertain" (recon.confidence) gives no points: its depths would
    # carry its rotation error into the obstacle zone. False keeps them (the behaviour before
    # poses carried a confidence), for comparison.
    drop_uncertain: bool = True

    def __post_init__(self) -> None:
        checks.one_of(self, "correspondences", CORRESPONDENCES)
        for name, kind in (("features", FeatureOptions), ("tracker", TrackerOptions)):
            if not isinstance(getattr(self, name), kind):
                raise OptionsError(name, f"must be {kind.__name__}, got {getattr(self, name)!r}")
        checks.positive(self, "min_baseline_m")
        checks.positive(self, "max_range_m")
        checks.boolean(self, "measure_depth")
        checks.boolean(self, "drop_uncertain")
        checks.boolean(self, "check_rotation")
        checks.integer(self, "refine_max_points", minimum=0)
        checks.integer(self, "geometry_every", minimum=1)
        checks.integer(self, "clear_geometry_every", minimum=1)
        checks.positive(self, "near_range_m")
        checks.positive(self, "near_slab_m")
        from quadavoid.recon.twoview import METHODS

        checks.one_of(self, "method", METHODS)


class _SiftCorrespondences:
    """SIFT keypoints and descriptors at most once per frame, matched for every pair the frame
    is in; a frame's features are computed only when a pair first needs them (a frame between
    geometry frames that is never a keyframe is not described at all)."""

    def __init__(self, options: FeatureOptions):
        self.options = options

    def frame(self, image: np.ndarray, lap: Laps) -> tuple[Any, np.ndarray | None]:
        return _LazyFeatures(image, self.options), None

    def between(self, a: Any, b: Any, lap: Laps) -> tuple[np.ndarray, np.ndarray]:
        from quadavoid.recon import match_features

        fa, fb = a.get(), b.get()
        lap("detect")
        m = match_features(fa, fb)
        lap("match")
        return fa.keypoints[m[:, 0]], fb.keypoints[m[:, 1]]

    @staticmethod
    def shown(obs: Any) -> np.ndarray | None:
        return obs.features.keypoints if obs.features is not None else None


class _LazyFeatures:
    """One frame's SIFT features, extracted on first use and kept."""

    def __init__(self, image: np.ndarray, options: FeatureOptions):
        self.image: np.ndarray | None = image
        self.options = options
        self.features: Any = None

    def get(self) -> Any:
        if self.features is None:
            from quadavoid.recon import extract_features

            self.features = extract_features(self.image, self.options)
            self.image = None  # the descriptors are all a pair needs from now on
        return self.features


class _TrackedCorrespondences:
    """One Lucas–Kanade tracker over the flight; two frames correspond through common tracks."""

    def __init__(self, options: TrackerOptions):
        from quadavoid.recon.flow import KLTTracker

        self.tracker = KLTTracker(options)

    def frame(self, image: np.ndarray, lap: Laps) -> tuple[Any, np.ndarray]:
        tracked = self.tracker.step(image)
        lap("klt")  # the tracker's own split (track, detect) replaces this lap
        _merge(lap, tracked.time_s, tracked.cpu_s, replace="klt")
        return tracked, tracked.pixels

    def between(self, a: Any, b: Any, lap: Laps) -> tuple[np.ndarray, np.ndarray]:
        from quadavoid.recon.flow import correspondences_between

        pa, pb = correspondences_between(a, b)
        lap("match")
        return pa, pb

    @staticmethod
    def shown(obs: Any) -> np.ndarray:
        return obs.pixels


def _merge(lap: Laps, times: dict[str, float], cpu: dict[str, float], replace: str) -> None:
    """Put a callee's own stage split in place of the lap ``replace`` that timed the call."""
    lap.times.pop(replace, None)
    lap.cpu.pop(replace, None)
    for k in times:
        lap.times[k] = lap.times.get(k, 0.0) + times[k]
        lap.cpu[k] = lap.cpu.get(k, 0.0) + cpu.get(k, 0.0)


class RenderVision:
    """Rendered frames through the full reconstruction pipeline of ``recon``.

    Each new frame is paired with the most recent earlier frame at least ``min_baseline_m``
    behind it by the odometry (a keyframe), not simply the previous one: flying forward at
    1.5 m/s and 10 Hz, consecutive frames are 0.15 m apart, and a point 10 m ahead and 1 m off
    the flight line is then seen under 0.08° — its depth would be noise. Correspondences come
    from tracks (``klt``) or from SIFT descriptors computed once per frame and matched for each
    pair the frame is in (``sift``); see :class:`RenderVisionOptions`.
    """

    name = "render"
    accumulates = True

    def __init__(
        self,
        world: World,
        seed: int = 0,
        odometry: Odometry | None = None,
        options: RenderVisionOptions | None = None,
    ):
        from quadavoid.datasets.render import Renderer, RenderOptions
        from quadavoid.recon import TwoViewOptions

        if not world.quads:
            raise SimulationError(
                f"render vision needs a world with faces to draw; {world.name} has none "
                "(a real scene's cloud): use points or oracle vision"
            )
        self.options = o = options or RenderVisionOptions()
        self.world = world
        self.camera = world.camera
        self.renderer = Renderer(world)
        # The vehicle needs only the image; the true depth (measure_depth) is read from the
        # z-buffer at the pixels of the points alone (Rendering.depth_at).
        self.render_options = RenderOptions(depth=False, obstacle=False)
        self.rng = np.random.default_rng(seed)
        self.odometry = odometry or Odometry(np.random.default_rng(seed + 1))
        if o.correspondences == "klt":
            self.pairs: Any = _TrackedCorrespondences(o.tracker)
        else:
            self.pairs = _SiftCorrespondences(o.features)
        # 0.5° keeps points whose depth is known to ~10 % at 0.5 px noise and f = 400 px.
        self.two_view = TwoViewOptions(
            method=o.method,
            min_tri_angle_deg=0.5,
            check_rotation=o.check_rotation,
            refine_max_points=o.refine_max_points,
        )
        self.min_baseline_m = o.min_baseline_m
        self.max_range_m = o.max_range_m
        self.drop_uncertain = o.drop_uncertain
        # (correspondence state, rendering or None, attitude, position) per remembered frame
        self._history: list[tuple[Any, Any, np.ndarray, np.ndarray]] = []
        self._since_geometry = o.geometry_every  # frames since the last geometry attempt
        self._geometry_failed = False  # the last attempt gave no estimate: try the next frame
        self._near = True  # the last estimate saw a point near the way (full cadence)

    def observe(self, t: float, state: np.ndarray) -> VisionFrame:
        from quadavoid.recon import ReconstructionError, estimate_two_view

        lap = Laps()
        attitude_est, position_est = self.odometry.update(state)
        measure = self.options.measure_depth
        T_true = world_from_cam(body_pose(state))
        rendering = self.renderer.render(T_true, self.render_options, self.rng)
        image = rendering.image
        lap("render")
        obs, _ = self.pairs.frame(image, lap)
        T_est = _camera_pose(attitude_est, position_est)
        key = _keyframe(self._history, position_est, self.min_baseline_m)
        depth = rendering if measure else None  # its true depth, read where points are found
        self._history.append((obs, depth, attitude_est, position_est))
        _trim(self._history, position_est, self.min_baseline_m)
        self._since_geometry += 1

        T_key = None if key is None else _camera_pose(key[2], key[3])

        def frame(points=None, ok=False, reason="", errors=None, estimated=True) -> VisionFrame:
            pts = np.zeros((0, 3)) if points is None else points
            shown = self.pairs.shown(obs)
            return VisionFrame(
                t, pts, ok, reason, shown, image, T_est, lap.times, lap.cpu, errors, estimated,
                T_key,
            )  # fmt: skip

        if key is None:
            return frame(reason="no keyframe far enough back")
        every = self.options.geometry_every
        if not self._near:
            every = max(every, self.options.clear_geometry_every)
        if self._since_geometry < every and not self._geometry_failed:
            return frame(ok=True, reason="between geometry frames", estimated=False)
        self._since_geometry = 0
        self._geometry_failed = True  # until this attempt gives points
        obs0, depth0, att0, pos0 = key
        baseline = float(np.linalg.norm(position_est - pos0))
        pix0, pix1 = self.pairs.between(obs0, obs, lap)
        try:
            result = estimate_two_view(pix0, pix1, self.camera, self.two_view)
        except ReconstructionError as exc:
            return frame(reason=str(exc))
        lap("two_view")
        _merge(lap, result.time_s, result.cpu_s, replace="two_view")
        if not (result.ok or (result.has_pose and not self.drop_uncertain)):
            return frame(reason=f"uncertain: {result.reason}" if result.has_pose else result.reason)
        # E gives t up to scale: the odometry's baseline makes it metric.
        X1 = result.points_in_cam1 * (baseline / np.linalg.norm(result.t_cam2_from_cam1))
        near = np.linalg.norm(X1, axis=1) <= self.max_range_m
        X1 = X1[near]
        pts = points_in_base_from_cam(X1, att0, pos0)  # Eq. 6
        lap("eq6")
        errors = None
        if depth0 is not None:
            errors = _depth_rel_error(X1, pix0[result.point_match_index[near]], depth0)
        self._geometry_failed = False
        self._near = self._sees_near(pts, position_est)
        return frame(pts, True, "", errors)

    def _sees_near(self, points_in_base: np.ndarray, position: np.ndarray) -> bool:
        """Whether any point (N, 3) lies within near_range_m horizontally of ``position`` (3,)
        and inside its altitude slab."""
        o = self.options
        rel = points_in_base - position
        close = (np.hypot(rel[:, 0], rel[:, 1]) <= o.near_range_m) & (
            np.abs(rel[:, 2]) <= o.near_slab_m
        )
        return bool(close.any())


def _depth_rel_error(points_in_cam: np.ndarray, pixels: np.ndarray, rendering: Any):
    """|z − z_true| / z_true (M,) of points (M, 3) seen at ``pixels`` (M, 2) of a
    :class:`~quadavoid.datasets.render.Rendering` whose true depth is read at the nearest
    pixel; NaN where that pixel sees nothing."""
    h, w = rendering.image.shape
    u = np.clip(np.rint(pixels[:, 0]).astype(int), 0, w - 1)
    v = np.clip(np.rint(pixels[:, 1]).astype(int), 0, h - 1)
    z_true = rendering.depth_at(u, v).astype(np.float64)
    with np.errstate(invalid="ignore"):
        err = np.abs(points_in_cam[:, 2] - z_true) / z_true
    return np.where(np.isfinite(z_true), err, np.nan)


class VisionSource(Protocol):
    """What the loop asks of a vision source: one :class:`VisionFrame` per camera frame."""

    name: str
    # Whether a frame sees only part of the obstacles (recent frames are kept together) or the
    # whole truth at once (nothing to remember).
    accumulates: bool

    def observe(self, t: float, state: np.ndarray) -> VisionFrame: ...


# name → factory(world, seed, pixel_sigma, dropout, render options); the noise levels apply to
# points vision, the render options to render vision.
VISION: dict[str, Callable[[World, int, float, float, RenderVisionOptions], VisionSource]] = {
    "render": lambda world, seed, pixel_sigma, dropout, ro: RenderVision(
        world, seed=seed, options=ro
    ),
    "points": lambda world, seed, pixel_sigma, dropout, ro: PointsVision(
        world, seed=seed, pixel_sigma=pixel_sigma, dropout=dropout
    ),
    "oracle": lambda world, seed, pixel_sigma, dropout, ro: OracleVision(world, seed=seed),
}
VISION_MODES = tuple(VISION)


def check_vision_mode(mode: str) -> None:
    """Raise :class:`OptionsError` (field ``vision``) unless ``mode`` is in :data:`VISION`."""
    if mode not in VISION:
        raise OptionsError(
            "vision", f"names an unknown vision mode {mode!r}; known: {', '.join(VISION)}"
        )


def make_vision(
    mode: str,
    world: World,
    seed: int = 0,
    pixel_sigma: float = 0.5,
    dropout: float = 0.2,
    render: RenderVisionOptions | None = None,
) -> VisionSource:
    """The vision source ``mode`` (one of :data:`VISION_MODES`) for ``world``."""
    check_vision_mode(mode)
    return VISION[mode](world, seed, pixel_sigma, dropout, render or RenderVisionOptions())
