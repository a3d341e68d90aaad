"""Real worlds from a sequence model, judged against geometry the vehicle never saw.

A sequence model (:func:`quadavoid.recon.sfm.reconstruct_sequence_model`: cameras, points and
their tracks) is split by frames into two interleaved sets that share the model's poses (frames
of even and odd index). Every track is triangulated twice, from its observations in each set
only (Eq. 3–4 stacked, :func:`quadavoid.recon.multiview.triangulate_multiview`; views that
reproject badly dropped, points seen under too small a ray angle or too far dropped):

* the **vision set**'s points are what the vehicle's camera can see (field of view, a z-buffer
  against the vision points themselves, pixel noise, dropout; then the same triangulation from
  odometry and Eq. 6 as in synthetic scenes, :class:`quadavoid.sim.vision.PointsVision`);
* the **judge set**'s points (same poses, other images, their own pixel noise) are the obstacle
  truth: a voxel occupancy (:class:`VoxelOccupancy`) against which collisions and clearance are
  measured. The fitted ground is not an obstacle (the vehicle flies level above it).

The base frame (z up) comes from the ground: a plane fitted (open3d RANSAC) to the points below
the cameras; its normal is up and it is z = 0. Without a ground (an object on a turntable, a
black background) up is the normal of the plane through the camera centres and the start camera
is put at :data:`FALLBACK_HEIGHT_M`. x is the first camera's optical axis made horizontal.

The **covered region** is where the sequence saw: the horizontal cells crossed by rays from the
cameras to the points at flight altitude (seen free) and the cells holding such points (seen
occupied). Time the vehicle spends outside it is reported (``outside_model_s``), never counted
as free space.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadavoid.calib import Camera
from quadavoid.datasets.scene import DatasetError
from quadavoid.datasets.world import CameraPath, Obstacle, Quad, SurfacePoints
from quadavoid.errors import OptionsError
from quadavoid.frames import invert_pose, yaw_from_heading
from quadavoid.recon.multiview import max_triangulation_angle, triangulate_multiview

FALLBACK_HEIGHT_M = 3.0  # without a ground, the first camera is at least this high (the paper's A)
_COLMAP_SHIFT = 0.5  # COLMAP's pixel centre of the top-left pixel minus OpenCV's


@dataclass(frozen=True)
class JudgeOptions:
    """How the vision and judge sets are built from a model, and how the judge measures."""

    # Frames whose index modulo 2 equals this are the vision set; the others are the judge.
    vision_parity: int = 0
    min_views: int = 2  # observations a point needs within its set
    max_reproj_error_px: float = 2.0  # views reprojecting worse are dropped, the point solved again
    min_tri_angle_deg: float = 1.0  # largest ray angle below which a point's depth is noise
    max_range_m: float = 40.0  # points farther than this from every camera that saw them drop
    # Occupancy voxel edge. 0.2 m: below the vehicle radius (0.3 m), so a collision is never
    # decided by quantisation alone, and near the judge points' own depth noise at 10 m (KITTI:
    # σ_z ≈ z² σ_px / (f b) ≈ 0.14 m for 1 m of baseline at 0.5 px), so finer cells would only
    # resolve noise.
    voxel_m: float = 0.2
    # A judge voxel counts when it and its 26 neighbours hold at least this many judge points:
    # a lone point (a bad match that passed the filters) does not make an obstacle.
    min_voxel_points: int = 2
    ground_margin_m: float = 0.3  # points lower than this above the ground are the ground
    cover_cell_m: float = 0.5  # horizontal cell of the covered region
    cover_band_m: float = 1.5  # rays to points within this of flight altitude carve free space
    # Occlusion among the vision points (the vehicle's camera): a z-buffer of cells this many
    # pixels wide; a point is hidden behind the nearest point of the window × window cells
    # around its own when deeper than (1 + slack)·nearest + 0.5 m. A point the model's camera
    # observed in a frame was visible from that pose: against that ground truth the 3 × 3
    # window hides many visible points (a receding wall or car row hides its own far end
    # behind its near end), one cell few (tests/sim/test_real_sequence.py; rates and their
    # effect on flights in the README). 3 stays the default until a window of 1 is shown to
    # fly no worse.
    zbuffer_cell_px: int = 8
    zbuffer_window: int = 3
    zbuffer_slack: float = 0.1

    def __post_init__(self) -> None:
        if self.vision_parity not in (0, 1):
            raise OptionsError("vision_parity", f"must be 0 or 1, got {self.vision_parity!r}")
        if self.min_views < 2:
            raise OptionsError("min_views", f"must be ≥ 2, got {self.min_views}")
        for name in (
            "max_reproj_error_px",
            "min_tri_angle_deg",
            "max_range_m",
            "voxel_m",
            "cover_cell_m",
            "cover_band_m",
        ):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise OptionsError(name, f"must be finite and > 0, got {v!r}")
        for name in ("ground_margin_m", "zbuffer_slack"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise OptionsError(name, f"must be finite and ≥ 0, got {v!r}")
        if self.min_voxel_points < 1:
            raise OptionsError("min_voxel_points", f"must be ≥ 1, got {self.min_voxel_points}")
        if self.zbuffer_cell_px < 1:
            raise OptionsError("zbuffer_cell_px", f"must be ≥ 1, got {self.zbuffer_cell_px}")
        if self.zbuffer_window < 1 or self.zbuffer_window % 2 == 0:
            raise OptionsError("zbuffer_window", f"must be odd and ≥ 1, got {self.zbuffer_window}")


# ------------------------------------------------------------------------------------------
# The model's observations
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ModelObservations:
    """A sequence model as arrays: registered frames, their poses, every track's pixels."""

    camera: Camera
    frames: np.ndarray  # (F,) frame index of each registered image, ascending
    names: tuple[str, ...]  # (F,) image names
    T_model_from_cam: np.ndarray  # (F, 4, 4) camera-to-model poses
    obs_track: np.ndarray  # (O,) which track (0..T-1) each observation belongs to
    obs_row: np.ndarray  # (O,) row into ``frames`` of each observation
    obs_px: np.ndarray  # (O, 2) undistorted pixels (OpenCV convention)
    num_tracks: int

    @property
    def centres(self) -> np.ndarray:
        return self.T_model_from_cam[:, :3, 3]


