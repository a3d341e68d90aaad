"""Correspondences by tracking: keypoints followed frame to frame by pyramidal Lucas–Kanade.

Matching SIFT descriptors between two frames costs a detection with descriptors on every frame
plus a descriptor search; on a camera flying at 10 Hz the frames differ by a few pixels, and
following each keypoint with pyramidal Lucas–Kanade (Bouguet 2000, ``cv2.calcOpticalFlowPyrLK``)
finds the correspondences for a fraction of the cost. Keypoints (Shi–Tomasi corners, or SIFT's
detector without descriptors) are detected only when the live tracks thin out below
``min_tracks`` or every ``redetect_every`` frames, in the image regions no live track covers.

Each track has an integer id; a frame's :class:`TrackedFrame` lists the ids alive in it and their
pixels, so any two frames of the same tracker — not only consecutive ones — correspond through
their common ids (:func:`correspondences_between`). A track survives a step only when tracking
it back from the new frame lands within ``max_fb_error_px`` of where it started (the
forward–backward check of Kalal et al. 2010), which drops tracks that slid along an edge or
onto an occluding face.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from quadavoid import checks
from quadavoid.errors import OptionsError
from quadavoid.progress import Laps
from quadavoid.recon.features import FeatureOptions, as_gray

DETECTORS = ("shi_tomasi", "sift")


@dataclass(frozen=True)
class TrackerOptions:
    """Pyramidal Lucas–Kanade tracking and when to detect new keypoints."""

    # Side of the Lucas–Kanade window, px (odd). Translation-only alignment of a window on a
    # surface seen from closer mixes the scale change into the shift: a small window keeps
    # that error small (measured on the demo: median depth error 2.4 % at 15 px, 1.4 % at 7 px
    # with render vision's keyframe 0.6 m back; 1.59 % and 1.15 % with it 1 m back).
    window_px: int = 7
    levels: int = 3  # pyramid levels above the image (a step of up to ~2^levels × window/2 px)
    max_fb_error_px: float = 0.3  # forward–backward distance above which a track is dropped, px
    # Fewer live tracks than min_tracks: detect new keypoints; never more than max_tracks.
    # Tracking costs in proportion to the tracks; measured on the demo flight (render vision),
    # 800/300 track in two thirds of the time of 1200/400 at the same median depth error
    # (1.3 %), 600/250 in 55 % at 1.5 %.
    min_tracks: int = 300
    redetect_every: int = 10  # also detect every this many frames (0: only when thin)
    max_tracks: int = 800
    min_distance_px: float = 5.0  # new keypoints no closer than this to a live track, px
    # What new tracks start on: "shi_tomasi", the corners whose structure tensor's smaller
    # eigenvalue is large (Shi & Tomasi 1994: the points Lucas–Kanade can follow), or "sift",
    # SIFT's DoG extrema. Measured on the demo: Shi–Tomasi corners give 1.4 % median depth
    # error, SIFT's blobs 2.0 % (their centres are flat, where Lucas–Kanade is least certain).
    detector: str = "shi_tomasi"
    quality: float = 0.01  # shi_tomasi: corners above this fraction of the strongest one
    # shi_tomasi: detect in a grid of (columns, rows) cells, each up to its share of
    # max_tracks and with its own quality threshold, so that every part of the image keeps
    # tracks (a thin pole in front of a textured wall otherwise gets none: the strongest
    # corners of the whole image are elsewhere). (1, 1): the whole image at once. Measured
    # with fuzzy-plus on the first 100 rendered default scenes (seed 0): 16 x 12 cells (40 x
    # 40 px at 640 x 480, about four tracks each) reach the goal in 98, the whole image in 96
    # (its collisions in scenes 29 and 52 were a box face and a pole left without tracks by
    # the walls' corners); clearance p5 0.64 m against 0.32 m; the demo's median depth error
    # 1.47 % against 1.53 %.
    grid: tuple[int, int] = (16, 12)
    sift: FeatureOptions = field(default_factory=lambda: FeatureOptions(first_octave=0))

    def __post_init__(self) -> None:
        checks.integer(self, "window_px", minimum=3)
        if self.window_px % 2 == 0:
            raise OptionsError("window_px", f"must be odd, got {self.window_px}")
        checks.integer(self, "levels", minimum=0)
        checks.positive(self, "max_fb_error_px")
        checks.integer(self, "min_tracks", minimum=0)
        checks.integer(self, "redetect_every", minimum=0)
        checks.integer(self, "max_tracks", minimum=8)
        checks.non_negative(self, "min_distance_px")
        checks.one_of(self, "detector", DETECTORS)
        checks.in_range(self, "quality", 0.0, 1.0, low_open=True, high_open=True)
        if not (
            isinstance(self.grid, tuple)
            and len(self.grid) == 2
            and all(isinstance(g, int) and not isinstance(g, bool) and g >= 1 for g in self.grid)
        ):
            raise OptionsError(
                "grid", f"must be (columns, rows), whole numbers ≥ 1, got {self.grid!r}"
            )
        if not isinstance(self.sift, FeatureOptions):
            raise OptionsError("sift", f"must be FeatureOptions, got {type(self.sift).__name__}")


@dataclass(frozen=True, eq=False)
class TrackedFrame:
    """The tracks alive in one frame: ``ids`` (N,) int64, sorted, and their ``pixels`` (N, 2)."""

    ids: np.ndarray  # (N,) int64, ascending
    pixels: np.ndarray  # (N, 2) float64 distorted pixels, OpenCV convention
    detected: bool = False  # new keypoints were detected on this frame
    time_s: dict[str, float] = field(default_factory=dict)  # wall time of "track", "detect"
    cpu_s: dict[str, float] = field(default_factory=dict)  # process CPU time of the same
    image: np.ndarray | None = None  # (H, W) uint8 the frame itself, for refine_between

    def __len__(self) -> int:
        return int(self.ids.shape[0])


def correspondences_between(a: TrackedFrame, b: TrackedFrame) -> tuple[np.ndarray, np.ndarray]:
    """The pixels (M, 2) in ``a`` and in ``b`` of the tracks alive in both frames."""
    _, ia, ib = np.intersect1d(a.ids, b.ids, assume_unique=True, return_indices=True)
    return a.pixels[ia], b.pixels[ib]


def refine_between(
    a: TrackedFrame, b: TrackedFrame, options: TrackerOptions | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The correspondences of :func:`correspondences_between`, each re-aligned by Lucas–Kanade
    directly from frame ``a``'s image to ``b``'s, starting from the chained track.

    Chaining steps adds each step's error (a random walk, √k after k frames); one alignment
    between the two frames of the pair has the error of a single step. Correspondences that
    the direct alignment loses or moves by more than ``max_fb_error_px`` + 1 px are dropped.
    """
    o = options or TrackerOptions()
    pa, pb = correspondences_between(a, b)
    if len(pa) == 0 or a.image is None or b.image is None:
        return pa, pb
    win = (o.window_px, o.window_px)
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 20, 0.01)
    p0 = pa.astype(np.float32).reshape(-1, 1, 2)
    p1 = pb.astype(np.float32).reshape(-1, 1, 2).copy()
    p1, st, _ = cv2.calcOpticalFlowPyrLK(
        a.image, b.image, p0, p1, winSize=win, maxLevel=1, criteria=crit,
        flags=cv2.OPTFLOW_USE_INITIAL_FLOW,
    )  # fmt: skip
    p1 = p1.reshape(-1, 2).astype(np.float64)
    keep = (st.ravel() == 1) & (np.linalg.norm(p1 - pb, axis=1) <= o.max_fb_error_px + 1.0)
    return pa[keep], p1[keep]


