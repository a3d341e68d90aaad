"""Multi-view tracks of a sequence: each frame matched to its next few frames, every match
geometrically verified (the normalized eight-point F in our RANSAC), and the verified matches
chained into tracks by union-find over (frame, keypoint) nodes.

A node is one keypoint of one frame, numbered ``offsets[frame] + keypoint``. Two nodes joined by a
verified match belong to the same track; a track that holds two keypoints of the same frame is
ambiguous in that frame, and those observations are dropped (COLMAP keeps the first one; dropping
both cannot pick the wrong one).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from quadavoid.errors import OptionsError
from quadavoid.recon.epipolar import EightPointEstimator
from quadavoid.recon.features import Features, MatchOptions, match_features
from quadavoid.recon.ransac import RansacOptions, ransac

Progress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class VerifyOptions:
    """Geometric verification of one pair's matches (F by the normalized eight-point, RANSAC)."""

    max_error_px: float = 1.5  # Sampson distance threshold of an inlier, px
    min_num_inliers: int = 15  # a pair with fewer verified matches contributes none
    confidence: float = 0.999  # RANSAC confidence
    max_num_trials: int = 2_000  # RANSAC hypothesis cap
    seed: int = 0  # RANSAC seed (each pair draws from its own stream derived from it)

    def __post_init__(self) -> None:
        if not self.max_error_px > 0:
            raise OptionsError("max_error_px", f"must be > 0, got {self.max_error_px}")
        if self.min_num_inliers < 8:
            raise OptionsError("min_num_inliers", f"must be >= 8, got {self.min_num_inliers}")
        if not 0.0 < self.confidence < 1.0:
            raise OptionsError("confidence", f"must be in (0, 1), got {self.confidence}")
        if self.max_num_trials < 64:
            raise OptionsError("max_num_trials", f"must be >= 64, got {self.max_num_trials}")


def sequential_pairs(num_frames: int, overlap: int) -> list[tuple[int, int]]:
    """Every frame with each of its next ``overlap`` frames: (i, j), i < j ≤ i + overlap."""
    return [
        (i, j)
        for i in range(num_frames)
        for j in range(i + 1, min(i + overlap, num_frames - 1) + 1)
    ]


def verify_matches(
    undistorted1: np.ndarray,
    undistorted2: np.ndarray,
    matches: np.ndarray,
    options: VerifyOptions,
    rng: np.random.Generator,
) -> np.ndarray:
    """The matches (M, 2) consistent with one fundamental matrix (LO-RANSAC, Sampson error).

    ``undistorted1/2`` are the frames' undistorted keypoints (N, 2) in pixels. Returns the inlier
    rows of ``matches``, empty when fewer than ``min_num_inliers`` agree.
    """
    if len(matches) < options.min_num_inliers:
        return matches[:0]
    data = np.hstack([undistorted1[matches[:, 0]], undistorted2[matches[:, 1]]])  # (M, 4)
    ro = RansacOptions(
        max_error=options.max_error_px,
        confidence=options.confidence,
        max_num_trials=options.max_num_trials,
    )
    report = ransac(EightPointEstimator(), data, ro, rng)
    if not report.success or report.support < options.min_num_inliers:
        return matches[:0]
    return matches[report.inlier_mask]


def match_sequence(
    features: list[Features],
    undistorted: list[np.ndarray],
    overlap: int,
    match_options: MatchOptions | None = None,
    verify_options: VerifyOptions | None = None,
    progress: Progress | None = None,
) -> dict[tuple[int, int], np.ndarray]:
    """Verified matches (M, 2) [keypoint in i, keypoint in j] of every sequential pair (i, j).

    Pairs whose matches do not pass verification are absent from the result.
    """
    vo = verify_options or VerifyOptions()
    pairs = sequential_pairs(len(features), overlap)
    out: dict[tuple[int, int], np.ndarray] = {}
    for k, (i, j) in enumerate(pairs):
        raw = match_features(features[i], features[j], match_options)
        rng = np.random.default_rng([vo.seed, i, j])
        ver = verify_matches(undistorted[i], undistorted[j], raw, vo, rng)
        if len(ver):
            out[(i, j)] = ver
        if progress is not None:
            progress("match", k + 1, len(pairs))
    return out


def match_weak_frames(
    features: list[Features],
    undistorted: list[np.ndarray],
    matches: dict[tuple[int, int], np.ndarray],
    overlap: int,
    min_support: int,
    match_options: MatchOptions | None = None,
    verify_options: VerifyOptions | None = None,
    progress: Progress | None = None,
) -> dict[tuple[int, int], np.ndarray]:
    """Verified matches of weakly connected frames to frames outside their window.

    Where the sequence jumps between frames f − 1 and f (a cut, a gap, images out of order
    around a ring) the verified matches of f to its ``overlap`` predecessors, or of f − 1 to
    its successors, number fewer than ``min_support``. Both ends of such a jump are matched
    against every frame outside their window and keep their ``overlap`` best verified pairs,
    so that the tracks can bridge the jump (COLMAP's loop detection plays this part, with a
    vocabulary tree instead of brute force). A smooth sequence has no jump and pays nothing.
    """
    vo = verify_options or VerifyOptions()
    n = len(features)
    pred = np.zeros(n, np.int64)  # verified matches to the frames before, within the window
    succ = np.zeros(n, np.int64)  # ... and to the frames after
    for (i, j), m in matches.items():
        pred[j] += len(m)
        succ[i] += len(m)
    weak = sorted(
        {f for f in range(1, n) if pred[f] < min_support}
        | {f for f in range(n - 1) if succ[f] < min_support}
    )
    out: dict[tuple[int, int], np.ndarray] = {}
    for k, f in enumerate(weak):
        found = []
        for g in range(n):
            key = (min(f, g), max(f, g))
            if abs(g - f) <= overlap or key in matches or key in out:
                continue
            i, j = key
            raw = match_features(features[i], features[j], match_options)
            ver = verify_matches(
                undistorted[i], undistorted[j], raw, vo, np.random.default_rng([vo.seed, i, j])
            )
            if len(ver):
                found.append((len(ver), key, ver))
        found.sort(key=lambda x: -x[0])
        for _, key, ver in found[:overlap]:
            out[key] = ver
        if progress is not None:
            progress("match weak frames", k + 1, len(weak))
    return out