def camera_from_colmap(cam: Any) -> Camera:
    """Our camera from a pycolmap camera written by the sequence model (principal point back
    by COLMAP's 0.5 px shift). PINHOLE, SIMPLE_PINHOLE, OPENCV and FULL_OPENCV."""
    p = np.asarray(cam.params, dtype=np.float64)
    model = str(cam.model.name if hasattr(cam.model, "name") else cam.model).split(".")[-1]
    if model == "SIMPLE_PINHOLE":
        fx = fy = p[0]
        cx, cy, dist = p[1], p[2], np.zeros(0)
    elif model in ("PINHOLE", "OPENCV", "FULL_OPENCV"):
        fx, fy, cx, cy = p[:4]
        dist = p[4:]
    else:
        raise DatasetError(f"camera model {model} is not one the sequence model writes")
    if dist.size and not np.any(dist):
        dist = np.zeros(0)
    K = np.array([[fx, 0.0, cx - _COLMAP_SHIFT], [0.0, fy, cy - _COLMAP_SHIFT], [0.0, 0.0, 1.0]])
    return Camera(K, dist, int(cam.width), int(cam.height))


def model_observations(reconstruction: Any, camera: Camera | None = None) -> ModelObservations:
    """Read a pycolmap reconstruction (image id = frame + 1, as the sequence model writes)."""
    rec = reconstruction
    cams = list(rec.cameras.values())
    if not cams or rec.num_reg_images() < 2:
        raise DatasetError("the model has fewer than two registered images")
    cam = camera if camera is not None else camera_from_colmap(cams[0])
    image_ids = sorted(rec.reg_image_ids())
    frames = np.array([i - 1 for i in image_ids], np.int64)
    row_of = {iid: k for k, iid in enumerate(image_ids)}
    T = np.zeros((len(image_ids), 4, 4))
    names = []
    for k, iid in enumerate(image_ids):
        im = rec.image(iid)
        cfw = im.cam_from_world()
        M = np.eye(4)
        M[:3, :3] = np.asarray(cfw.rotation.matrix())
        M[:3, 3] = np.asarray(cfw.translation)
        T[k] = invert_pose(M)
        names.append(im.name)
    tracks, rows, px = [], [], []
    xy_of = {iid: None for iid in image_ids}
    for t_index, pid in enumerate(sorted(rec.point3D_ids())):
        for el in rec.point3D(pid).track.elements:
            iid = int(el.image_id)
            if iid not in row_of:
                continue
            if xy_of[iid] is None:
                im = rec.image(iid)
                xy_of[iid] = np.array([p.xy for p in im.points2D], dtype=np.float64)
            tracks.append(t_index)
            rows.append(row_of[iid])
            px.append(xy_of[iid][int(el.point2D_idx)])
    if not tracks:
        raise DatasetError("the model has no points")
    obs_px = np.asarray(px) - _COLMAP_SHIFT
    obs_row = np.asarray(rows, np.int64)
    und = np.empty_like(obs_px)
    und[:] = cam.undistort_pixels(obs_px) if cam.has_distortion else obs_px
    return ModelObservations(
        camera=cam,
        frames=frames,
        names=tuple(names),
        T_model_from_cam=T,
        obs_track=np.asarray(tracks, np.int64),
        obs_row=obs_row,
        obs_px=und,
        num_tracks=int(max(tracks) + 1),
    )


