"""Reconstruct many pairs of an image sequence, features computed once per frame.

Works on an image accessor and a camera (no dependency on ``quadavoid.datasets``): the
``reconstruct`` action passes ``scene.image``, ``scene.camera`` and ``scene.poses``.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quadavoid.frames import points_in_base_from_cam
from quadavoid.recon.errors import ReconstructionError
from quadavoid.recon.features import FeatureOptions, Features, MatchOptions, extract_features
from quadavoid.recon.metrics import (
    rotation_error_deg,
    summarize,
    translation_direction_error_deg,
)
from quadavoid.recon.twoview import TwoViewOptions, TwoViewResult, reconstruct_pair


def frame_pairs(
    num_frames: int,
    pairs: tuple[tuple[int, int], ...] | None = None,
    step: int = 1,
    all_pairs: bool = False,
) -> list[tuple[int, int]]:
    """The frame pairs to reconstruct, 0-based, each (i, j) with i < j.

    ``pairs`` as given (each frame index checked against ``num_frames``); else of the frames
    0, K, 2K, … (K = ``step``) every pair with ``all_pairs``, or each with the next.

    Raises:
        ReconstructionError: fewer than two frames, a pair outside the scene, or a step that
            leaves fewer than two frames; the message names the field.
    """
    if num_frames < 2:
        raise ReconstructionError(f"need at least 2 frames, the scene has {num_frames}")
    if pairs is not None:
        for a, b in pairs:
            if max(a, b) >= num_frames:
                raise ReconstructionError(
                    f"pairs: ({a}, {b}) is not two frames of 0..{num_frames - 1}"
                )
        return [(int(a), int(b)) for a, b in pairs]
    if step < 1:
        raise ReconstructionError(f"step must be >= 1, got {step}")
    chosen = list(range(0, num_frames, step))
    if len(chosen) < 2:
        raise ReconstructionError(f"step {step} leaves fewer than 2 of {num_frames} frames")
    if all_pairs:
        return [(a, b) for k, a in enumerate(chosen) for b in chosen[k + 1 :]]
    return list(itertools.pairwise(chosen))


@dataclass
class PairReport:
    """One pair's result plus what the sequence knows about it (truth, scale, Eq. 6)."""

    i: int
    j: int
    image1: str
    image2: str
    result: TwoViewResult
    matches: np.ndarray  # (M, 2) feature indices
    scale_m: float | None = None  # |t| in metres (from ground truth or the given baseline)
    scale_source: str = "up to scale"
    rot_err_deg: float | None = None
    trans_dir_err_deg: float | None = None
    points_in_cam1: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # scaled
    points_in_base: np.ndarray | None = None  # (P, 3) Eq. 6, when attitude/position given
    check: dict[str, Any] = field(default_factory=dict)  # pycolmap cross-check

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {"image1": self.image1, "image2": self.image2, "i": self.i}
        out["j"] = self.j
        out.update(self.result.summary())
        out["time_s"]["total"] = float(sum(self.result.time_s.values()))
        out["scale_m"] = self.scale_m
        out["scale_source"] = self.scale_source
        if self.result.t_cam2_from_cam1 is not None and self.scale_m is not None:
            out["t_cam2_from_cam1_m"] = (self.result.t_cam2_from_cam1 * self.scale_m).tolist()
        out["rot_err_deg"] = self.rot_err_deg
        out["trans_dir_err_deg"] = self.trans_dir_err_deg
        out.update(self.check)
        return out


@dataclass
class SequenceReport:
    pairs: list[PairReport]
    feature_time_s: dict[int, float]  # SIFT time per frame index
    features: dict[int, Features] = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """The JSON report: ``pairs`` (one summary each) and ``summary``."""
        return {"pairs": [p.summary() for p in self.pairs], "summary": self.summary()}

    def summary(self) -> dict[str, Any]:
        ok = [p for p in self.pairs if p.result.ok]
        s: dict[str, Any] = {
            "pairs_ok": len(ok),
            "pairs_uncertain": sum(p.result.status == "uncertain" for p in self.pairs),
            "pairs_failed": sum(p.result.status == "failed" for p in self.pairs),
            "rot_err_deg": summarize([p.rot_err_deg for p in ok if p.rot_err_deg is not None]),
            "trans_dir_err_deg": summarize(
                [p.trans_dir_err_deg for p in ok if p.trans_dir_err_deg is not None]
            ),
            "median_pair_time_s": float(
                np.median([sum(p.result.time_s.values()) for p in self.pairs])
            ),
            "median_feature_time_s": float(np.median(list(self.feature_time_s.values()))),
        }
        for key in (
            "pycolmap_rot_diff_deg",
            "pycolmap_trans_dir_diff_deg",
            "pycolmap_pipeline_rot_diff_deg",
            "pycolmap_pipeline_trans_dir_diff_deg",
        ):
            vals = [p.check[key] for p in self.pairs if p.check.get(key) is not None]
            if any(key in p.check for p in self.pairs):
                s[key] = summarize(vals)
        return s


