"""SIFT features (OpenCV) and matching: k-NN, Lowe's ratio test and a mutual check."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from quadavoid import checks
from quadavoid.recon.errors import ReconstructionError


@dataclass(frozen=True)
class FeatureOptions:
    """SIFT detector settings (OpenCV's names)."""

    max_features: int = 0  # keep the strongest N keypoints; 0 = all (OpenCV's nfeatures)
    contrast_threshold: float = 0.04  # OpenCV's default; lower finds more, weaker keypoints
    edge_threshold: float = 10.0  # Lowe's r; larger keeps more edge-like keypoints
    # The pyramid's first octave, COLMAP's name: -1 (OpenCV's and COLMAP's default) doubles the
    # image first (Lowe 2004 §3.3: about 4× more stable keypoints, ~4× the time); 0 starts at
    # the image's own resolution, keypoints of scale ≥ 1.6 px only; None chooses by the
    # image's size (first_octave_for). See extract_features.
    first_octave: int | None = -1

    def __post_init__(self) -> None:
        checks.integer(self, "max_features", minimum=0)
        checks.positive(self, "contrast_threshold")
        checks.positive(self, "edge_threshold")
        if self.first_octave is not None:
            checks.integer(self, "first_octave")
            checks.one_of(self, "first_octave", (-1, 0))

    def octave_for(self, width: int, height: int) -> int:
        """The first octave used on a `width` × `height` image."""
        if self.first_octave is not None:
            return int(self.first_octave)
        return first_octave_for(width, height)


# Images at least this wide (or tall) start SIFT at octave 0 when the first octave is chosen by
# size. Doubling a small frame is where octave -1 pays: on templeRing (640 × 480, a small
# object) the sequence model's rotation error median is 0.14° from -1 and 0.45° from 0. On
# KITTI (1226 × 370) octave 0 registers the same 60/60 frames, 3× faster, and with the lens
# refined its trajectory is better (ATE 0.043 m against 0.069 m; drift 1.4 % against 3.6 %).
# On VGG's Merton College I (1024 × 768, 3 views) octave 0 gives the same rotations (0.35°
# against 0.34°) 12× faster. The threshold lies between the small frames (templeRing's,
# EuRoC's 752 px) and the large (Merton's, KITTI's); README, "quadavoid reconstruct".
OCTAVE_0_MIN_SIDE_PX = 1000


def first_octave_for(width: int, height: int) -> int:
    """SIFT's first octave chosen by image size: 0 when the longer side is at least
    :data:`OCTAVE_0_MIN_SIDE_PX` pixels, else -1 (the image doubled)."""
    return 0 if max(int(width), int(height)) >= OCTAVE_0_MIN_SIDE_PX else -1


@dataclass(frozen=True)
class MatchOptions:
    """Descriptor matching settings."""

    ratio: float = 0.8  # Lowe's ratio: best / second-best distance must be below this
    mutual: bool = True  # keep a match only if it is also the best match in reverse

    def __post_init__(self) -> None:
        checks.in_range(self, "ratio", 0.0, 1.0, low_open=True)
        checks.boolean(self, "mutual")


@dataclass(frozen=True, eq=False)
class Features:
    """Keypoints of one image: ``keypoints`` (N, 2) distorted pixels, ``descriptors`` (N, 128)."""

    keypoints: np.ndarray  # (N, 2) float64, OpenCV pixel convention (centre of top-left = 0, 0)
    descriptors: np.ndarray  # (N, 128) float32
    sizes: np.ndarray  # (N,) keypoint diameters in px

    def __len__(self) -> int:
        return int(self.keypoints.shape[0])


def as_gray(image: np.ndarray) -> np.ndarray:
    """8-bit single-channel view of an image (gray, BGR or BGRA)."""
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] in (3, 4):
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    if img.ndim != 2 or img.size == 0:
        raise ReconstructionError(f"expected a gray or colour image, got shape {img.shape}")
    if img.dtype != np.uint8:
        raise ReconstructionError(f"expected an 8-bit image, got dtype {img.dtype}")
    return img


_UPSAMPLE_SHIFT_PX = 0.25  # OpenCV SIFT's keypoints minus the true positions (docstring below)