def detect_keypoints(
    gray: np.ndarray, options: FeatureOptions, mask: np.ndarray | None = None
) -> np.ndarray:
    """SIFT keypoint locations (N, 2) in full-resolution pixels, strongest first (no descriptors).

    ``first_octave=0`` detects on the image area-averaged to half size (see
    :func:`~quadavoid.recon.features.extract_features`), ``mask`` (H, W) uint8 limits where.
    """
    sift = cv2.SIFT_create(
        nfeatures=options.max_features,
        contrastThreshold=options.contrast_threshold,
        edgeThreshold=options.edge_threshold,
    )
    scale = 1.0
    img = gray
    if options.octave_for(gray.shape[1], gray.shape[0]) == 0 and min(gray.shape) >= 2:
        h, w = gray.shape
        img = cv2.resize(gray, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
        if mask is not None:
            mask = cv2.resize(mask, (w // 2, h // 2), interpolation=cv2.INTER_NEAREST)
        scale = 2.0
    kps = sift.detect(img, mask)
    if not kps:
        return np.zeros((0, 2))
    kps = sorted(kps, key=lambda k: -k.response)
    pts = np.array([k.pt for k in kps], dtype=np.float64)
    return scale * pts + 0.5 * (scale - 1.0)


class KLTTracker:
    """Follows keypoints through a sequence of images; one :meth:`step` per frame."""

    def __init__(self, options: TrackerOptions | None = None):
        self.options = options or TrackerOptions()
        # The previous frame (OpenCV's Python binding takes images, not prebuilt pyramids).
        self._previous: np.ndarray | None = None
        self._ids = np.zeros(0, np.int64)
        self._pixels = np.zeros((0, 2), np.float32)
        self._next_id = 0
        self._since_detect = 0

    def step(self, image: np.ndarray) -> TrackedFrame:
        """Track the live keypoints into ``image`` (gray uint8), detect where needed."""
        o = self.options
        lap = Laps()
        gray = as_gray(image)
        ids, pts = self._ids, self._pixels
        if self._previous is not None and len(ids):
            ids, pts = self._track(self._previous, gray, ids, pts)
        lap("track")
        self._since_detect += 1
        detected = False
        if len(ids) < o.min_tracks or (o.redetect_every and self._since_detect >= o.redetect_every):
            ids, pts = self._detect(gray, ids, pts)
            detected = True
        lap("detect")
        self._previous, self._ids, self._pixels = gray, ids, pts
        # New ids are appended above every live one, so the ids stay ascending.
        return TrackedFrame(ids, pts.astype(np.float64), detected, lap.times, lap.cpu, gray)

    def _track(self, img0, img1, ids, pts):
        o = self.options
        win = (o.window_px, o.window_px)
        crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 20, 0.03)
        p0 = pts.reshape(-1, 1, 2)
        p1, st1, _ = cv2.calcOpticalFlowPyrLK(
            img0, img1, p0, None, winSize=win, maxLevel=o.levels, criteria=crit
        )
        back, st2, _ = cv2.calcOpticalFlowPyrLK(
            img1, img0, p1, None, winSize=win, maxLevel=o.levels, criteria=crit
        )
        p1 = p1.reshape(-1, 2)
        fb = np.linalg.norm(back.reshape(-1, 2) - pts, axis=1)
        h, w = img1.shape[:2]
        inside = (p1[:, 0] >= 0) & (p1[:, 0] <= w - 1) & (p1[:, 1] >= 0) & (p1[:, 1] <= h - 1)
        keep = (st1.ravel() == 1) & (st2.ravel() == 1) & (fb <= o.max_fb_error_px) & inside
        return ids[keep], p1[keep]

    def _detect(self, gray, ids, pts):
        o = self.options
        self._since_detect = 0
        room = o.max_tracks - len(ids)
        gridded = o.detector == "shi_tomasi" and o.grid != (1, 1)
        if room <= 0 and not gridded:  # a grid tops up its emptier cells all the same
            return ids, pts
        mask = np.full(gray.shape, 255, np.uint8)
        r = max(round(o.min_distance_px), 1)
        for x, y in np.round(pts).astype(int):
            cv2.circle(mask, (int(x), int(y)), r, 0, -1)
        if gridded:
            new = _corners_in_grid(gray, mask, pts, o)
        elif o.detector == "shi_tomasi":
            c = cv2.goodFeaturesToTrack(
                gray, room, o.quality, max(o.min_distance_px, 1.0), mask=mask, blockSize=5
            )
            new = np.zeros((0, 2)) if c is None else c.reshape(-1, 2).astype(np.float64)
        else:
            new = detect_keypoints(gray, o.sift, mask)
            if len(new) and len(pts) and o.min_distance_px > 0:
                # the half-size mask is coarse: check the distance exactly
                d2 = ((new[:, None, :] - pts[None, :, :]) ** 2).sum(-1).min(axis=1)
                new = new[d2 >= o.min_distance_px**2]
            new = _spread(new, o.min_distance_px)[:room]
        new_ids = np.arange(self._next_id, self._next_id + len(new), dtype=np.int64)
        self._next_id += len(new)
        return np.r_[ids, new_ids], np.vstack([pts, new.astype(np.float32)])


def _corners_in_grid(
    gray: np.ndarray, mask: np.ndarray, live: np.ndarray, o: TrackerOptions
) -> np.ndarray:
    """Shi–Tomasi corners (N, 2) cell by cell of ``o.grid``: each cell gets up to its share of
    ``max_tracks`` less the live tracks (``live``, (L, 2)) already in it, with the quality
    threshold relative to its own strongest corner."""
    h, w = gray.shape[:2]
    cols, rows = o.grid
    xs = np.linspace(0, w, cols + 1).round().astype(int)
    ys = np.linspace(0, h, rows + 1).round().astype(int)
    share = max(1, -(-o.max_tracks // (cols * rows)))
    cx = np.clip(np.searchsorted(xs, live[:, 0], side="right") - 1, 0, cols - 1)
    cy = np.clip(np.searchsorted(ys, live[:, 1], side="right") - 1, 0, rows - 1)
    taken = np.bincount(cy * cols + cx, minlength=cols * rows) if len(live) else None
    found = []
    for j in range(rows):
        for i in range(cols):
            room = share - (0 if taken is None else int(taken[j * cols + i]))
            y0, y1, x0, x1 = ys[j], ys[j + 1], xs[i], xs[i + 1]
            if room <= 0 or y1 - y0 < 8 or x1 - x0 < 8:
                continue
            c = cv2.goodFeaturesToTrack(
                gray[y0:y1, x0:x1], room, o.quality, max(o.min_distance_px, 1.0),
                mask=mask[y0:y1, x0:x1], blockSize=5,
            )  # fmt: skip
            if c is not None:
                found.append(c.reshape(-1, 2).astype(np.float64) + np.array([x0, y0]))
    return np.vstack(found) if found else np.zeros((0, 2))


def _spread(points: np.ndarray, min_distance: float) -> np.ndarray:
    """The points (N, 2), strongest first, without any within ``min_distance`` of a stronger one
    (several SIFT scales fire on one blob: one track is enough)."""
    if len(points) < 2 or min_distance <= 0:
        return points
    cell = min_distance
    taken: dict[tuple[int, int], list[np.ndarray]] = {}
    keep = []
    for i, p in enumerate(points):
        cx, cy = int(p[0] // cell), int(p[1] // cell)
        close = False
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for q in taken.get((cx + dx, cy + dy), ()):
                    if (p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 < min_distance**2:
                        close = True
                        break
                if close:
                    break
            if close:
                break
        if not close:
            taken.setdefault((cx, cy), []).append(p)
            keep.append(i)
    return points[keep]