def triangulate_set(
    obs: ModelObservations, rows: np.ndarray, options: JudgeOptions
) -> tuple[np.ndarray, np.ndarray]:
    """Points triangulated from the observations in the frames ``rows`` only (Eq. 3–4 over all
    of them, views that disagree dropped once), filtered by reprojection, angle and range.

    Returns (points (P, 3) in the model frame, track ids (P,))."""
    use = np.isin(obs.obs_row, rows)
    tr, rw, px = obs.obs_track[use], obs.obs_row[use], obs.obs_px[use]
    order = np.lexsort((rw, tr))
    tr, rw, px = tr[order], rw[order], px[order]
    tids, start, counts = np.unique(tr, return_index=True, return_counts=True)
    keep = counts >= options.min_views
    tids, start, counts = tids[keep], start[keep], counts[keep]
    if not len(tids):
        return np.zeros((0, 3)), np.zeros(0, np.int64)
    V = int(counts.max())
    col = np.arange(V)
    mask = col[None, :] < counts[:, None]  # (P, V)
    idx = np.where(mask, start[:, None] + col[None, :], 0)
    rows_pv = rw[idx]  # (P, V)
    px_pv = px[idx]  # (P, V, 2)
    T_cam_from_model = invert_pose(obs.T_model_from_cam)  # (F, 4, 4)
    M_all = obs.camera.K @ T_cam_from_model[:, :3, :]  # (F, 3, 4)
    M = M_all[rows_pv]  # (P, V, 3, 4)
    # An outlier drags the linear solution off every view: drop each point's worst view while
    # it is over the threshold, solving again each time (at most three views dropped).
    for k in range(4):
        X = triangulate_multiview(M, px_pv, mask)
        Xh = np.concatenate([np.nan_to_num(X), np.ones((len(X), 1))], axis=1)
        proj = np.einsum("pvij,pj->pvi", M, Xh)  # (P, V, 3)
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = proj[..., :2] / proj[..., 2:3]
            err = np.linalg.norm(uv - px_pv, axis=-1)
        err = np.where((proj[..., 2] > 0) & np.isfinite(err), err, np.inf)
        err = np.where(mask, err, -1.0)
        worst = err.argmax(axis=1)
        over = err[np.arange(len(err)), worst] > options.max_reproj_error_px
        if k == 3 or not over.any():
            break
        mask[np.flatnonzero(over), worst[over]] = False
    ok = (mask.sum(1) >= options.min_views) & np.all(np.isfinite(X), axis=1) & ~over
    centres = obs.centres[rows_pv]  # (P, V, 3)
    angle = np.degrees(max_triangulation_angle(centres, np.nan_to_num(X), mask))
    ok &= angle >= options.min_tri_angle_deg
    dist = np.linalg.norm(centres - np.nan_to_num(X)[:, None, :], axis=-1)
    nearest = np.where(mask, dist, np.inf).min(axis=1)
    ok &= nearest <= options.max_range_m
    return X[ok], tids[ok]


# ------------------------------------------------------------------------------------------
# Occupancy and covered region
# ------------------------------------------------------------------------------------------


