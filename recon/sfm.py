"""One model of a whole image sequence: tracks, registration, N-view triangulation and bundle
adjustment around the paper's two-view engine.

SIFT once per frame (:mod:`quadavoid.recon.features`) → matches to the next ``overlap`` frames,
verified by our RANSAC → tracks (union-find, :mod:`quadavoid.recon.tracks`) → an initial pair
chosen by parallax and inlier count, reconstructed by the two-view pipeline (refined method) →
each next frame registered from its 2D–3D matches by pycolmap's absolute-pose solver in
LO-RANSAC (P3P + refinement), or, when that fails, by the two-view pose to a registered frame
with the scale carried by the tracks both see → new tracks triangulated over all their
registered views (Eq. 3–4 stacked, :mod:`quadavoid.recon.multiview`), kept when they reproject
well and are seen under enough parallax → pycolmap's bundle adjuster over a sliding window after
each registration, over everything at the end, intrinsics fixed.

Metric scale comes from the initial pair only: ``baseline_m`` when given, else the ground-truth
distance between the pair's cameras, else 1 ("up to scale"); the map carries it (the local
windows hold their oldest cameras fixed). A frame that cannot be registered is left out; when no
frame within reach can be registered the segment ends and a new one starts after it, with its
own initial pair, frame and scale (reported with the reason).

pycolmap is given pixels in its own convention (centre of the top-left pixel at (0.5, 0.5)): our
keypoints + 0.5 and a camera whose principal point is shifted by the same 0.5, so the written
``sparse/`` model is a plain COLMAP model.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from quadavoid.errors import OptionsError
from quadavoid.progress import Laps
from quadavoid.recon.errors import ReconstructionError
from quadavoid.recon.features import FeatureOptions, Features, MatchOptions, extract_features
from quadavoid.recon.multiview import max_triangulation_angle, triangulate_multiview
from quadavoid.recon.sequence_io import check_outputs, write_sequence_outputs
from quadavoid.recon.sequence_metrics import trajectory_metrics
from quadavoid.recon.tracks import (
    Tracks,
    VerifyOptions,
    build_tracks,
    match_sequence,
    match_weak_frames,
)
from quadavoid.recon.twoview import TwoViewOptions, TwoViewResult, estimate_two_view
from quadavoid.reports import json_ready

Progress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class SequenceOptions:
    """Options of :func:`reconstruct_sequence_model`; pixels, degrees, metres."""

    overlap: int = 5  # match each frame with its next `overlap` frames
    # SIFT's first octave is chosen by the frames' size (features.first_octave_for): the
    # image doubled (-1, Lowe's, OpenCV's and COLMAP's default) below 1000 px, where octave 0
    # leaves too few fine keypoints (templeRing's rotations: 0.45° against 0.14°), and 0 above,
    # ~4× faster and as accurate (KITTI). An explicit first_octave overrides.
    features: FeatureOptions = field(default_factory=lambda: FeatureOptions(first_octave=None))
    matching: MatchOptions = field(default_factory=MatchOptions)
    verify: VerifyOptions = field(default_factory=VerifyOptions)
    two_view: TwoViewOptions = field(default_factory=lambda: TwoViewOptions(method="refined"))
    init_search_frames: int = 3  # initial pair: first frame among the segment's first N
    init_min_tri_angle_deg: float = 1.0  # initial pairs with a smaller median ray angle lose
    pnp_max_error_px: float = 4.0  # absolute-pose RANSAC inlier threshold
    min_pnp_inliers: int = 30  # fewer: try the two-view fallback (COLMAP's default 30)
    min_shared_points: int = 10  # two-view fallback: tracks needed to carry the scale
    max_reproj_error_px: float = 2.0  # observations reprojecting worse are dropped
    min_tri_angle_deg: float = 1.0  # new points seen under a smaller largest ray angle wait
    local_ba_window: int = 8  # cameras refined after each registration (2 older ones fixed)
    local_ba_max_iterations: int = 25
    global_ba_max_iterations: int = 100
    refine_intrinsics: bool = False  # global BA also refines focal length and distortion
    # The bundle adjustments also refine the lens distortion, the focal length and principal
    # point staying the calibration's; a camera without distortion terms gets OpenCV's k1, k2,
    # p1, p2 from zero. None (the default) refines when the camera has no distortion: a
    # projection matrix of "rectified" frames, or a bare K, states an ideal lens that nothing
    # measured on these images, while a calibration that measured distortion is kept. On
    # KITTI 07's rectified frames it finds k1 ≈ +0.03 (15 px at the corners): with the
    # lens held ideal the best fit of the observations, even started from the true poses,
    # drifts 28 % in scale through the turn (pycolmap's mapper as well); refined, 1.4 %.
    refine_distortion: bool | None = None
    # With refine_distortion, a global BA also refines the lens while the segment grows: once
    # it has 6 frames, then each time it has grown by this factor (COLMAP's mapper runs its
    # global BA at each 10 % of growth). A lens refined only at the end leaves the drift the
    # mapper made with the wrong one (KITTI 07 at octave 0: 4.1 % against 1.5 %). 0: only at
    # the end.
    lens_ba_growth: float = 1.5
    baseline_m: float | None = None  # metric distance between the initial pair's cameras
    num_threads: int = 1  # bundle adjustment threads (and pycolmap's, when checked)
    seed: int = 0  # every RANSAC draws from streams derived from this seed
    # Eq. 6: the body's attitude (φ, θ, ψ) rad and position (m) at the first registered frame;
    # with both, points_base.ply is written.
    attitude_rad: tuple[float, float, float] | None = None
    position_m: tuple[float, float, float] | None = None
    check_pycolmap: bool = False  # also run pycolmap's incremental mapper and score it
    # pycolmap's SIFT in that check starts at this octave; None (the default): at ours. On
    # KITTI 07 that is 0, the protocol of the reference measurements; forcing pycolmap to -1
    # there makes its mapper much worse (ATE 3.17 m, scale drift -79 %, against 0.29 m and
    # +28 % at 0), which would flatter any comparison.
    pycolmap_first_octave: int | None = None
    rpe_delta_frames: int = 10  # RPE over frame pairs this far apart
    out_dir: Path | None = None  # where to write the outputs (none written when None)
    rerun: bool = False  # also write a rerun recording: out_dir/sequence.rrd, or rerun_path
    rerun_path: Path | None = None  # where the recording goes instead (implies rerun)
    force: bool = False  # replace existing outputs

    def __post_init__(self) -> None:
        if self.overlap < 1:
            raise OptionsError("overlap", f"must be >= 1, got {self.overlap}")
        if self.init_search_frames < 1:
            raise OptionsError("init_search_frames", f"must be >= 1, got {self.init_search_frames}")
        for name in (
            "init_min_tri_angle_deg",
            "pnp_max_error_px",
            "max_reproj_error_px",
            "min_tri_angle_deg",
        ):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v > 0 and np.isfinite(v)):
                raise OptionsError(name, f"must be > 0, got {v}")
        if self.min_pnp_inliers < 6:
            raise OptionsError("min_pnp_inliers", f"must be >= 6, got {self.min_pnp_inliers}")
        if self.min_shared_points < 3:
            raise OptionsError("min_shared_points", f"must be >= 3, got {self.min_shared_points}")
        if self.local_ba_window < 1:
            raise OptionsError("local_ba_window", f"must be >= 1, got {self.local_ba_window}")
        for name in ("local_ba_max_iterations", "global_ba_max_iterations"):
            if getattr(self, name) < 0:
                raise OptionsError(name, f"must be >= 0, got {getattr(self, name)}")
        if self.baseline_m is not None and not (
            self.baseline_m > 0 and np.isfinite(self.baseline_m)
        ):
            raise OptionsError("baseline_m", f"must be > 0, got {self.baseline_m}")
        if self.refine_distortion is not None and not isinstance(self.refine_distortion, bool):
            raise OptionsError(
                "refine_distortion",
                f"must be true, false or None (by the camera), got {self.refine_distortion!r}",
            )
        v = self.lens_ba_growth
        if not (isinstance(v, int | float) and (v == 0 or v > 1) and np.isfinite(v)):
            raise OptionsError("lens_ba_growth", f"must be 0 (off) or > 1, got {v}")
        if self.refine_distortion is True and self.refine_intrinsics:
            raise OptionsError(
                "refine_distortion", "and refine_intrinsics refine the same terms: give one"
            )
        if self.num_threads < 1:
            raise OptionsError("num_threads", f"must be >= 1, got {self.num_threads}")
        if self.pycolmap_first_octave not in (-1, 0, None):
            raise OptionsError(
                "pycolmap_first_octave",
                f"must be -1, 0 or None (ours), got {self.pycolmap_first_octave}",
            )
        if self.rpe_delta_frames < 1:
            raise OptionsError("rpe_delta_frames", f"must be >= 1, got {self.rpe_delta_frames}")
        for name in ("attitude_rad", "position_m"):
            v = getattr(self, name)
            if v is not None and (len(v) != 3 or not np.all(np.isfinite(np.asarray(v, float)))):
                raise OptionsError(name, f"must be three finite numbers, got {v}")
        if (self.attitude_rad is None) != (self.position_m is None):
            raise OptionsError("attitude_rad", "and position_m must be given together")
        if self.rerun_path is not None and not isinstance(self.rerun_path, Path):
            raise OptionsError("rerun_path", f"must be a Path or None, got {self.rerun_path!r}")
        if self.rerun and self.out_dir is None and self.rerun_path is None:
            raise OptionsError("rerun", "needs out_dir or rerun_path to write the recording to")

    def resolved(self, camera: Any) -> SequenceOptions:
        """These options with the choices left to the data made for `camera`'s frames: the
        first octave (by size), the lens refinement (by whether the camera has distortion)
        and pycolmap's octave (ours)."""
        octave = self.features.octave_for(camera.width, camera.height)
        refine = self.refine_distortion
        if refine is None:
            refine = not self.refine_intrinsics and not camera.has_distortion
        return replace(
            self,
            features=replace(self.features, first_octave=octave),
            refine_distortion=bool(refine),
            pycolmap_first_octave=(
                octave if self.pycolmap_first_octave is None else self.pycolmap_first_octave
            ),
        )