def extract_features(image: np.ndarray, options: FeatureOptions | None = None) -> Features:
    """OpenCV SIFT keypoints and descriptors of one image (compute once per frame, reuse).

    OpenCV always starts its pyramid at octave -1 (the image upsampled 2×). ``first_octave=0``
    is obtained by giving it the image area-averaged to half size: its octave -1 is then the
    full-resolution grid, and the half image loses only what lies above half its Nyquist
    frequency, which the σ = 1.6 px base blur of octave 0 removes anyway (gain at 0.25
    cycles/px: exp(-2π²σ²f²) = 0.04). Keypoints are mapped back to full-resolution pixels.

    OpenCV doubles the image with a plain 2× resize (pixel centres x -> 2x + 0.5) but halves
    the keypoints' coordinates back (2x -> x): every keypoint comes out 0.25 px right of and
    below where it is, measured on blobs at known positions (a test). That shift is taken off
    here. (OpenCV's ``enable_precise_upscale`` removes it too, but its resampling detects a
    different set of keypoints, measured worse: pair confidences on the rendered corridor fell
    under 0.5, one KITTI pair failed at octave 0, the templeRing flights collided.)
    """
    opt = options or FeatureOptions()
    gray = as_gray(image)
    sift = cv2.SIFT_create(
        nfeatures=opt.max_features,
        contrastThreshold=opt.contrast_threshold,
        edgeThreshold=opt.edge_threshold,
    )
    scale = 1.0
    if opt.octave_for(gray.shape[1], gray.shape[0]) == 0 and min(gray.shape) >= 2:
        h, w = gray.shape
        gray = cv2.resize(gray, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
        scale = 2.0
    kps, desc = sift.detectAndCompute(gray, None)
    if desc is None or len(kps) == 0:
        return Features(np.zeros((0, 2)), np.zeros((0, 128), np.float32), np.zeros(0))
    pts = np.array([k.pt for k in kps], dtype=np.float64) - _UPSAMPLE_SHIFT_PX
    sizes = np.array([k.size for k in kps], dtype=np.float64)
    if scale != 1.0:
        # half-image pixel i covers full pixels 2i and 2i+1: centre 2i + 0.5
        pts = scale * pts + 0.5 * (scale - 1.0)
        sizes = scale * sizes
    return Features(pts, desc.astype(np.float32, copy=False), sizes)


_DENSE_MATCH_MAX = 16_000_000  # descriptor pairs (64 MB of float32) for the dense path


def match_features(f1: Features, f2: Features, options: MatchOptions | None = None) -> np.ndarray:
    """Indices (M, 2) [i in f1, j in f2] of matches passing the ratio test (and mutual check).

    Exact L2 nearest neighbours. Up to a few thousand descriptors per image one BLAS product
    gives every distance, and one pass over it both directions (the mutual check comes for
    free; ``recon._match_kernel``): the same matches as ``cv2.BFMatcher`` (a test checks), on
    KITTI frames in 9 ms where its ``knnMatch`` alone takes 44 ms (1 750 × 1 700 descriptors).
    Larger sets go through ``cv2.BFMatcher``.
    """
    opt = options or MatchOptions()
    if len(f1) < 2 or len(f2) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    if len(f1) * len(f2) > _DENSE_MATCH_MAX:
        return _match_opencv(f1, f2, opt)
    from quadavoid.recon._match_kernel import nearest_two_and_reverse

    A, B = f1.descriptors, f2.descriptors
    # d²(i, j) = |a_i|² + |b_j|² − 2 a_i·b_j, reduced in one pass over the product
    best, d_best, d_second, col_best = nearest_two_and_reverse(
        A @ B.T, (A * A).sum(1), (B * B).sum(1)
    )
    rows = np.arange(len(A))
    keep = d_best < opt.ratio**2 * d_second  # Lowe 2004 §7.1, on squared distances
    if opt.mutual:
        keep &= col_best[best] == rows
    return np.column_stack([rows[keep], best[keep]]).astype(np.int64)


def _match_opencv(f1: Features, f2: Features, opt: MatchOptions) -> np.ndarray:
    bf = cv2.BFMatcher(cv2.NORM_L2)
    knn = [m for m in bf.knnMatch(f1.descriptors, f2.descriptors, k=2) if len(m) == 2]
    qi = np.array([m[0].queryIdx for m in knn], dtype=np.int64)
    ti = np.array([m[0].trainIdx for m in knn], dtype=np.int64)
    d0 = np.array([m[0].distance for m in knn])
    d1 = np.array([m[1].distance for m in knn])
    keep = d0 < opt.ratio * d1
    qi, ti = qi[keep], ti[keep]
    if opt.mutual and qi.size:
        back = bf.match(f2.descriptors, f1.descriptors)
        best_back = np.full(len(f2), -1, dtype=np.int64)
        best_back[[m.queryIdx for m in back]] = [m.trainIdx for m in back]
        keep = best_back[ti] == qi
        qi, ti = qi[keep], ti[keep]
    return np.column_stack([qi, ti])