class VoxelOccupancy:
    """Occupied voxels of edge ``voxel_m`` (a voxel hash: integer keys of the points' cells);
    :meth:`distance` is the exact Euclidean distance to the nearest occupied voxel's box."""

    def __init__(self, points: np.ndarray, voxel_m: float, min_points: int = 1):
        from scipy.spatial import cKDTree

        self.voxel_m = float(voxel_m)
        pts = np.asarray(points, np.float64).reshape(-1, 3)
        keys = np.floor(pts / self.voxel_m).astype(np.int64)
        cells, counts = np.unique(keys, axis=0, return_counts=True)
        if min_points > 1 and len(cells):
            # support of a cell: points in it and its 26 neighbours
            tree = cKDTree(cells.astype(np.float64))
            nb = tree.query_ball_point(cells.astype(np.float64), r=math.sqrt(3) + 1e-6)
            support = np.array([counts[n].sum() for n in nb])
            cells = cells[support >= min_points]
        self.cells = cells  # (C, 3) int
        self.centres = (cells + 0.5) * self.voxel_m  # (C, 3)
        self.tree = cKDTree(self.centres) if len(cells) else None

    def __len__(self) -> int:
        return len(self.cells)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(N,) distance from points (N, 3) to the nearest occupied voxel (0 inside one)."""
        pts = np.atleast_2d(np.asarray(points, np.float64))
        if self.tree is None:
            return np.full(len(pts), np.inf)
        k = min(8, len(self.cells))
        _, idx = self.tree.query(pts, k=k)
        idx = idx.reshape(len(pts), k)
        half = self.voxel_m / 2
        gap = np.maximum(np.abs(pts[:, None, :] - self.centres[idx]) - half, 0.0)  # (N, k, 3)
        return np.linalg.norm(gap, axis=-1).min(axis=1)


@dataclass(frozen=True)
class Coverage:
    """The horizontal region the sequence saw (cells of ``cell_m``)."""

    origin: np.ndarray  # (2,) lower-left corner, base frame
    cell_m: float
    free: np.ndarray  # (H, W) bool: crossed by a ray to a point at flight altitude
    occupied: np.ndarray  # (H, W) bool: holds such a point

    @property
    def covered(self) -> np.ndarray:
        return self.free | self.occupied

    def index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ij = np.floor((np.atleast_2d(xy)[:, :2] - self.origin) / self.cell_m).astype(np.int64)
        inside = (ij[:, 0] >= 0) & (ij[:, 1] >= 0)
        inside &= (ij[:, 0] < self.free.shape[1]) & (ij[:, 1] < self.free.shape[0])
        return (
            ij[:, 1].clip(0, self.free.shape[0] - 1),
            ij[:, 0].clip(0, self.free.shape[1] - 1),
            inside,
        )

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """(N,) whether points (N, ≥2) lie in a covered cell."""
        r, c, inside = self.index(xy)
        return inside & self.covered[r, c]

    def centres(self, mask: np.ndarray) -> np.ndarray:
        r, c = np.nonzero(mask)
        return self.origin + (np.column_stack([c, r]) + 0.5) * self.cell_m


def carve_coverage(
    centres_per_ray: np.ndarray, points_per_ray: np.ndarray, cell_m: float
) -> Coverage:
    """Cells crossed by the horizontal projections of rays camera → point (the last cell of
    each ray, which holds the point, is occupied, not free)."""
    a, b = centres_per_ray[:, :2], points_per_ray[:, :2]
    lo = np.minimum(a.min(0), b.min(0)) - 2 * cell_m
    hi = np.maximum(a.max(0), b.max(0)) + 2 * cell_m
    W, H = (np.ceil((hi - lo) / cell_m).astype(int) + 1).tolist()
    free = np.zeros((H, W), bool)
    occupied = np.zeros((H, W), bool)
    length = np.linalg.norm(b - a, axis=1)
    step = cell_m / 2
    chunk = 20000
    for s in range(0, len(a), chunk):
        aa, bb, ll = a[s : s + chunk], b[s : s + chunk], length[s : s + chunk]
        n = np.maximum((ll - cell_m) / step, 0).astype(int)
        nmax = int(n.max()) if len(n) else 0
        if nmax:
            f = np.arange(nmax)[None, :] * step / np.maximum(ll[:, None], 1e-9)
            valid = np.arange(nmax)[None, :] < n[:, None]
            pts = aa[:, None, :] + f[..., None] * (bb - aa)[:, None, :]
            ij = np.floor((pts[valid] - lo) / cell_m).astype(int)
            free[ij[:, 1], ij[:, 0]] = True
        ij = np.floor((bb - lo) / cell_m).astype(int)
        occupied[ij[:, 1], ij[:, 0]] = True
    return Coverage(lo, cell_m, free, occupied)


# ------------------------------------------------------------------------------------------
# The base frame
# ------------------------------------------------------------------------------------------


def fit_ground(
    points: np.ndarray, centres: np.ndarray, up_guess: np.ndarray, seed: int = 0
) -> tuple[np.ndarray, float] | None:
    """The ground plane (unit normal n pointing up, offset c: n·x = c) under the cameras, from
    points at least 0.5 m below them within 10 m of the trajectory (open3d RANSAC), or None
    when too few points lie on one plane."""
    import open3d as o3d
    from scipy.spatial import cKDTree

    up = up_guess / np.linalg.norm(up_guess)
    tree = cKDTree(centres)
    d, nearest = tree.query(points)
    below = (centres[nearest] - points) @ up
    cand = points[(below > 0.5) & (d < 10.0)]
    if len(cand) < 50:
        return None
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cand))
    o3d.utility.random.seed(seed)
    plane, inliers = pc.segment_plane(0.1, 3, 500)
    n = np.asarray(plane[:3], np.float64)
    c = -float(plane[3])
    norm = np.linalg.norm(n)
    n, c = n / norm, c / norm
    if n @ up < 0:
        n, c = -n, -c
    if len(inliers) < 30 or n @ up < math.cos(math.radians(30)):
        return None
    return n, c


def _plane_normal(points: np.ndarray) -> np.ndarray:
    centred = points - points.mean(0)
    return np.linalg.svd(centred, full_matrices=False)[2][-1]


def base_from_model(
    obs: ModelObservations, points: np.ndarray, seed: int = 0
) -> tuple[np.ndarray, dict[str, Any]]:
    """``T_base_from_model`` (4, 4) rigid: z up, the ground at z = 0 (see the module text)."""
    T = obs.T_model_from_cam
    up_guess = -T[:, :3, 1].mean(0)  # camera y points down in OpenCV's convention
    ground = fit_ground(points, obs.centres, up_guess, seed)
    if ground is not None:
        up, c = ground
        source = "ground plane"
    else:
        up = _plane_normal(obs.centres) if len(obs.centres) >= 3 else up_guess
        if up @ up_guess < 0:
            up = -up
        up = up / np.linalg.norm(up)
        # No ground: z = 0 under the lowest points (1st percentile), so that nothing is
        # taken for ground, but never less than FALLBACK_HEIGHT_M below the first camera.
        low = float(np.percentile(points @ up, 1)) if len(points) else float(obs.centres[0] @ up)
        c = min(low, float(obs.centres[0] @ up) - FALLBACK_HEIGHT_M)
        source = "plane of the camera centres (no ground found)"
    axis = T[0, :3, 2] - (T[0, :3, 2] @ up) * up
    if np.linalg.norm(axis) < 1e-6:
        axis = np.cross(up, [1.0, 0.0, 0.0])
    x = axis / np.linalg.norm(axis)
    y = np.cross(up, x)
    R = np.stack([x, y, up])  # rows: base axes in the model frame
    origin = obs.centres[0] - (obs.centres[0] @ up - c) * up  # ground point below camera 0
    M = np.eye(4)
    M[:3, :3] = R
    M[:3, 3] = -R @ origin
    return M, {"up_from": source}


# ------------------------------------------------------------------------------------------
# The real scene (built once) and its worlds (one per mission)
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RealScene:
    """Everything a mission in a sequence model needs, in the base frame."""

    name: str
    source: str
    camera: Camera
    frames: np.ndarray  # (F,) registered frame indices
    T_base_from_cam: np.ndarray  # (F, 4, 4)
    vision_frames: np.ndarray  # frame indices of the vision set
    judge_frames: np.ndarray  # ... of the judge set
    vision_points: np.ndarray  # (Pv, 3) base frame
    judge_points: np.ndarray  # (Pj, 3) base frame, the ground included
    occupancy: VoxelOccupancy  # judge points above the ground
    coverage: Coverage
    options: JudgeOptions
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def heights(self) -> np.ndarray:
        return self.T_base_from_cam[:, 2, 3]

    @property
    def flight_height_m(self) -> float:
        """The altitude campaign missions fly at: the cameras' median height."""
        return float(np.median(self.heights))

    def row_of(self, frame: int) -> int:
        hits = np.flatnonzero(self.frames == frame)
        if not len(hits):
            raise DatasetError(
                f"frame {frame} is not registered in the model (registered: {_ranges(self.frames)})"
            )
        return int(hits[0])

    def camera_pose(self, frame: int) -> tuple[np.ndarray, float]:
        """(position (3,), optical-axis heading rad) of a registered frame's camera."""
        T = self.T_base_from_cam[self.row_of(frame)]
        axis = T[:3, 2]
        return T[:3, 3].copy(), math.atan2(axis[1], axis[0])

    def world(
        self,
        start: np.ndarray,
        goal: np.ndarray,
        heading: float | None = None,
        name: str | None = None,
    ) -> SequenceWorld:
        """A mission from ``start`` to ``goal`` (base frame); the optical axis points along
        ``heading`` at the start (default: at the goal)."""
        start = np.asarray(start, np.float64)
        goal = np.asarray(goal, np.float64)
        if heading is None:
            heading = math.atan2(goal[1] - start[1], goal[0] - start[0])
        return SequenceWorld(
            name=name or self.name,
            description=(
                f"{len(self.vision_points)} vision points (frames of parity "
                f"{self.options.vision_parity}), {len(self.judge_points)} judge points, "
                f"{len(self.occupancy)} judge voxels of {self.options.voxel_m} m, "
                f"from {self.source}"
            ),
            camera=self.camera,
            path=CameraPath(start, goal, 2, float(yaw_from_heading(heading))),
            scene=self,
        )