@dataclass
class FrameStatus:
    """How one frame entered the model (or why it did not)."""

    index: int
    name: str
    segment: int | None = None  # index into the report's segments
    method: str = ""  # "initial pair", "absolute pose", "two-view"
    inliers: int = 0  # 2D–3D (or two-view) inliers of its registration
    reason: str = ""  # why it is not registered

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "name": self.name,
            "segment": self.segment,
            "registered": self.segment is not None,
            "method": self.method,
            "inliers": self.inliers,
            "reason": self.reason,
        }


@dataclass
class Segment:
    """One connected model: its frames, points and the reconstruction (pycolmap)."""

    index: int
    initial_pair: tuple[int, int]
    scale_m: float
    scale_source: str  # "baseline_m", "ground truth" or "up to scale"
    frames: list[int]  # registered frames, ascending
    end_reason: str
    reconstruction: Any = field(repr=False)  # pycolmap.Reconstruction, world = first frame
    T_world_from_cam: np.ndarray = field(repr=False)  # (F, 4, 4) of `frames`
    points: np.ndarray = field(repr=False)  # (P, 3) world
    colors: np.ndarray = field(repr=False)  # (P, 3) uint8 RGB
    track_lengths: np.ndarray = field(repr=False)  # (P,)
    point_first_frame: np.ndarray = field(repr=False)  # (P,) frame that triangulated it
    reprojection_rms_px: float | None = None
    # OpenCV's distortion (k1, k2, p1, p2[, k3, k4, k5, k6]) the global BA refined, or None
    distortion: tuple[float, ...] | None = None
    # the largest distance between where it and the calibration's lens put a point of the frame
    distortion_shift_px: float | None = None
    lens_refused: str | None = None  # why the refined lens was refused, if it was

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "first_frame": self.frames[0],
            "last_frame": self.frames[-1],
            "frames": len(self.frames),
            "initial_pair": list(self.initial_pair),
            "scale_m": self.scale_m,
            "scale_source": self.scale_source,
            "points": len(self.points),
            "mean_track_length": float(self.track_lengths.mean()) if len(self.points) else 0.0,
            "reprojection_rms_px": self.reprojection_rms_px,
            "refined_distortion": None if self.distortion is None else list(self.distortion),
            "distortion_shift_px": self.distortion_shift_px,
            "lens_refused": self.lens_refused,
            "end_reason": self.end_reason,
        }


