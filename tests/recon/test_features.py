"""SIFT extraction and matching: a known image shift, the mutual check, OpenCV equivalence."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from quadavoid.errors import OptionsError
from quadavoid.recon import ReconstructionError, extract_features, match_features
from quadavoid.recon.features import FeatureOptions, MatchOptions


def _texture(seed=0, size=(360, 480), cell=8):
    rng = np.random.default_rng(seed)
    img = cv2.resize(
        rng.integers(0, 255, (size[0] // cell, size[1] // cell), dtype=np.uint8),
        size[::-1],
        interpolation=cv2.INTER_CUBIC,
    )
    return cv2.GaussianBlur(img, (0, 0), 1.0)


def test_shifted_image_matches_the_shift():
    img = _texture()
    shifted = np.roll(img, (7, -12), axis=(0, 1))
    f1, f2 = extract_features(img), extract_features(shifted)
    assert len(f1) > 200
    m = match_features(f1, f2)
    d = f2.keypoints[m[:, 1]] - f1.keypoints[m[:, 0]]
    good = np.all(np.abs(d - [-12, 7]) < 0.5, axis=1)
    assert len(m) > 150
    assert good.mean() > 0.98


@pytest.mark.parametrize("first_octave", [-1, 0])
def test_keypoints_sit_on_blobs_at_known_positions(first_octave):
    """Absolute positions, in OpenCV's pixel convention (pixel centres at integers): Gaussian
    blobs at random sub-pixel centres. OpenCV's default 2× upsampling would put the keypoints
    0.25 px right and below (0.5 px through octave 0's half image): a principal-point error
    that no relative (shift, scale) test can see."""
    rng = np.random.default_rng(7)
    yy, xx = np.mgrid[0:240, 0:320].astype(np.float64)
    offsets = []
    for _ in range(12):
        cx, cy, s = rng.uniform(60, 260), rng.uniform(60, 180), rng.uniform(3.0, 6.0)
        blob = 60 + 150 * np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * s * s))
        f = extract_features(blob.astype(np.uint8), FeatureOptions(first_octave=first_octave))
        if len(f):  # a blob of the smallest size may fall under octave 0's scales
            k = np.argmin(np.linalg.norm(f.keypoints - [cx, cy], axis=1))
            offsets.append(f.keypoints[k] - [cx, cy])
    assert len(offsets) >= 8
    bias = np.mean(offsets, axis=0)
    assert np.all(np.abs(bias) < 0.05), bias  # measured: within 0.005 px


def test_first_octave_0_keypoints_are_in_full_resolution_pixels():
    # The same texture at twice the resolution, detected from its octave 0 (half image inside
    # OpenCV's octave -1), must give the original's octave -1 keypoints at 2x + 0.5 (the pixel
    # centre map of a 2× enlargement), same sizes ×2 and the same descriptors.
    img = _texture(3)
    big = cv2.resize(img, (2 * img.shape[1], 2 * img.shape[0]), interpolation=cv2.INTER_LINEAR)
    small = extract_features(img)
    large = extract_features(big, FeatureOptions(first_octave=0))
    m = match_features(small, large)
    assert len(m) > 0.5 * min(len(small), len(large))
    d = large.keypoints[m[:, 1]] - (2.0 * small.keypoints[m[:, 0]] + 0.5)
    assert np.median(np.abs(d)) < 0.1
    ratio = large.sizes[m[:, 1]] / small.sizes[m[:, 0]]
    assert abs(np.median(ratio) - 2.0) < 0.05


def test_first_octave_0_recovers_a_shift_and_is_cheaper():
    img = _texture(4, size=(480, 640))
    shifted = np.roll(img, (9, -5), axis=(0, 1))
    opt = FeatureOptions(first_octave=0)
    f1, f2 = extract_features(img, opt), extract_features(shifted, opt)
    m = match_features(f1, f2)
    d = f2.keypoints[m[:, 1]] - f1.keypoints[m[:, 0]]
    assert np.mean(np.all(np.abs(d - [-5, 9]) < 0.5, axis=1)) > 0.97
    fine = _texture(5, size=(480, 640), cell=2)  # detail at 2 px: octave -1's scales
    assert len(extract_features(fine, opt)) < 0.2 * len(extract_features(fine))
    with pytest.raises(OptionsError, match=r"first_octave must be one of \(-1, 0\), got 1"):
        FeatureOptions(first_octave=1)


def test_first_octave_none_chooses_by_image_size():
    """None doubles images under 1000 px on their longer side and starts larger ones at 0:
    the same keypoints as the explicit octave, each side of the threshold."""
    from quadavoid.recon.features import OCTAVE_0_MIN_SIDE_PX, first_octave_for

    assert OCTAVE_0_MIN_SIDE_PX == 1000
    assert first_octave_for(999, 999) == -1 and first_octave_for(640, 480) == -1
    assert first_octave_for(1000, 10) == 0 and first_octave_for(370, 1226) == 0
    auto = FeatureOptions(first_octave=None)
    assert auto.octave_for(1226, 370) == 0 and FeatureOptions().octave_for(1226, 370) == -1
    for size, octave in (((400, 999), -1), ((400, 1000), 0)):
        img = _texture(6, size=size)
        a = extract_features(img, auto)
        b = extract_features(img, FeatureOptions(first_octave=octave))
        np.testing.assert_array_equal(a.keypoints, b.keypoints)


def _bf_reference(f1, f2, ratio, mutual):
    """Matches as OpenCV computes them: BFMatcher.knnMatch(k=2), Lowe's ratio on the L2
    distances, and for the mutual check BFMatcher.match in the reverse direction."""
    bf = cv2.BFMatcher(cv2.NORM_L2)
    out = set()
    back = {m.queryIdx: m.trainIdx for m in bf.match(f2.descriptors, f1.descriptors)}
    for m in bf.knnMatch(f1.descriptors, f2.descriptors, k=2):
        if len(m) == 2 and m[0].distance < ratio * m[1].distance:
            if not mutual or back.get(m[0].trainIdx) == m[0].queryIdx:
                out.add((m[0].queryIdx, m[0].trainIdx))
    return out


@pytest.mark.parametrize(
    "opt", [MatchOptions(), MatchOptions(mutual=False), MatchOptions(ratio=0.6)], ids=str
)
def test_matching_equals_opencv_bfmatcher_knn_ratio_mutual(opt, monkeypatch):
    import quadavoid.recon.features as features_mod

    img = _texture(1)
    warped = cv2.warpAffine(img, cv2.getRotationMatrix2D((240, 180), 8, 1.05), (480, 360))
    f1, f2 = extract_features(img), extract_features(warped)
    ref = _bf_reference(f1, f2, opt.ratio, opt.mutual)
    assert len(ref) > 50
    dense = {tuple(r) for r in match_features(f1, f2, opt)}
    assert len(dense ^ ref) <= 1  # float32 ties at most
    # the large-set path (through cv2.BFMatcher) gives the same matches
    monkeypatch.setattr(features_mod, "_DENSE_MATCH_MAX", 0)
    large = {tuple(r) for r in match_features(f1, f2, opt)}
    assert len(large ^ ref) <= 1


def test_mutual_check_only_removes_matches():
    img = _texture(2)
    f1 = extract_features(img)
    f2 = extract_features(cv2.GaussianBlur(img, (0, 0), 2.0))
    both = {tuple(r) for r in match_features(f1, f2, MatchOptions(mutual=True))}
    one = {tuple(r) for r in match_features(f1, f2, MatchOptions(mutual=False))}
    assert both <= one


def test_blank_image_has_no_features_and_no_matches():
    f = extract_features(np.full((100, 100), 128, np.uint8))
    assert len(f) == 0 and f.keypoints.shape == (0, 2)
    assert match_features(f, f).shape == (0, 2)


def test_bad_images_raise():
    with pytest.raises(ReconstructionError, match="8-bit"):
        extract_features(np.zeros((10, 10), np.float32))
    with pytest.raises(ReconstructionError, match="gray or colour"):
        extract_features(np.zeros((10,), np.uint8))


def test_one_pass_reduction_keeps_numpys_values_and_ties():
    """The matcher's one-pass kernel against numpy's own reductions of the same distance
    matrix, with duplicated descriptors on both sides (exact ties: numpy's argmin keeps the
    first index, and the second-nearest distance then equals the nearest)."""
    from quadavoid.recon._match_kernel import nearest_two_and_reverse

    rng = np.random.default_rng(7)
    A = rng.integers(0, 60, (300, 128)).astype(np.float32)
    B = rng.integers(0, 60, (280, 128)).astype(np.float32)
    A[17] = A[3]  # two rows alike: the reverse-nearest of their columns is the first
    B[40] = B[9]  # two columns alike: a row nearest to them has d_second == d_best
    B[100] = A[5]  # an exact match (distance 0)
    dot, n1, n2 = A @ B.T, (A * A).sum(1), (B * B).sum(1)
    d2 = n1[:, None] + n2[None, :] - 2.0 * dot
    best, d_best, d_second, col_best = nearest_two_and_reverse(dot, n1, n2)
    rows = np.arange(len(A))
    np.testing.assert_array_equal(best, np.argmin(d2, axis=1))
    np.testing.assert_array_equal(d_best, d2[rows, best])
    masked = d2.copy()
    masked[rows, best] = np.inf
    np.testing.assert_array_equal(d_second, masked.min(axis=1))
    np.testing.assert_array_equal(col_best, np.argmin(d2, axis=0))
    assert col_best[best[3]] == 3 and best[5] == 100 and d_best[5] == 0.0
    tied = np.flatnonzero(np.isin(best, [9, 40]))
    assert len(tied) and np.all(d_second[tied] == d_best[tied])
    assert not np.any(best == 40)  # the later of two equal columns is never the nearest