@dataclass(frozen=True)
class SequenceWorld:
    """A mission inside a :class:`RealScene` (a :class:`~quadavoid.datasets.World`): vision
    sees the vision set, the judge set's occupancy decides collisions."""

    name: str
    description: str
    camera: Camera
    path: CameraPath
    scene: RealScene = field(repr=False)

    obstacles: tuple[Obstacle, ...] = field(default=(), init=False)
    quads: tuple[Quad, ...] = field(default=(), init=False)

    @property
    def cloud(self) -> np.ndarray:
        """The vision set's points (what the vehicle's camera can see)."""
        return self.scene.vision_points

    @property
    def judge_points(self) -> np.ndarray:
        return self.scene.judge_points

    @property
    def has_geometry(self) -> bool:
        return len(self.scene.occupancy) > 0

    @property
    def collision_model(self) -> str:
        o = self.scene.options
        return (
            f"the judge set's occupancy ({o.voxel_m} m voxels of points triangulated only "
            "from frames the vehicle's vision never used; the ground excluded)"
        )

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Distance (N,) from points to the judge occupancy."""
        return self.scene.occupancy.distance(points)

    def surface_points(self, density: float, rng: np.random.Generator) -> SurfacePoints:
        return SurfacePoints(self.scene.vision_points, None)

    def hidden(self, points: np.ndarray, seen: np.ndarray, pixels: np.ndarray,
               T_world_from_cam: np.ndarray) -> np.ndarray:  # fmt: skip
        """(N,) which of the ``seen`` points hide behind nearer seen points: a z-buffer of
        ``zbuffer_cell_px`` cells, a point deeper than (1 + slack)·(nearest depth in the window
        cells around it) + 0.5 m is hidden (sparse points stand in for the surfaces)."""
        from scipy.ndimage import minimum_filter

        o = self.scene.options
        out = np.zeros(len(points), bool)
        idx = np.flatnonzero(seen)
        if not len(idx):
            return out
        T_cw = invert_pose(T_world_from_cam)
        z = points[idx] @ T_cw[2, :3] + T_cw[2, 3]
        c = o.zbuffer_cell_px
        cols = (pixels[idx, 0] // c).astype(int)
        rows = (pixels[idx, 1] // c).astype(int)
        shape = (self.camera.height // c + 1, self.camera.width // c + 1)
        buf = np.full(shape, np.inf)
        np.minimum.at(buf, (rows, cols), z)
        near = minimum_filter(buf, size=o.zbuffer_window, mode="constant", cval=np.inf)[rows, cols]
        out[idx] = z > near * (1.0 + o.zbuffer_slack) + 0.5
        return out

    def flight_metrics(self, positions: np.ndarray, dt: float) -> dict[str, Any]:
        """What ``flight.json`` adds for a real scene: both clearances, named, and the time
        spent outside the covered region."""
        ok = np.all(np.isfinite(positions), axis=1)
        p = positions[ok]
        from scipy.spatial import cKDTree

        vis = self.scene.vision_points
        vision_clear = float(cKDTree(vis).query(p)[0].min()) if len(vis) and len(p) else None
        judge_clear = float(self.clearance(p).min()) if len(p) and self.has_geometry else None
        airborne = p[:, 2] > 0.5 * float(self.path.start[2])
        outside = ~self.scene.coverage.contains(p[:, :2]) & airborne
        return {
            "judge_clearance_m": judge_clear,
            "vision_clearance_m": vision_clear,
            "clearance_note": (
                "judge_clearance_m (collisions) is to the judge set's occupancy, never seen by "
                "the vehicle; vision_clearance_m is to the nearest vision-set point"
            ),
            "outside_model_s": float(outside.sum() * dt),
            "vision_points": len(vis),
            "judge_points": len(self.scene.judge_points),
            "judge_voxels": len(self.scene.occupancy),
            "vision_frames_used": _ranges(self.scene.vision_frames),
            "judge_frames_used": _ranges(self.scene.judge_frames),
        }


def _ranges(frames: np.ndarray) -> str:
    f = np.asarray(frames).tolist()
    if not f:
        return ""
    step = f[1] - f[0] if len(f) > 1 else 1
    if all(b - a == step for a, b in itertools.pairwise(f)):
        return f"{f[0]}..{f[-1]} step {step}" if len(f) > 1 else str(f[0])
    return ",".join(map(str, f))


def real_scene_from_model(
    reconstruction: Any,
    *,
    camera: Camera | None = None,
    options: JudgeOptions | None = None,
    name: str = "real",
    source: str = "",
    seed: int = 0,
    scale: float = 1.0,
) -> RealScene:
    """Split, triangulate, level and judge a sequence model (a pycolmap reconstruction).

    ``scale`` multiplies the model's lengths first (a tabletop scene made room-sized)."""
    opt = options or JudgeOptions()
    if not (math.isfinite(scale) and scale > 0):
        raise OptionsError("scale", f"must be finite and > 0, got {scale!r}")
    obs = model_observations(reconstruction, camera)
    if scale != 1.0:
        T = obs.T_model_from_cam.copy()
        T[:, :3, 3] *= scale
        obs = dataclasses.replace(obs, T_model_from_cam=T)
    parity = obs.frames % 2
    vis_rows = np.flatnonzero(parity == opt.vision_parity)
    jud_rows = np.flatnonzero(parity != opt.vision_parity)
    if len(vis_rows) < 2 or len(jud_rows) < 2:
        raise DatasetError(
            f"{len(obs.frames)} registered frames: each of the two sets needs at least 2"
        )
    Xv, tv = triangulate_set(obs, vis_rows, opt)
    Xj, tj = triangulate_set(obs, jud_rows, opt)
    if len(Xv) < 10 or len(Xj) < 10:
        raise DatasetError(
            f"too few points: {len(Xv)} from the vision set, {len(Xj)} from the judge set"
        )
    M, frame_info = base_from_model(obs, np.concatenate([Xv, Xj]), seed)
    R, t = M[:3, :3], M[:3, 3]
    vision = Xv @ R.T + t
    judge = Xj @ R.T + t
    T_base = M @ obs.T_model_from_cam
    obstacle = judge[judge[:, 2] >= opt.ground_margin_m]
    occupancy = VoxelOccupancy(obstacle, opt.voxel_m, opt.min_voxel_points)
    # Covered region: rays from every camera that saw a point (either set) at flight altitude.
    heights = T_base[:, 2, 3]
    lo, hi = heights.min() - opt.cover_band_m, heights.max() + opt.cover_band_m
    rays_c, rays_p = [], []
    for X, tids in ((vision, tv), (judge, tj)):
        at = (X[:, 2] >= lo) & (X[:, 2] <= hi)
        pos = np.full(obs.num_tracks, -1)
        pos[tids[at]] = np.flatnonzero(at)
        sel = pos[obs.obs_track] >= 0
        rays_c.append(T_base[obs.obs_row[sel], :3, 3])
        rays_p.append(X[pos[obs.obs_track[sel]]])
    coverage = carve_coverage(np.concatenate(rays_c), np.concatenate(rays_p), opt.cover_cell_m)
    info = {
        "registered_frames": len(obs.frames),
        "vision_points": len(vision),
        "judge_points": len(judge),
        "judge_voxels": len(occupancy),
        "tracks": obs.num_tracks,
        "covered_m2": float(coverage.covered.sum() * opt.cover_cell_m**2),
        "camera_height_m_median": float(np.median(heights)),
        **frame_info,
    }
    return RealScene(
        name=name,
        source=source,
        camera=obs.camera,
        frames=obs.frames,
        T_base_from_cam=T_base,
        vision_frames=obs.frames[vis_rows],
        judge_frames=obs.frames[jud_rows],
        vision_points=vision,
        judge_points=judge,
        occupancy=occupancy,
        coverage=coverage,
        options=opt,
        info=info,
    )


