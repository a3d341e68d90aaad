"""The reference implementations we compare against, called the way ANCHORS.md measured them.

OpenCV: ``cv2.findEssentialMat`` (RANSAC, 0.999, 1 px / f) + ``cv2.recoverPose`` on normalized
coordinates. pycolmap: ``estimate_essential_matrix`` with PINHOLE cameras and default options on
the same matches; and pycolmap's own pipeline (its SIFT, matcher and
``estimate_calibrated_two_view_geometry``) on the images.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np


@dataclass
class ReferencePose:
    """A relative pose from a reference library; ``error`` holds the message when it failed."""

    R: np.ndarray | None
    t: np.ndarray | None
    num_inliers: int
    time_s: float
    error: str = ""


def opencv_relative_pose(
    n1: np.ndarray, n2: np.ndarray, focal_px: float, max_error_px: float = 1.0, seed: int = 0
) -> ReferencePose:
    """cv2.findEssentialMat + recoverPose on normalized coordinates (N, 2) each."""
    cv2.setRNGSeed(seed)
    tic = time.perf_counter()
    try:
        E, mask = cv2.findEssentialMat(
            n1, n2, np.eye(3), cv2.RANSAC, 0.999, max_error_px / focal_px
        )
        if E is None or E.shape != (3, 3):
            # OpenCV returns stacked solutions (3k × 3) when the five-point solver is ambiguous.
            E = None if E is None else E[:3]
        if E is None:
            return ReferencePose(None, None, 0, time.perf_counter() - tic, "no essential matrix")
        n_inl, R, t, _ = cv2.recoverPose(E, n1, n2, np.eye(3), mask=mask.copy())
    except cv2.error as exc:
        return ReferencePose(None, None, 0, time.perf_counter() - tic, f"cv2.error: {exc.err}")
    return ReferencePose(R, t.reshape(3), int(n_inl), time.perf_counter() - tic)


def pycolmap_relative_pose(
    pixels1: np.ndarray, pixels2: np.ndarray, camera: Any, options: Any | None = None
) -> ReferencePose:
    """pycolmap.estimate_essential_matrix on undistorted pixels with a PINHOLE camera."""
    from quadavoid.deps import import_pycolmap

    pycolmap = import_pycolmap()
    cam = camera.to_pycolmap()
    tic = time.perf_counter()
    kw = {} if options is None else {"estimation_options": options}
    res = pycolmap.estimate_essential_matrix(pixels1, pixels2, cam, cam, **kw)
    dt = time.perf_counter() - tic
    if res is None:
        return ReferencePose(None, None, 0, dt, "pycolmap found no essential matrix")
    pose = res["cam2_from_cam1"]
    return ReferencePose(
        np.asarray(pose.rotation.matrix()),
        np.asarray(pose.translation),
        int(res["num_inliers"]),
        dt,
    )


class PycolmapPipeline:
    """pycolmap's own CPU SIFT + matcher + calibrated two-view geometry, features cached."""

    def __init__(self, camera: Any, max_num_features: int = 8192, first_octave: int = -1) -> None:
        from quadavoid.deps import import_pycolmap

        self.pycolmap = pycolmap = import_pycolmap()
        self.camera = camera.to_pycolmap()
        ext = pycolmap.FeatureExtractionOptions()
        ext.sift.max_num_features = max_num_features
        ext.sift.first_octave = first_octave
        ext.use_gpu = False
        # pycolmap 4.2 deprecates Sift for FeatureExtractor, whose extract() takes a Bitmap and
        # returns opaque keypoint objects; Sift still returns plain arrays, so keep it quietly.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            self.sift = pycolmap.Sift(ext, pycolmap.Device.cpu)
        mopt = pycolmap.FeatureMatchingOptions()
        mopt.use_gpu = False
        self.matcher = pycolmap.FeatureMatcher.create(mopt, pycolmap.Device.cpu)

    def extract(self, gray: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.sift.extract(np.ascontiguousarray(gray))

    def two_view(
        self,
        feat1: tuple[np.ndarray, np.ndarray],
        feat2: tuple[np.ndarray, np.ndarray],
        max_H_inlier_ratio: float | None = None,
    ) -> ReferencePose:
        """Match and verify two images' pycolmap features; cam2_from_cam1 of the pair.

        With COLMAP's default ``max_H_inlier_ratio`` (0.8) KITTI's road-dominated pairs are
        classed PLANAR and the pose comes from a homography decomposition; pass 1.0 to force
        the essential-matrix pose.
        """
        pc = self.pycolmap
        tic = time.perf_counter()
        matches = self.matcher.match(None, _desc(pc, feat1[1]), None, _desc(pc, feat2[1]))
        if len(matches) < 8:
            return ReferencePose(None, None, 0, time.perf_counter() - tic, "too few matches")
        opts = pc.TwoViewGeometryOptions()
        opts.compute_relative_pose = True
        if max_H_inlier_ratio is not None:
            opts.max_H_inlier_ratio = max_H_inlier_ratio
        # COLMAP keypoints put the top-left pixel's centre at (0.5, 0.5); our camera uses
        # OpenCV's (0, 0), so shift before giving them to a camera built from our K.
        p1 = feat1[0][:, :2].astype(np.float64) - 0.5
        p2 = feat2[0][:, :2].astype(np.float64) - 0.5
        geom = pc.estimate_calibrated_two_view_geometry(
            self.camera, p1, self.camera, p2, matches.astype(np.uint32), opts
        )
        dt = time.perf_counter() - tic
        pose = geom.cam2_from_cam1
        if len(geom.inlier_matches) == 0 or pose is None:
            return ReferencePose(None, None, 0, dt, f"pycolmap: {geom.config}")
        return ReferencePose(
            np.asarray(pose.rotation.matrix()),
            np.asarray(pose.translation),
            len(geom.inlier_matches),
            dt,
            "" if geom.config == pc.TwoViewGeometryConfiguration.CALIBRATED else str(geom.config),
        )


def _desc(pc: Any, d: np.ndarray) -> Any:
    """COLMAP's matcher takes SIFT descriptors as bytes: ×512 then clamp (its own conversion)."""
    if d.dtype != np.uint8:
        d = np.clip(np.round(512.0 * d), 0, 255).astype(np.uint8)
    return pc.FeatureDescriptors(pc.FeatureExtractorType.SIFT, np.ascontiguousarray(d))