@dataclass
class SequenceModelReport:
    """What :func:`reconstruct_sequence_model` built; ``to_dict`` is ``sequence.json``."""

    frames: int
    segments: list[Segment]
    frame_status: list[FrameStatus]
    num_tracks: int
    wall_s: float
    time_s: dict[str, float]
    timestamps: np.ndarray = field(repr=False)  # (N,) s (frame index where unknown)
    metrics: dict[str, Any] | None = None  # against ground truth, the largest segment
    pycolmap: dict[str, Any] | None = None  # the same for pycolmap's incremental mapper
    files: dict[str, str] = field(default_factory=dict)
    # the choices made for this sequence: SIFT's first octave, whether the lens was refined
    settings: dict[str, Any] = field(default_factory=dict)
    # per-camera pose uncertainty of the largest segment (recon.sfm_covariance), after BA
    covariance: Any = field(default=None, repr=False)

    @property
    def main(self) -> Segment | None:
        """The largest segment (the one written to ``sparse/`` and ``trajectory.tum``)."""
        return max(self.segments, key=lambda s: len(s.frames), default=None)

    @property
    def registered(self) -> int:
        return sum(len(s.frames) for s in self.segments)

    def to_dict(self) -> dict[str, Any]:
        main = self.main
        out: dict[str, Any] = {
            "frames": self.frames,
            "registered": self.registered,
            "segments": [s.to_dict() for s in self.segments],
            "main_segment": None if main is None else main.index,
            "points": 0 if main is None else len(main.points),
            "mean_track_length": 0.0
            if main is None or not len(main.points)
            else float(main.track_lengths.mean()),
            "reprojection_rms_px": None if main is None else main.reprojection_rms_px,
            # OpenCV's (k1, k2, p1, p2) the global BA refined (refine_distortion), else None
            "refined_distortion": None
            if main is None or main.distortion is None
            else list(main.distortion),
            # how far (px) that lens moves a point of the frame from where the calibration's
            # lens puts it, at most; why a refined lens was refused, if one was
            "distortion_shift_px": None if main is None else main.distortion_shift_px,
            "lens_refused": None if main is None else main.lens_refused,
            "tracks": self.num_tracks,
            "wall_s": self.wall_s,
            "time_s": dict(self.time_s),
            "settings": dict(self.settings),
            "frame_status": [f.to_dict() for f in self.frame_status],
        }
        if self.metrics is not None:
            out.update(self.metrics)
        if self.pycolmap is not None:
            out["pycolmap"] = self.pycolmap
        if self.covariance is not None:
            out["camera_uncertainty"] = self.covariance.to_dict()
        out["files"] = dict(self.files)
        # A quantity that could not be computed (a degenerate camera's covariance) is null.
        return json_ready(out)


# ------------------------------------------------------------------------------------------
# pycolmap glue
# ------------------------------------------------------------------------------------------

_COLMAP_SHIFT = 0.5  # COLMAP pixel centre of the top-left pixel minus OpenCV's


def colmap_camera(camera: Any, camera_id: int = 1) -> Any:
    """Our camera as a pycolmap camera in COLMAP's pixel convention (principal point + 0.5)."""
    cam = camera.to_pycolmap()
    params = np.asarray(cam.params, dtype=np.float64).copy()
    params[2:4] += _COLMAP_SHIFT  # PINHOLE, OPENCV, FULL_OPENCV: fx fy cx cy first
    cam.params = params
    cam.camera_id = camera_id
    return cam


def _rigid(R: np.ndarray, t: np.ndarray) -> Any:
    from quadavoid.deps import import_pycolmap

    pycolmap = import_pycolmap()
    return pycolmap.Rigid3d(pycolmap.Rotation3d(np.asarray(R)), np.asarray(t, np.float64))


def _Rt(pose: Any) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(pose.rotation.matrix()), np.asarray(pose.translation, np.float64)


# ------------------------------------------------------------------------------------------
# One segment's incremental mapper
# ------------------------------------------------------------------------------------------


_LENS_BA_MIN_FRAMES = 6  # the lens is refined in segments of this many frames or more
# A refined lens that puts a point of the frame further than this fraction of the image's
# diagonal from where the calibration's lens puts it, or folds the frame over itself, is
# refused: the segment goes on with the lens it had. (KITTI 07's refined lens moves its
# corners by 15 px, 1.2 %; pycolmap's mapper refining the same terms on those frames diverges
# to p1 = -0.24, about 350 px.)
_LENS_MAX_SHIFT = 0.05


def lens_shift_px(
    K: np.ndarray,
    dist: np.ndarray,
    width: int,
    height: int,
    reference: np.ndarray | None = None,
) -> tuple[float, bool]:
    """The largest distance (px) between where the distortion `dist` and the `reference`
    distortion (default: none) put a point of the frame, and whether `dist` keeps the frame
    unfolded (its Jacobian positive on a grid)."""
    import cv2

    n = 33
    u, v = np.meshgrid(np.linspace(0, width - 1, n), np.linspace(0, height - 1, n))
    ideal = np.stack([u.ravel(), v.ravel()], 1)
    rays = np.column_stack([ideal, np.ones(len(ideal))]) @ np.linalg.inv(K).T
    z, K = np.zeros(3), np.asarray(K, np.float64)
    seen, _ = cv2.projectPoints(rays, z, z, K, np.asarray(dist, np.float64))
    seen = seen.reshape(n, n, 2)
    if reference is None or not np.any(reference):
        before = ideal
    else:
        before = cv2.projectPoints(rays, z, z, K, np.asarray(reference, np.float64))[0]
    shift = float(np.max(np.linalg.norm(seen.reshape(-1, 2) - before.reshape(-1, 2), axis=1)))
    du = np.diff(seen, axis=1)[:-1]  # along u, (n-1, n-1, 2)
    dv = np.diff(seen, axis=0)[:, :-1]
    det = du[..., 0] * dv[..., 1] - du[..., 1] * dv[..., 0]
    return shift, bool(np.all(det > 0))