def flight_model_options(**overrides: Any) -> Any:
    """The :class:`~quadavoid.recon.sfm.SequenceOptions` a real scene's model is built with
    when it is reconstructed for flights: SIFT from the doubled image (octave -1) and the
    calibration's lens, whatever the frames' size and camera. The world is the model itself
    (vision and judge sets are its tracks), so what a flight needs of it is points, not metric
    accuracy: octave -1 gives KITTI 07's chunk 7 265 tracks against 2 679 at octave 0. The
    README's real-scene figures were measured on this model; on KITTI the same 30 missions
    drawn on the model with the lens refined gave fuzzy-plus 27/30 with no collision (3 time
    out), and on the octave-0 one 26/30 with 3 collisions (README, "Avoidance on real
    captured scenes")."""
    from quadavoid.recon.features import FeatureOptions
    from quadavoid.recon.sfm import SequenceOptions

    kw: dict[str, Any] = {"features": FeatureOptions(first_octave=-1), "refine_distortion": False}
    kw.update(overrides)
    return SequenceOptions(**kw)


def load_real_scene(
    path: str | os.PathLike[str],
    *,
    options: JudgeOptions | None = None,
    baseline_m: float | None = None,
    scale: float = 1.0,
    progress: Any = None,
) -> RealScene:
    """A :class:`RealScene` from the output folder of ``reconstruct --mode sequence`` (its
    ``sparse/``) or from a dataset folder, reconstructed here with
    :func:`flight_model_options` (a minute for 60 frames)."""
    from quadavoid.deps import import_pycolmap

    root = Path(path)
    if not root.is_dir():
        raise DatasetError(f"real scene folder not found: {root}")
    sparse = root / "sparse"
    if (sparse / "cameras.bin").is_file() or (sparse / "cameras.txt").is_file():
        rec = import_pycolmap().Reconstruction(os.fspath(sparse))
    else:
        from quadavoid.datasets.readers import load_scene
        from quadavoid.recon.sfm import reconstruct_sequence_model

        scene = load_scene(root)
        report = reconstruct_sequence_model(
            scene, options=flight_model_options(baseline_m=baseline_m), progress=progress
        )
        if report.main is None:
            raise DatasetError(f"{root}: the sequence does not reconstruct")
        # its camera, as sparse/ holds it: the lens the bundle adjustment refined, if it did
        rec = report.main.reconstruction
    return real_scene_from_model(
        rec, options=options, name=root.name, source=str(root), scale=scale
    )