def union_find(num_nodes: int, edges: np.ndarray) -> np.ndarray:
    """Connected components of a graph by vectorized union-find: (num_nodes,) root labels.

    Hook-and-compress (Shiloach & Vishkin 1982): every edge whose ends have different roots
    hooks the larger root onto the smaller one, then pointer jumping compresses every path to
    its root; repeated until no edge joins two roots. The label of a node is the smallest node
    of its component, so the labelling does not depend on the edge order.
    """
    parent = np.arange(num_nodes, dtype=np.int64)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    a, b = edges[:, 0], edges[:, 1]
    while True:
        ra, rb = parent[a], parent[b]
        differ = ra != rb
        if not differ.any():
            return parent
        lo = np.minimum(ra[differ], rb[differ])
        np.minimum.at(parent, ra[differ], lo)
        np.minimum.at(parent, rb[differ], lo)
        while True:  # pointer jumping: parent ← parent[parent] until every node points at a root
            grand = parent[parent]
            if np.array_equal(grand, parent):
                break
            parent = grand


@dataclass(frozen=True, eq=False)
class Tracks:
    """Tracks over (frame, keypoint): observation arrays sorted by track.

    ``obs_frame[k]``, ``obs_keypoint[k]`` is observation k; the observations of track t are
    ``start[t]:start[t + 1]``. ``track_of[f]`` (N_f,) gives each keypoint's track or -1.
    """

    obs_frame: np.ndarray  # (O,) int64
    obs_keypoint: np.ndarray  # (O,) int64
    start: np.ndarray  # (T + 1,) int64
    track_of: list[np.ndarray]  # per frame (N_f,) int64, -1 = in no track

    def __len__(self) -> int:
        return int(self.start.size - 1)

    @property
    def lengths(self) -> np.ndarray:
        """(T,) number of frames observing each track."""
        return np.diff(self.start)

    def observations(self, track: int) -> tuple[np.ndarray, np.ndarray]:
        """(frames, keypoints) of one track."""
        s, e = self.start[track], self.start[track + 1]
        return self.obs_frame[s:e], self.obs_keypoint[s:e]


def build_tracks(num_keypoints: list[int], matches: dict[tuple[int, int], np.ndarray]) -> Tracks:
    """Chain pairwise matches into tracks (union-find over (frame, keypoint) nodes).

    Args:
        num_keypoints: keypoints per frame.
        matches: (i, j) -> (M, 2) [keypoint in i, keypoint in j] verified matches.
    """
    offsets = np.concatenate([[0], np.cumsum(num_keypoints)]).astype(np.int64)
    n_frames = len(num_keypoints)
    edges = [
        np.column_stack([offsets[i] + m[:, 0], offsets[j] + m[:, 1]])
        for (i, j), m in matches.items()
        if len(m)
    ]
    e = np.concatenate(edges) if edges else np.zeros((0, 2), np.int64)
    root = union_find(int(offsets[-1]), e)
    nodes = np.unique(e)  # every node that takes part in a match
    labels = root[nodes]
    frames = np.searchsorted(offsets, nodes, side="right") - 1
    # A track with two keypoints in one frame is ambiguous there: drop both observations.
    order = np.lexsort((frames, labels))
    nodes, labels, frames = nodes[order], labels[order], frames[order]
    same = (labels[1:] == labels[:-1]) & (frames[1:] == frames[:-1])
    dup = np.zeros(len(nodes), bool)
    dup[1:] |= same
    dup[:-1] |= same
    nodes, labels, frames = nodes[~dup], labels[~dup], frames[~dup]
    # Tracks need two frames.
    _, counts = np.unique(labels, return_counts=True)  # labels are sorted: runs in order
    keep_track = counts >= 2
    keep = np.repeat(keep_track, counts)
    nodes, labels, frames = nodes[keep], labels[keep], frames[keep]
    _, track_ids = np.unique(labels, return_inverse=True)
    counts = counts[keep_track]
    start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    kps = nodes - offsets[frames]
    track_of = [np.full(n, -1, np.int64) for n in num_keypoints]
    for f in range(n_frames):
        sel = frames == f
        track_of[f][kps[sel]] = track_ids[sel]
    return Tracks(frames.astype(np.int64), kps.astype(np.int64), start, track_of)


def track_summary(tracks: Tracks) -> dict[str, Any]:
    """Count and mean length of the tracks (JSON-ready)."""
    lengths = tracks.lengths
    return {
        "tracks": len(tracks),
        "mean_track_length": float(lengths.mean()) if len(lengths) else 0.0,
    }