class _SegmentMapper:
    """Grows one model from an initial pair; state mirrored in numpy for vectorized checks."""

    def __init__(
        self,
        index: int,
        start: int,
        ctx: _Context,
    ) -> None:
        from quadavoid.deps import import_pycolmap

        self.pc = pycolmap = import_pycolmap()
        self.index = index
        self.start = start
        self.ctx = ctx
        n = ctx.num_frames
        T = len(ctx.tracks)
        self.rec = pycolmap.Reconstruction()
        self.cam = colmap_camera(ctx.camera)
        self.rec.add_camera_with_trivial_rig(self.cam)
        self.R = np.tile(np.eye(3), (n, 1, 1))  # cam_from_world
        self.t = np.zeros((n, 3))
        self.registered = np.zeros(n, bool)
        self.failed: dict[int, str] = {}
        self.order: list[int] = []
        self.pid_of_track = np.full(T, -1, np.int64)
        self.track_of_pid: dict[int, int] = {}
        self.first_frame_of_track = np.full(T, -1, np.int64)
        self.X = np.full((T, 3), np.nan)
        self.linked = [np.zeros(len(f), bool) for f in ctx.features]
        self.status: dict[int, tuple[str, int]] = {}
        self.distortion: tuple[float, ...] | None = None  # refined by global_ba, if asked
        self.lens_refused: str | None = None  # why a refined lens was not taken, if it was not
        self.distortion_shift_px: float | None = None  # the refined lens' (lens_shift_px)
        self.next_lens_ba = _LENS_BA_MIN_FRAMES  # segment size of the next lens_ba

    # -- geometry helpers ----------------------------------------------------------------
    def _project(self, frames: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Undistorted pixels (..., 2) and depths (...) of points X (..., 3) in frames (...)."""
        Xc = np.einsum("...ij,...j->...i", self.R[frames], X) + self.t[frames]
        z = Xc[..., 2]
        K = self.ctx.camera.K
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = Xc[..., :2] / z[..., None] @ K[:2, :2].T + K[:2, 2]
        return uv, z

    def _reproj_error(self, frames: np.ndarray, kps: np.ndarray, X: np.ndarray) -> np.ndarray:
        uv, z = self._project(frames, X)
        obs = self.ctx.undistorted_at(frames, kps)
        err = np.linalg.norm(uv - obs, axis=-1)
        return np.where(z > 0, err, np.inf)

    def _set_pose(self, f: int, R: np.ndarray, t: np.ndarray, method: str, inliers: int) -> None:
        pycolmap = self.pc
        self.R[f], self.t[f] = R, t
        self.registered[f] = True
        self.order.append(f)
        self.status[f] = (method, inliers)
        img = pycolmap.Image(
            name=self.ctx.names[f],
            keypoints=self.ctx.features[f].keypoints + _COLMAP_SHIFT,
            camera_id=1,
            image_id=f + 1,
        )
        self.rec.add_image_with_trivial_frame(img, _rigid(R, t))

    def _add_points(self, track_ids: np.ndarray, X: np.ndarray, frames, kps, mask) -> None:
        """New 3-D points for tracks, observed in (frames, kps)[mask] (P, V)."""
        pc = self.pc
        for p, tid in enumerate(track_ids):
            tr = pc.Track()
            sel = np.flatnonzero(mask[p])
            for v in sel:
                tr.add_element(int(frames[p, v]) + 1, int(kps[p, v]))
            pid = self.rec.add_point3D(X[p], tr)
            self.pid_of_track[tid] = pid
            self.track_of_pid[pid] = int(tid)
            self.X[tid] = X[p]
            self.first_frame_of_track[tid] = self.order[-1]
            self.linked_set(frames[p, sel], kps[p, sel], True)

    def linked_set(self, frames: np.ndarray, kps: np.ndarray, value: bool) -> None:
        for f, k in zip(frames.tolist(), kps.tolist(), strict=True):
            self.linked[f][k] = value

    # -- initialisation ------------------------------------------------------------------
    def initialize(self) -> str:
        """Choose and reconstruct the initial pair; returns "" or why none works."""
        ctx, opt = self.ctx, self.ctx.options
        n = ctx.num_frames
        best: tuple[float, int, int, TwoViewResult, np.ndarray] | None = None
        why = "no verified pair among the first frames"
        for i in range(self.start, min(self.start + opt.init_search_frames, n - 1)):
            for j in range(i + 1, min(i + opt.overlap, n - 1) + 1):
                m = ctx.matches.get((i, j))
                if m is None or ctx.taken[i] or ctx.taken[j]:
                    continue
                f1, f2 = ctx.features[i], ctx.features[j]
                res = estimate_two_view(
                    f1.keypoints[m[:, 0]], f2.keypoints[m[:, 1]], ctx.camera, opt.two_view
                )
                if not res.has_pose:
                    why = f"pair {i}:{j}: {res.reason}"
                    continue
                angle = res.median_tri_angle_deg or 0.0
                # inlier count (points kept), penalised below the wanted parallax
                score = len(res.points_in_cam1) * min(1.0, angle / opt.init_min_tri_angle_deg) ** 2
                if best is None or score > best[0]:
                    best = (score, i, j, res, m)
        if best is None:
            return why
        _, a, b, res, m = best
        scale, source = ctx.initial_scale(a, b)
        self.initial_pair = (a, b)
        self.scale_m, self.scale_source = scale, source
        self._set_pose(a, np.eye(3), np.zeros(3), "initial pair", res.num_inliers)
        self._set_pose(
            b, res.R_cam2_from_cam1, res.t_cam2_from_cam1 * scale, "initial pair", res.num_inliers
        )
        rows = m[res.point_match_index]  # (P, 2) keypoints in a, b
        ta = ctx.tracks.track_of[a][rows[:, 0]]
        tb = ctx.tracks.track_of[b][rows[:, 1]]
        ok = (ta >= 0) & (ta == tb)
        X = res.points_in_cam1[ok] * scale
        P = int(ok.sum())
        frames = np.tile([a, b], (P, 1))
        kps = rows[ok]
        self._add_points(ta[ok], X, frames, kps, np.ones((P, 2), bool))
        # Tracks the pair sees in other registered frames: none yet. Refine the pair.
        self._bundle_adjust(self.order, const=[a], max_iterations=opt.local_ba_max_iterations)
        self._rescale()
        return ""

    # -- registration --------------------------------------------------------------------
    def _correspondences(self, f: int) -> tuple[np.ndarray, np.ndarray]:
        tr = self.ctx.tracks.track_of[f]
        kp = np.flatnonzero(tr >= 0)
        kp = kp[self.pid_of_track[tr[kp]] >= 0]
        return kp, tr[kp]

    def next_candidate(self) -> int | None:
        """The free frame that sees most of the map (frames within the overlap of the last
        registered one are candidates even without 2D–3D matches: the two-view fallback)."""
        reach = max(self.order) + self.ctx.options.overlap
        best, best_n = None, -1
        for f in range(self.ctx.num_frames):
            if self.registered[f] or f in self.failed or self.ctx.taken[f]:
                continue
            nc = len(self._correspondences(f)[0])
            if (nc > 0 or self.start <= f <= reach) and nc > best_n:
                best, best_n = f, nc
        return best

    def register(self, f: int) -> str:
        """Register frame f; returns "" or why it could not be."""
        ctx, opt = self.ctx, self.ctx.options
        kp, tids = self._correspondences(f)
        why = f"{len(kp)} 2D–3D correspondences"
        if len(kp) >= opt.min_pnp_inliers:
            est = self.pc.AbsolutePoseEstimationOptions()
            est.ransac.max_error = opt.pnp_max_error_px
            est.ransac.random_seed = int(opt.seed)
            ref = self.pc.AbsolutePoseRefinementOptions()
            ref.refine_focal_length = False
            ref.refine_extra_params = False
            res = self.pc.estimate_and_refine_absolute_pose(
                ctx.features[f].keypoints[kp] + _COLMAP_SHIFT, self.X[tids], self.cam, est, ref
            )
            if res is not None and res["num_inliers"] >= opt.min_pnp_inliers:
                R, t = _Rt(res["cam_from_world"])
                self._set_pose(f, R, t, "absolute pose", int(res["num_inliers"]))
                return ""
            why += (
                ", absolute pose failed"
                if res is None
                else f", {res['num_inliers']} absolute-pose inliers"
            )
        fallback = self._register_two_view(f)
        if fallback:
            return f"{why}; two-view fallback: {fallback}"
        return ""

    def _register_two_view(self, f: int) -> str:
        """Pose from the two-view pipeline to the registered frame with most matches to f,
        scaled by the depths of the tracks both see."""
        ctx, opt = self.ctx, self.ctx.options
        best_g, best_m = None, None
        for g in np.flatnonzero(self.registered):
            m = ctx.matches.get((g, f)) if g < f else ctx.matches.get((f, g))
            if m is None:
                continue
            if g > f:
                m = m[:, ::-1]
            if best_m is None or len(m) > len(best_m):
                best_g, best_m = int(g), m
        if best_g is None:
            return "no verified matches to a registered frame"
        g, m = best_g, best_m
        res = estimate_two_view(
            ctx.features[g].keypoints[m[:, 0]],
            ctx.features[f].keypoints[m[:, 1]],
            ctx.camera,
            opt.two_view,
        )
        if not res.has_pose:
            return f"pair {g}:{f}: {res.reason}"
        rows = m[res.point_match_index]
        tg = ctx.tracks.track_of[g][rows[:, 0]]
        has = (tg >= 0) & (self.pid_of_track[np.maximum(tg, 0)] >= 0)
        shared = int(np.count_nonzero(has))
        if shared < opt.min_shared_points:
            return f"{shared} shared points to carry the scale (need {opt.min_shared_points})"
        Xg = self.X[tg[has]] @ self.R[g].T + self.t[g]  # map points in camera g
        ratio = np.linalg.norm(Xg, axis=1) / np.linalg.norm(res.points_in_cam1[has], axis=1)
        s = float(np.median(ratio))
        R = res.R_cam2_from_cam1 @ self.R[g]
        t = res.R_cam2_from_cam1 @ self.t[g] + s * res.t_cam2_from_cam1
        self._set_pose(f, R, t, "two-view", res.num_inliers)
        return ""

    # -- after a registration ------------------------------------------------------------
    def extend(self, f: int) -> None:
        """Link f's keypoints to existing points and triangulate the tracks it completes.

        An observation that disagrees with its point by more than the threshold is often the
        point's fault, not the observation's: a point first triangulated from two close views
        is uncertain in depth. Such tracks are triangulated again over all their registered
        views; the new point replaces the old one when it agrees with more views.
        """
        opt = self.ctx.options
        kp, tids = self._correspondences(f)
        if len(kp):
            err = self._reproj_error(np.full(len(kp), f), kp, self.X[tids])
            good = err <= opt.max_reproj_error_px
            te = self.pc.TrackElement
            for k, tid in zip(kp[good].tolist(), tids[good].tolist(), strict=True):
                self.rec.add_observation(int(self.pid_of_track[tid]), te(f + 1, k))
                self.linked[f][k] = True
            self._retriangulate(tids[~good])
        self.triangulate(f)

    def _solve_tracks(self, tids: np.ndarray) -> tuple[np.ndarray, ...]:
        """N-view triangulation of tracks over their registered views, views that disagree
        dropped once; returns (tids, X, frames, kps, mask, ok, views) for the tracks with
        ≥ 2 registered views (``views``: all of them, ``mask``: those that agree)."""
        ctx, opt = self.ctx, self.ctx.options
        frames, kps, mask = ctx.gather(tids, self.registered)
        keep = mask.sum(1) >= 2
        tids, frames, kps, mask = tids[keep], frames[keep], kps[keep], mask[keep]
        views = mask.copy()
        if not len(tids):
            return tids, np.zeros((0, 3)), frames, kps, mask, np.zeros(0, bool), views
        K = ctx.camera.K
        Rt = np.concatenate([self.R, self.t[:, :, None]], axis=2)  # (F, 3, 4)
        M = K @ Rt[frames]  # (P, V, 3, 4)
        px = ctx.undistorted_at(frames, kps)  # (P, V, 2)
        thr = opt.max_reproj_error_px
        for _ in range(2):  # drop the views that disagree, solve again once
            X = triangulate_multiview(M, px, mask)
            err = self._reproj_error(frames, kps, np.broadcast_to(X[:, None], (*frames.shape, 3)))
            err = np.where(mask, err, 0.0)
            bad = mask & ~(err <= thr)
            mask = mask & ~bad
        ok = (mask.sum(1) >= 2) & np.all(np.isfinite(X), axis=1) & ~bad.any(1)
        centres = -np.einsum("fji,fj->fi", self.R, self.t)[frames]  # (P, V, 3)
        angle = np.degrees(max_triangulation_angle(centres, np.nan_to_num(X), mask))
        ok &= angle >= opt.min_tri_angle_deg
        return tids, X, frames, kps, mask, ok, views

    def _retriangulate(self, tids: np.ndarray) -> None:
        tids = np.unique(tids)
        if not len(tids):
            return
        tids, X, frames, kps, mask, ok, views = self._solve_tracks(tids)
        if not len(tids):
            return
        flat = zip(frames.ravel().tolist(), kps.ravel().tolist(), strict=True)
        linked_now = np.array([self.linked[fr][k] for fr, k in flat]).reshape(frames.shape)
        linked_now &= views
        better = ok & (mask.sum(1) > linked_now.sum(1))
        te = self.pc.TrackElement
        pts = self.rec.points3D
        for p in np.flatnonzero(better).tolist():
            tid = int(tids[p])
            pid = int(self.pid_of_track[tid])
            for v in np.flatnonzero(linked_now[p] & ~mask[p]).tolist():
                fr, k = int(frames[p, v]), int(kps[p, v])
                self.rec.delete_observation(fr + 1, k)
                self.linked[fr][k] = False
                if not self.rec.exists_point3D(pid):  # it went with its second-last view
                    break
            if not self.rec.exists_point3D(pid):
                self._forget(tid, pid)
                continue
            pts[pid].xyz = X[p]
            self.X[tid] = X[p]
            for v in np.flatnonzero(mask[p] & ~linked_now[p]).tolist():
                fr, k = int(frames[p, v]), int(kps[p, v])
                self.rec.add_observation(pid, te(fr + 1, k))
                self.linked[fr][k] = True

    def triangulate(self, f: int) -> int:
        """N-view triangulation of the tracks seen in f with no point yet; returns the count."""
        tr = self.ctx.tracks.track_of[f]
        tids = np.unique(tr[tr >= 0])
        tids = tids[self.pid_of_track[tids] < 0]
        if not len(tids):
            return 0
        tids, X, frames, kps, mask, ok, _ = self._solve_tracks(tids)
        self._add_points(tids[ok], X[ok], frames[ok], kps[ok], mask[ok])
        return int(ok.sum())

    # -- bundle adjustment ---------------------------------------------------------------
    def local_ba(self) -> None:
        opt = self.ctx.options
        order = self.order
        W = opt.local_ba_window
        if len(order) <= 2:
            return
        if len(order) <= W + 2:
            var, const = order[2:], order[:2]
        else:
            var, const = order[-W:], order[-W - 2 : -W]
        self._bundle_adjust(
            var + const, const=const, max_iterations=opt.local_ba_max_iterations, extend=True
        )
        self._filter(var)

    def _bundle_adjust(
        self,
        frames: list[int],
        const: list[int],
        max_iterations: int,
        extend: bool = False,
        loss: str = "SOFT_L1",
        refine_intrinsics: bool = False,
        refine_distortion: bool = False,
    ) -> None:
        """pycolmap's bundle adjuster over `frames` (poses of `const` fixed), then the numpy
        mirror is refreshed. With `extend`, points seen in these frames keep their
        observations in other frames as constraints (those cameras fixed), as COLMAP's local
        BA does."""
        if max_iterations == 0:
            return
        pc = self.pc
        opt = self.ctx.options
        bo = pc.BundleAdjustmentOptions()
        bo.print_summary = False
        bo.refine_focal_length = refine_intrinsics
        bo.refine_extra_params = refine_intrinsics or refine_distortion
        bo.refine_principal_point = False
        bo.ceres.loss_function_type = getattr(pc.LossFunctionType, loss)
        bo.ceres.loss_function_scale = 1.0
        so = bo.ceres.solver_options
        so.max_num_iterations = int(max_iterations)
        # Ceres' own default: stop once an iteration improves the cost by less than 1e-6
        # relative (pycolmap sets 0, i.e. run to the iteration cap).
        so.function_tolerance = 1e-6
        so.num_threads = opt.num_threads
        cfg = pc.BundleAdjustmentConfig()
        for f in frames:
            cfg.add_image(f + 1)
        for f in const:
            cfg.set_constant_rig_from_world_pose(f + 1)
        if not (refine_intrinsics or refine_distortion):
            cfg.set_constant_cam_intrinsics(1)
        tids = self._tracks_seen(frames)
        if extend:
            for pid in self.pid_of_track[tids].tolist():
                cfg.add_variable_point(pid)
        pc.create_default_bundle_adjuster(bo, cfg, self.rec).solve()
        for f in frames:
            self.R[f], self.t[f] = _Rt(self.rec.image(f + 1).cam_from_world())
        pts = self.rec.points3D
        for tid, pid in zip(tids.tolist(), self.pid_of_track[tids].tolist(), strict=True):
            self.X[tid] = pts[pid].xyz

    def _tracks_seen(self, frames: list[int]) -> np.ndarray:
        tr = self.ctx.tracks.track_of
        seen = [tr[f][self.linked[f]] for f in frames]
        return np.unique(np.concatenate(seen)) if seen else np.zeros(0, np.int64)

    def _filter(self, frames: list[int]) -> int:
        """Drop observations in `frames` that reproject worse than the threshold."""
        thr = self.ctx.options.max_reproj_error_px
        tr = self.ctx.tracks.track_of
        removed = 0
        for f in frames:
            kp = np.flatnonzero(self.linked[f])
            if not len(kp):
                continue
            tids = tr[f][kp]
            err = self._reproj_error(np.full(len(kp), f), kp, self.X[tids])
            for k, tid in zip(
                kp[~(err <= thr)].tolist(), tids[~(err <= thr)].tolist(), strict=True
            ):
                if not self.linked[f][k]:
                    continue  # the point went with an earlier deletion
                pid = int(self.pid_of_track[tid])
                self.rec.delete_observation(f + 1, k)
                self.linked[f][k] = False
                removed += 1
                if not self.rec.exists_point3D(pid):
                    self._forget(tid, pid)
        return removed

    def _forget(self, tid: int, pid: int) -> None:
        fr, kp = self.ctx.tracks.observations(tid)
        self.linked_set(fr, kp, False)
        self.pid_of_track[tid] = -1
        self.track_of_pid.pop(pid, None)
        self.X[tid] = np.nan

    def _rescale(self) -> None:
        """Similarity taking the model to the initial pair's metric baseline (a gauge choice)."""
        a, b = self.initial_pair
        ca = -self.R[a].T @ self.t[a]
        cb = -self.R[b].T @ self.t[b]
        d = float(np.linalg.norm(cb - ca))
        if d <= 0 or not np.isfinite(d):
            return
        self._transform(self.scale_m / d, np.eye(3), np.zeros(3))

    def _transform(self, s: float, R: np.ndarray, t: np.ndarray) -> None:
        """Apply x_new = s (R x_old + t) to the model and its mirror."""
        pc = self.pc
        self.rec.transform(pc.Sim3d(s, pc.Rotation3d(R), s * np.asarray(t, np.float64)))
        reg = np.flatnonzero(self.registered)
        for f in reg:
            self.R[f], self.t[f] = _Rt(self.rec.image(int(f) + 1).cam_from_world())
        has = self.pid_of_track >= 0
        self.X[has] = s * (self.X[has] @ R.T + t)

    def lens_ba(self) -> bool:
        """With refine_distortion and lens_ba_growth: a global BA that refines the lens, when
        the segment has grown enough since the last one (see SequenceOptions). Returns
        whether it ran."""
        opt = self.ctx.options
        n = len(self.order)
        if not (self.refines_lens and opt.lens_ba_growth) or n < self.next_lens_ba:
            return False
        self.next_lens_ba = max(n + 1, int(np.ceil(n * opt.lens_ba_growth)))
        frames = sorted(self.order)
        self._with_distortion_terms()
        self._bundle_adjust(
            frames,
            const=[self.initial_pair[0]],
            max_iterations=opt.global_ba_max_iterations,
            refine_distortion=True,
        )
        self._adopt_distortion()
        self._filter(frames)
        return True

    @property
    def refines_lens(self) -> bool:
        """Whether the bundle adjustments refine the lens: asked, not refused, and the
        segment has the frames to constrain it."""
        return (
            bool(self.ctx.options.refine_distortion)
            and self.lens_refused is None
            and len(self.order) >= _LENS_BA_MIN_FRAMES
        )

    def global_ba(self) -> None:
        opt = self.ctx.options
        frames = sorted(self.order)
        a = self.initial_pair[0]
        if self.refines_lens:
            self._with_distortion_terms()
        for k in range(2):
            refine = self.refines_lens
            self._bundle_adjust(
                frames,
                const=[a],
                max_iterations=opt.global_ba_max_iterations,
                loss="SOFT_L1" if k == 0 else "TRIVIAL",
                refine_intrinsics=opt.refine_intrinsics and k == 1,
                refine_distortion=refine,
            )
            if refine:
                self._adopt_distortion()
            self._filter(frames)
        self._rescale()
        f0 = frames[0]  # the world becomes the first registered frame's camera
        self._transform(1.0, self.R[f0].copy(), self.t[f0].copy())

    def _with_distortion_terms(self) -> None:
        """Give a camera without distortion terms OpenCV's k1, k2, p1, p2 (zero) to refine."""
        cam = self.rec.cameras[1]
        if cam.model.name != "PINHOLE":
            return
        fx, fy, cx, cy = np.asarray(cam.params, np.float64)
        self.rec.cameras[1] = self.pc.Camera(
            model="OPENCV", width=cam.width, height=cam.height,
            params=np.array([fx, fy, cx, cy, 0.0, 0.0, 0.0, 0.0]), camera_id=1,
        )  # fmt: skip

    def _adopt_distortion(self) -> None:
        """Take the distortion the BA refined into the shared context: the camera, and every
        frame's undistorted keypoints (the reprojection checks compare with them)."""
        from quadavoid.calib import Camera

        params = np.asarray(self.rec.cameras[1].params, np.float64)
        old = self.ctx.camera
        given = self.ctx.calibration.dist
        shift, unfolded = lens_shift_px(old.K, params[4:], old.width, old.height, given)
        limit = _LENS_MAX_SHIFT * float(np.hypot(old.width, old.height))
        if not unfolded or shift > limit:
            what = "folds the frame" if not unfolded else (
                f"puts a point of the frame {shift:.0f} px from where the calibration's lens"
                f" does (limit {limit:.0f})"
            )  # fmt: skip
            self._refuse_lens(
                f"the refined distortion {what}, at {len(self.order)} frames; the segment keeps"
                " the lens it had"
            )
            return
        self.ctx.camera = cam = Camera(old.K, params[4:], old.width, old.height)
        self.ctx.undistorted = [cam.undistort_pixels(f.keypoints) for f in self.ctx.features]
        self.ctx.refresh_undistorted()
        self.distortion = tuple(float(d) for d in params[4:])
        self.distortion_shift_px = shift

    def _refuse_lens(self, why: str) -> None:
        """Put the shared camera's lens back and bundle-adjust the segment with it; no
        further refinement in this segment."""
        self.lens_refused = why
        self.rec.cameras[1] = colmap_camera(self.ctx.camera)
        self._bundle_adjust(
            sorted(self.order),
            const=[self.initial_pair[0]],
            max_iterations=self.ctx.options.global_ba_max_iterations,
        )

    # -- result --------------------------------------------------------------------------
    def result(self, end_reason: str) -> Segment:
        ctx = self.ctx
        frames = sorted(self.order)
        T = np.tile(np.eye(4), (len(frames), 1, 1))
        for k, f in enumerate(frames):
            T[k, :3, :3] = self.R[f].T
            T[k, :3, 3] = -self.R[f].T @ self.t[f]
        tids = np.flatnonzero(self.pid_of_track >= 0)
        lengths = np.zeros(len(tids), np.int64)
        tr = ctx.tracks.track_of
        pos = np.full(len(self.pid_of_track), -1, np.int64)
        pos[tids] = np.arange(len(tids))
        colors = np.zeros((len(tids), 3), np.uint8)
        colored = np.zeros(len(tids), bool)
        sq_err: list[np.ndarray] = []
        for f in frames:
            kp = np.flatnonzero(self.linked[f])
            tf = tr[f][kp]
            np.add.at(lengths, pos[tf], 1)
            sq_err.append(self._reproj_error(np.full(len(kp), f), kp, self.X[tf]) ** 2)
            new = ~colored[pos[tf]]
            if new.any():
                img = ctx.image_bgr(f)
                colors[pos[tf[new]]] = _colors_at(img, ctx.features[f].keypoints[kp[new]])
                colored[pos[tf[new]]] = True
        pts = self.rec.points3D
        for p, pid in enumerate(self.pid_of_track[tids].tolist()):
            pts[pid].color = colors[p]
        allerr = np.concatenate(sq_err) if sq_err else np.zeros(0)
        rms = float(np.sqrt(allerr.mean())) if allerr.size else None
        return Segment(
            index=self.index,
            initial_pair=self.initial_pair,
            scale_m=self.scale_m,
            scale_source=self.scale_source,
            frames=frames,
            end_reason=end_reason,
            reconstruction=self.rec,
            T_world_from_cam=T,
            points=self.X[tids].copy(),
            colors=colors,
            track_lengths=lengths,
            point_first_frame=self.first_frame_of_track[tids].copy(),
            reprojection_rms_px=rms,
            distortion=self.distortion,
            distortion_shift_px=self.distortion_shift_px,
            lens_refused=self.lens_refused,
        )


def _colors_at(image_bgr: np.ndarray | None, pixels: np.ndarray) -> np.ndarray:
    from quadavoid.recon.export import colors_at

    return colors_at(image_bgr, pixels)


@dataclass
class _Context:
    """What every segment shares: features, matches, tracks, camera, options, ground truth."""

    names: list[str]
    camera: Any
    features: list[Features]
    undistorted: list[np.ndarray]
    matches: dict[tuple[int, int], np.ndarray]
    tracks: Tracks
    options: SequenceOptions
    poses: np.ndarray | None  # (N, 4, 4) T_world_from_cam ground truth, metric
    image_bgr: Callable[[int], np.ndarray | None]
    calibration: Any = field(init=False)  # the camera as given (`camera` takes refined lenses)
    offsets: np.ndarray = field(init=False)
    und_flat: np.ndarray = field(init=False)
    taken: np.ndarray = field(init=False)  # (N,) registered in an earlier segment

    def __post_init__(self) -> None:
        self.calibration = self.camera
        self.taken = np.zeros(len(self.features), bool)
        self.offsets = np.concatenate([[0], np.cumsum([len(f) for f in self.features])])
        self.refresh_undistorted()

    def refresh_undistorted(self) -> None:
        """Rebuild the flat copy of ``undistorted`` (after the camera changed)."""
        self.und_flat = (
            np.concatenate(self.undistorted) if self.undistorted else np.zeros((0, 2))
        ).reshape(-1, 2)

    @property
    def num_frames(self) -> int:
        return len(self.features)

    def undistorted_at(self, frames: np.ndarray, kps: np.ndarray) -> np.ndarray:
        return self.und_flat[self.offsets[frames] + kps]

    def gather(
        self, tids: np.ndarray, frame_ok: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Observations of tracks (P,) padded to (P, V): frames, keypoints, mask of those in
        frames where ``frame_ok``."""
        tr = self.tracks
        starts, ends = tr.start[tids], tr.start[tids + 1]
        lens = ends - starts
        V = int(lens.max()) if len(lens) else 0
        col = np.arange(V)
        inside = col[None, :] < lens[:, None]  # (P, V)
        idx = np.where(inside, starts[:, None] + col[None, :], 0)
        frames = tr.obs_frame[idx]
        kps = tr.obs_keypoint[idx]
        mask = inside & frame_ok[frames]
        return frames, kps, mask

    def initial_scale(self, a: int, b: int) -> tuple[float, str]:
        if self.options.baseline_m is not None:
            return float(self.options.baseline_m), "baseline_m"
        if self.poses is not None:
            d = float(np.linalg.norm(self.poses[b, :3, 3] - self.poses[a, :3, 3]))
            if d > 0:
                return d, "ground truth"
        return 1.0, "up to scale"


def reconstruct_sequence_model(
    scene: Any,
    camera: Any | None = None,
    options: SequenceOptions | None = None,
    progress: Progress | None = None,
) -> SequenceModelReport:
    """One model of the whole sequence (see the module docstring); never raises on frames
    that cannot be registered: they are reported, and the model goes on in a new segment.

    Args:
        scene: a :class:`quadavoid.datasets.Scene` (duck-typed: ``names``, ``image(i)``,
            ``image_bgr(i)``, ``poses``, ``metric``, ``timestamps``, ``camera``).
        camera: the camera of every frame (default ``scene.camera``).
        options: :class:`SequenceOptions`.
        progress: called as ``progress(stage, done, total)``.
    """
    cam = camera if camera is not None else scene.camera
    opt = (options or SequenceOptions()).resolved(cam)
    n = len(scene)
    if n < 2:
        raise ReconstructionError(f"a sequence needs at least 2 frames, the scene has {n}")
    if opt.out_dir is not None:
        check_outputs(opt.out_dir, force=opt.force)  # before any work
    wall0 = time.perf_counter()
    lap = Laps()  # lap("stage") adds the wall time since the previous lap
    times = lap.times

    feats = []
    for i in range(n):
        feats.append(extract_features(scene.image(i), opt.features))
        if progress is not None:
            progress("features", i + 1, n)
    und = [cam.undistort_pixels(f.keypoints) for f in feats]
    lap("features")
    matches = match_sequence(feats, und, opt.overlap, opt.matching, opt.verify, progress)
    matches.update(
        match_weak_frames(
            feats,
            und,
            matches,
            opt.overlap,
            opt.min_pnp_inliers,
            opt.matching,
            opt.verify,
            progress,
        )
    )
    lap("matching")
    tracks = build_tracks([len(f) for f in feats], matches)
    lap("tracks")
    poses = scene.poses if getattr(scene, "metric", True) else None
    ctx = _Context(list(scene.names), cam, feats, und, matches, tracks, opt, poses, scene.image_bgr)
    status = [FrameStatus(i, ctx.names[i]) for i in range(n)]
    segments: list[Segment] = []
    reasons: dict[int, str] = {}
    tried: set[int] = set()
    reg_count = 0
    times["mapping"] = 0.0
    times["bundle_adjustment"] = 0.0
    while True:
        free = [f for f in range(n - 1) if not ctx.taken[f] and f not in tried]
        if not free:
            break
        start = free[0]
        tried.add(start)
        mapper = _SegmentMapper(len(segments), start, ctx)
        why = mapper.initialize()
        if why:
            reasons.setdefault(start, f"no initial pair from frame {start}: {why}")
            continue
        reg_count += 2
        if progress is not None:
            progress("register", reg_count, n)
        while True:
            f = mapper.next_candidate()
            if f is None:
                break
            why = mapper.register(f)
            if why:
                mapper.failed[f] = why
                continue
            mapper.extend(f)
            t_ba = time.perf_counter()
            mapper.local_ba()
            mapper.lens_ba()
            times["bundle_adjustment"] += time.perf_counter() - t_ba
            reg_count += 1
            if progress is not None:
                progress("register", reg_count, n)
        t_ba = time.perf_counter()
        mapper.global_ba()
        times["bundle_adjustment"] += time.perf_counter() - t_ba
        reasons.update(mapper.failed)
        left = [f for f in range(n) if not ctx.taken[f] and not mapper.registered[f]]
        if not left:
            end_reason = "every frame is registered"
        else:
            f = left[0]
            why = mapper.failed.get(f, "it shares no track or verified match with the model")
            end_reason = f"{len(left)} frames not in this segment; first, frame {f}: {why}"
        seg = mapper.result(end_reason)
        for f in seg.frames:
            status[f].segment = seg.index
            status[f].method, status[f].inliers = mapper.status[f]
            ctx.taken[f] = True
        segments.append(seg)
    for s_ in status:
        if s_.segment is None:
            s_.reason = reasons.get(
                s_.index, "no segment could start from it (it is the last free frame)"
            )
    lap("mapping")
    times["mapping"] -= times["bundle_adjustment"]
    ts = getattr(scene, "timestamps", None)
    timestamps = np.arange(n, dtype=np.float64) if ts is None else np.asarray(ts, np.float64)
    report = SequenceModelReport(
        frames=n,
        segments=segments,
        frame_status=status,
        num_tracks=len(tracks),
        wall_s=time.perf_counter() - wall0,
        time_s=times,
        timestamps=timestamps,
        settings={
            "first_octave": opt.features.first_octave,
            "refine_distortion": opt.refine_distortion,
            "overlap": opt.overlap,
        },
    )
    gt = scene.poses
    main = report.main
    if gt is not None and main is not None:
        report.metrics = trajectory_metrics(
            main.T_world_from_cam, gt[main.frames], opt.rpe_delta_frames
        )
    if main is not None:
        from quadavoid.recon.sfm_covariance import estimate_camera_covariances

        t_cov = time.perf_counter()
        report.covariance = estimate_camera_covariances(
            main.reconstruction, {f + 1: f for f in main.frames}
        )
        times["covariance"] = time.perf_counter() - t_cov
    if opt.check_pycolmap:
        report.pycolmap = _pycolmap_check(scene, cam, opt, gt, progress)
    if opt.out_dir is not None:
        write_sequence_outputs(
            opt.out_dir,
            report,
            attitude_rad=opt.attitude_rad,
            position_m=opt.position_m,
            rerun=opt.rerun_path or opt.rerun,
            camera=cam,
            image_bgr=scene.image_bgr,
            force=opt.force,
        )
    elif opt.rerun_path is not None and main is not None:
        from quadavoid.recon.sequence_io import write_sequence_rerun

        path = write_sequence_rerun(opt.rerun_path, report, cam, scene.image_bgr, force=opt.force)
        report.files["rerun"] = str(path)
    return report


def _pycolmap_check(
    scene: Any, camera: Any, opt: SequenceOptions, gt: np.ndarray | None, progress: Any
) -> dict[str, Any]:
    """pycolmap's incremental mapper on the same images, scored the same way."""
    from quadavoid.recon.colmap_mapper import run_incremental_mapper

    if progress is not None:
        progress("pycolmap", 0, 1)
    run = run_incremental_mapper(
        [f.path for f in scene.frames],
        camera,
        first_octave=opt.pycolmap_first_octave,
        overlap=opt.overlap,
        num_threads=opt.num_threads,
        seed=opt.seed,
    )
    if progress is not None:
        progress("pycolmap", 1, 1)
    out: dict[str, Any] = {
        "first_octave": opt.pycolmap_first_octave,
        "registered": len(run.T_world_from_cam),
        "models": run.num_models,
        "points": run.num_points,
        "mean_track_length": run.mean_track_length,
        "reprojection_rms_px": run.reprojection_rms_px,
        "wall_s": run.wall_s,
        "time_s": dict(run.time_s),
    }
    if gt is not None and len(run.T_world_from_cam) >= 3:
        frames = sorted(run.T_world_from_cam)
        T = np.stack([run.T_world_from_cam[f] for f in frames])
        out.update(trajectory_metrics(T, gt[frames], opt.rpe_delta_frames))
    return out