def mission_world(
    scene: RealScene,
    start_frame: int | None = None,
    *,
    goal_frame: int | None = None,
    goal_distance_m: float = 20.0,
    goal: tuple[float, float, float] | None = None,
    start_height_m: float | None = None,
) -> SequenceWorld:
    """The mission of ``fly`` on a real scene: start at a registered camera's pose (level, the
    optical axis along the camera's, at its height or at ``start_height_m``), toward camera
    ``goal_frame``'s position, ``goal`` (x, y, z in the base frame), or ``goal_distance_m``
    ahead (at the start's height)."""
    frame = int(scene.frames[0]) if start_frame is None else int(start_frame)
    start, heading = scene.camera_pose(frame)
    if start_height_m is not None:
        if not (math.isfinite(start_height_m) and start_height_m > 0):
            raise OptionsError("start_height_m", f"must be finite and > 0, got {start_height_m}")
        start[2] = start_height_m
    if goal_frame is not None:
        end, _ = scene.camera_pose(goal_frame)
        label = f"frame:{goal_frame}"
    elif goal is not None:
        end = np.asarray(goal, np.float64)
        label = ",".join(f"{v:g}" for v in end)
    else:
        end = start + goal_distance_m * np.array([math.cos(heading), math.sin(heading), 0.0])
        label = f"{goal_distance_m:g} m ahead"
    return scene.world(start, end, heading, name=f"{scene.name}[frame {frame} → {label}]")


# ------------------------------------------------------------------------------------------
# Blocked missions for real campaigns
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MissionOptions:
    """How real-campaign missions are drawn inside a :class:`RealScene` (metres)."""

    radius_m: float = 0.3  # the vehicle's radius: the straight line is blocked closer than this
    min_length_m: float = 8.0  # start–goal distance range
    max_length_m: float = 25.0
    # Start and goal at least this far from the judge occupancy: room to turn round (the
    # vehicle turns with a ~3 m radius at cruise speed) and no goal hugging a wall.
    end_clearance_m: float = 2.5
    # ... and at least this far (horizontally) from every point of the vision set within
    # vision_slab_m of the altitude: a goal is a place the vehicle itself sees as free. The
    # judge's free space can hold a few points of the vision set (a thin pole, a mirror seen
    # from its frames only); a goal 1 m from them cannot be flown to with the controllers'
    # clearance (0.8 m) from what they see, and the flight is lost circling round it (KITTI
    # missions 21 and 28, seed 0).
    end_vision_clearance_m: float = 1.5
    vision_slab_m: float = 1.0  # the obstacle zone's altitude slab (avoidance.ZoneOptions)
    # The obstacle is one the vehicle can go round: the straight line runs inside the judge
    # geometry for at most this long ...
    max_blocked_m: float = 6.0
    # ... and a way round exists through covered cells at least radius + margin from the judge
    # occupancy, no longer than this many times the straight line (8-connected grid,
    # Dijkstra): one obstacle to go round, not a maze. radius + margin = 2.0 m is the paper's
    # controller's corridor half-width in the loop (sim.controllers.FuzzyOptions): going round
    # on a way narrower than that, the zone holds a second obstacle beside the first and the
    # vehicle slaloms between the two (a 4 m passage; 2.6 m let the draw pick gaps between
    # parked cars where every flight turned left and right within the last 3 s before it hit).
    max_detour: float = 1.3
    plan_margin_m: float = 1.7
    # The straight line is clear for this long after the start and before the goal: the vehicle
    # has no depth before it has flown the 1 m keyframe baseline of its vision, then builds the
    # zone over a few frames (~0.5 m) and turns with a ~3 m radius (yaw slew 0.5 rad/s at
    # 1.5 m/s), so an obstacle nearer than 1 + 0.5 + 3 ≈ 4.5 m ahead of the start cannot be
    # gone round by any reactive controller; symmetrically, a goal tucked right behind the
    # obstacle leaves no room to come back to the line and stop on it.
    lead_in_m: float = 4.5
    max_attempts: int = 20000  # random (start, goal) draws before giving up
    # Altitude above the fitted ground the missions fly at; None: the cameras' median height.
    flight_height_m: float | None = None

    def __post_init__(self) -> None:
        for name in ("radius_m", "min_length_m", "max_length_m", "end_clearance_m",
                     "max_blocked_m", "plan_margin_m", "lead_in_m", "end_vision_clearance_m",
                     "vision_slab_m"):  # fmt: skip
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise OptionsError(name, f"must be finite and > 0, got {v!r}")
        if self.max_length_m <= self.min_length_m:
            raise OptionsError("max_length_m", f"must exceed min_length_m, got {self.max_length_m}")
        if not (math.isfinite(self.max_detour) and self.max_detour > 1):
            raise OptionsError("max_detour", f"must be > 1, got {self.max_detour}")
        if self.max_attempts < 1:
            raise OptionsError("max_attempts", f"must be ≥ 1, got {self.max_attempts}")
        h = self.flight_height_m
        if h is not None and not (isinstance(h, int | float) and math.isfinite(h) and h > 0):
            raise OptionsError("flight_height_m", f"must be finite and > 0 or None, got {h!r}")

    def height(self, scene: RealScene) -> float:
        """The missions' altitude in ``scene``."""
        return scene.flight_height_m if self.flight_height_m is None else self.flight_height_m