def reconstruct_sequence(
    image: Callable[[int], np.ndarray],
    names: list[str],
    camera: Any,
    pairs: list[tuple[int, int]],
    options: TwoViewOptions | None = None,
    feature_options: FeatureOptions | None = None,
    match_options: MatchOptions | None = None,
    T_world_from_cam: np.ndarray | None = None,
    baseline_m: float | None = None,
    attitude: np.ndarray | None = None,
    position: np.ndarray | None = None,
    check_pycolmap: bool = False,
    on_pair: Callable[[PairReport], None] | None = None,
) -> SequenceReport:
    """Reconstruct ``pairs`` of frames; each frame's SIFT runs once however many pairs use it.

    Scale: from ``T_world_from_cam`` (N, 4, 4) when given (metric ground truth), else
    ``baseline_m``, else left at |t| = 1 and marked "up to scale". With ``attitude`` (φ, θ, ψ)
    and ``position`` (x, y, z) of the body at image 1, points are also given in the base frame
    (Eq. 6).
    """
    if baseline_m is not None and not (np.isfinite(baseline_m) and baseline_m > 0):
        raise ReconstructionError(
            f"baseline_m must be a positive number of metres, got {baseline_m}"
        )
    if (attitude is None) != (position is None):
        raise ReconstructionError("attitude and position go together: give both, or neither")
    feats: dict[int, Features] = {}
    ftimes: dict[int, float] = {}

    def feature(k: int) -> Features:
        if k not in feats:
            tic = time.perf_counter()
            img = image(k)
            if img.shape[:2] != (camera.height, camera.width):
                raise ReconstructionError(
                    f"{names[k]} is {img.shape[1]}×{img.shape[0]} px but the camera is "
                    f"{camera.width}×{camera.height} px"
                )
            feats[k] = extract_features(img, feature_options)
            ftimes[k] = time.perf_counter() - tic
        return feats[k]

    fopt = feature_options or FeatureOptions()
    checker = None
    if check_pycolmap:
        octave = fopt.octave_for(camera.width, camera.height)
        checker = _PycolmapCheck(camera, image, octave)
    reports = []
    for i, j in pairs:
        f1, f2 = feature(i), feature(j)
        matches, res = reconstruct_pair(f1, f2, camera, options, match_options)
        rep = PairReport(i, j, names[i], names[j], res, matches)
        T_rel = None
        if T_world_from_cam is not None:
            T_rel = np.linalg.inv(T_world_from_cam[j]) @ T_world_from_cam[i]  # cam2_from_cam1
            gt_base = float(np.linalg.norm(T_rel[:3, 3]))
            rep.scale_m, rep.scale_source = gt_base, "ground truth"
        elif baseline_m is not None:
            rep.scale_m, rep.scale_source = float(baseline_m), "baseline_m"
        if res.has_pose and T_rel is not None:
            rep.rot_err_deg = rotation_error_deg(res.R_cam2_from_cam1, T_rel[:3, :3])
            if np.linalg.norm(T_rel[:3, 3]) > 0:
                rep.trans_dir_err_deg = translation_direction_error_deg(
                    res.t_cam2_from_cam1, T_rel[:3, 3]
                )
        if res.has_pose:
            rep.points_in_cam1 = res.points_in_cam1 * (rep.scale_m or 1.0)
            if attitude is not None and position is not None:
                rep.points_in_base = points_in_base_from_cam(rep.points_in_cam1, attitude, position)
        if checker is not None:
            rep.check = checker.compare(i, j, f1, f2, matches, res)
        reports.append(rep)
        if on_pair is not None:
            on_pair(rep)
    return SequenceReport(reports, ftimes, feats)


class _PycolmapCheck:
    """pycolmap on the same pair, compared with our pose, two ways: its
    ``estimate_essential_matrix`` on our matches, and its own pipeline (its SIFT, matcher and
    ``estimate_calibrated_two_view_geometry``) on the images, features cached per frame, its
    SIFT started at the same first octave as ours."""

    def __init__(
        self, camera: Any, image: Callable[[int], np.ndarray], first_octave: int = -1
    ) -> None:
        from quadavoid.recon.reference import PycolmapPipeline

        self.camera = camera
        self.image = image
        self.pipeline = PycolmapPipeline(camera, first_octave=first_octave)
        self.feats: dict[int, Any] = {}
        self.feat_time: dict[int, float] = {}

    def _feature(self, k: int) -> Any:
        if k not in self.feats:
            from quadavoid.recon.features import as_gray

            tic = time.perf_counter()
            self.feats[k] = self.pipeline.extract(as_gray(self.image(k)))
            self.feat_time[k] = time.perf_counter() - tic
        return self.feats[k]

    def compare(
        self, i: int, j: int, f1: Features, f2: Features, matches: np.ndarray, res: TwoViewResult
    ) -> dict[str, Any]:
        from quadavoid.recon.reference import pycolmap_relative_pose

        out: dict[str, Any] = {}
        if len(matches) >= 8:
            cam = self.camera
            u1 = cam.undistort_pixels(f1.keypoints[matches[:, 0]])
            u2 = cam.undistort_pixels(f2.keypoints[matches[:, 1]])
            out.update(self._diff("pycolmap", pycolmap_relative_pose(u1, u2, cam), res))
        else:
            out["pycolmap_status"] = "skipped: fewer than 8 matches"
        p1, p2 = self._feature(i), self._feature(j)
        ref = self.pipeline.two_view(p1, p2)
        ref.time_s += self.feat_time.get(j, 0.0)  # one new frame's features per pair
        out.update(self._diff("pycolmap_pipeline", ref, res))
        return out

    @staticmethod
    def _diff(prefix: str, ref: Any, res: TwoViewResult) -> dict[str, Any]:
        out: dict[str, Any] = {f"{prefix}_time_s": ref.time_s}
        out[f"{prefix}_num_inliers"] = ref.num_inliers
        out[f"{prefix}_status"] = "ok" if ref.R is not None else ref.error
        if ref.R is not None and ref.error:
            out[f"{prefix}_status"] = f"ok ({ref.error})"  # e.g. COLMAP classed it PLANAR
        if ref.R is not None and res.has_pose:
            out[f"{prefix}_rot_diff_deg"] = rotation_error_deg(res.R_cam2_from_cam1, ref.R)
            out[f"{prefix}_trans_dir_diff_deg"] = translation_direction_error_deg(
                res.t_cam2_from_cam1, ref.t
            )
        return out