@dataclass(frozen=True)
class Mission:
    """One drawn mission: start and goal at flight altitude, and why it was kept."""

    index: int
    start: np.ndarray  # (3,) base frame
    goal: np.ndarray  # (3,)
    straight_clearance_m: float  # nearest judge voxel to the straight line (< radius: blocked)
    blocked_m: float  # length of the straight line closer than the radius to the judge
    detour_m: float  # shortest way round through covered free cells (grid)

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(self.goal[:2] - self.start[:2]))

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "start": [round(float(v), 3) for v in self.start],
            "goal": [round(float(v), 3) for v in self.goal],
            "length_m": round(self.length_m, 3),
            "straight_clearance_m": round(self.straight_clearance_m, 3),
            "straight_blocked": self.blocked_m > 0,
            "blocked_m": round(self.blocked_m, 3),
            "detour_m": round(self.detour_m, 3),
        }


def segment_clearance(
    scene: RealScene, a: np.ndarray, b: np.ndarray, step_m: float = 0.1
) -> np.ndarray:
    """Judge clearance (K,) sampled every ``step_m`` along the segment a → b."""
    n = max(2, int(np.ceil(np.linalg.norm(b - a) / step_m)) + 1)
    s = np.linspace(0.0, 1.0, n)[:, None]
    return scene.occupancy.distance(a + s * (b - a))


def draw_missions(
    scene: RealScene, count: int, seed: int = 0, options: MissionOptions | None = None
) -> tuple[list[Mission], dict[str, Any]]:
    """Up to ``count`` missions whose straight line is blocked by the judge geometry at flight
    altitude, with both ends in seen free space (clear of the judge occupancy and of the
    vision set's points) and a way round inside the covered region.

    Returns (missions, statistics of the draw: attempts and why candidates were refused)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra
    from scipy.spatial import cKDTree

    o = options or MissionOptions()
    rng = np.random.default_rng(seed)
    cov = scene.coverage
    z = o.height(scene)
    H, W = cov.free.shape
    centres_all = (
        cov.origin + (np.stack(np.meshgrid(np.arange(W), np.arange(H)), -1) + 0.5) * cov.cell_m
    )
    flat = centres_all.reshape(-1, 2)
    clear = scene.occupancy.distance(np.column_stack([flat, np.full(len(flat), z)])).reshape(H, W)
    ends = cov.free & (clear >= o.end_clearance_m)
    vis = scene.vision_points
    vis = vis[np.abs(vis[:, 2] - z) <= o.vision_slab_m, :2]
    seen_free = np.ones(H * W, dtype=bool)
    if len(vis):
        seen_free = cKDTree(vis).query(flat)[0] >= o.end_vision_clearance_m
    ends_judge = int(ends.sum())
    ends &= seen_free.reshape(H, W)
    walk = cov.covered & (clear >= o.radius_m + o.plan_margin_m)
    # 8-connected grid graph over walkable cells
    idx = np.arange(H * W).reshape(H, W)
    rows, cols, wts = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        rr, cc = np.meshgrid(
            np.arange(H - dr), np.arange(max(0, -dc), W - max(0, dc)), indexing="ij"
        )
        m = walk[rr, cc] & walk[rr + dr, cc + dc]
        rows.append(idx[rr, cc][m])
        cols.append(idx[rr + dr, cc + dc][m])
        wts.append(np.full(int(m.sum()), cov.cell_m * math.hypot(dr, dc)))
    r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(wts)
    graph = coo_matrix((np.r_[w, w], (np.r_[r, c], np.r_[c, r])), shape=(H * W, H * W)).tocsr()
    cand = np.flatnonzero(ends.ravel())
    stats = {"attempts": 0, "too_short_or_long": 0, "not_blocked": 0, "blocked_too_long": 0,
             "blocked_near_an_end": 0, "no_way_round": 0, "end_cells": len(cand),
             "end_cells_near_vision_points": ends_judge - len(cand)}  # fmt: skip
    missions: list[Mission] = []
    if len(cand) < 2:
        return missions, stats
    dist_cache: dict[int, np.ndarray] = {}
    jitter = cov.cell_m / 2
    while len(missions) < count and stats["attempts"] < o.max_attempts:
        stats["attempts"] += 1
        i, j = rng.choice(cand, 2, replace=False)
        a = np.append(flat[i] + rng.uniform(-jitter, jitter, 2) * 0.5, z)
        b = np.append(flat[j] + rng.uniform(-jitter, jitter, 2) * 0.5, z)
        length = float(np.linalg.norm(b[:2] - a[:2]))
        if not (o.min_length_m <= length <= o.max_length_m):
            stats["too_short_or_long"] += 1
            continue
        cl = segment_clearance(scene, a, b)
        if cl.min() >= o.radius_m:
            stats["not_blocked"] += 1
            continue
        step = length / max(len(cl) - 1, 1)
        hit = np.flatnonzero(cl < o.radius_m)
        blocked = float(len(hit) * step)
        if blocked > o.max_blocked_m:
            stats["blocked_too_long"] += 1
            continue
        if min(hit[0], len(cl) - 1 - hit[-1]) * step < o.lead_in_m:
            stats["blocked_near_an_end"] += 1
            continue
        if i not in dist_cache:
            dist_cache[i] = dijkstra(graph, indices=int(i), limit=o.max_detour * o.max_length_m)
        detour = float(dist_cache[i][j])
        if not detour <= o.max_detour * length:
            stats["no_way_round"] += 1
            continue
        missions.append(Mission(len(missions), a, b, float(cl.min()), blocked, detour))
    return missions, stats
