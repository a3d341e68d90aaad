"""Accuracy on the shared real data against ground truth, OpenCV and pycolmap (same matches).

The reference libraries are called as ANCHORS.md measured them, on our matches (ratio 0.8
plus mutual check), in the same run. The bars are the issue's, on every third pair (fast) and on
all pairs (slow, also the pycolmap-agreement bar); measured full-sequence values are in the
comments (reproduce with ``python benchmarks/bench_recon.py``).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from quadavoid.datasets import load_scene
from quadavoid.recon import (
    FeatureOptions,
    TwoViewOptions,
    estimate_two_view,
    extract_features,
    match_features,
)
from quadavoid.recon.metrics import rotation_error_deg, translation_direction_error_deg
from quadavoid.recon.reference import opencv_relative_pose, pycolmap_relative_pose

pytestmark = pytest.mark.data

KITTI = "kitti_odometry_07_frames0000-0059"
TEMPLE = "middlebury_templeRing"


@functools.cache
def _sequence(folder: str):
    return load_scene(folder)


@functools.cache
def _frame_features(folder: str, i: int, first_octave: int = -1):
    # once per frame, shared by its pairs
    return extract_features(_sequence(folder).image(i), FeatureOptions(first_octave=first_octave))


def _evaluate(folder, pairs, methods=("refined", "opencv", "pycolmap"), first_octave=-1):
    seq = _sequence(str(folder))

    class _Feats:
        def __getitem__(self, i):
            return _frame_features(str(folder), i, first_octave)

    feats = _Feats()
    cam = seq.camera
    errs = {m: {"rot": [], "trans": [], "failed": 0, "R": []} for m in methods}
    for i in pairs:
        m = match_features(feats[i], feats[i + 1])
        p1, p2 = feats[i].keypoints[m[:, 0]], feats[i + 1].keypoints[m[:, 1]]
        R_gt, t_gt = seq.relative_pose(i, i + 1)
        for method in methods:
            if method in ("paper", "refined"):
                r = estimate_two_view(p1, p2, cam, TwoViewOptions(method=method))
                R, t = (r.R_cam2_from_cam1, r.t_cam2_from_cam1) if r.has_pose else (None, None)
            elif method == "opencv":
                n1, n2 = cam.normalized_from_pixels(p1), cam.normalized_from_pixels(p2)
                ref = opencv_relative_pose(n1, n2, cam.fx)
                R, t = ref.R, ref.t
            else:
                ref = pycolmap_relative_pose(
                    cam.undistort_pixels(p1), cam.undistort_pixels(p2), cam
                )
                R, t = ref.R, ref.t
            e = errs[method]
            e["R"].append(R)
            if R is None:
                e["failed"] += 1
                continue
            e["rot"].append(rotation_error_deg(R, R_gt))
            e["trans"].append(translation_direction_error_deg(t, t_gt))
    return errs


def _med(e, key):
    return float(np.median(e[key]))


def _p90(e, key):
    return float(np.percentile(e[key], 90))


@pytest.mark.slow
def test_kitti_subset_beats_opencv_and_pycolmap(dataset):
    errs = _evaluate(dataset(KITTI), range(0, 59, 3))  # 20 pairs
    ours, cv, pc = errs["refined"], errs["opencv"], errs["pycolmap"]
    assert ours["failed"] == 0
    assert _med(ours, "rot") <= 0.05
    assert _med(ours, "trans") <= 1.5
    assert _p90(ours, "trans") <= 4.0
    for ref in (cv, pc):
        assert _med(ours, "rot") < _med(ref, "rot")
        assert _med(ours, "trans") < _med(ref, "trans")
        assert _p90(ours, "trans") < _p90(ref, "trans")


@pytest.mark.slow
def test_kitti_first_octave_0_all_pairs_meets_the_bars(dataset):
    # SIFT from the full-resolution octave (~4× faster, the benchmark's speed setting): on
    # 1226×370 street frames it keeps the accuracy bars, still ahead of both references
    errs = _evaluate(dataset(KITTI), range(59), first_octave=0)
    ours, cv, pc = errs["refined"], errs["opencv"], errs["pycolmap"]
    assert ours["failed"] == 0
    assert _med(ours, "rot") <= 0.05  # measured 0.027°
    assert _med(ours, "trans") <= 1.5  # measured 0.68°
    assert _p90(ours, "trans") <= 4.0  # measured 1.69°
    # measured 3.45° (pair 11); 5.67° on pair 25 when the refinement dropped the loss's
    # curvature from its Hessian and settled in a worse basin
    assert max(ours["trans"]) < 5.0
    for ref in (cv, pc):
        assert _med(ours, "rot") < _med(ref, "rot")
        assert _med(ours, "trans") < _med(ref, "trans")


@pytest.mark.slow
def test_temple_subset_beats_opencv_and_pycolmap(dataset):
    errs = _evaluate(dataset(TEMPLE), range(0, 46, 3))  # 16 pairs
    ours, cv, pc = errs["refined"], errs["opencv"], errs["pycolmap"]
    assert _med(ours, "rot") <= 0.4
    assert _med(ours, "trans") <= 1.2
    assert ours["failed"] <= 2  # pairs with < 35 matches are reported failed, not guessed
    for ref in (cv, pc):
        assert _med(ours, "rot") < _med(ref, "rot")
        assert _med(ours, "trans") < _med(ref, "trans")


@pytest.mark.slow
def test_kitti_all_pairs_issue_bars_and_pycolmap_agreement(dataset):
    errs = _evaluate(dataset(KITTI), range(59), ("paper", "refined", "opencv", "pycolmap"))
    ours = errs["refined"]
    assert ours["failed"] == 0
    assert _med(ours, "rot") <= 0.05  # measured 0.026°
    assert _med(ours, "trans") <= 1.5  # measured 0.62°
    assert _p90(ours, "trans") <= 4.0  # measured 1.70°
    assert max(ours["trans"]) < 5.0  # no reversed translation (OpenCV's worst: 176°)
    for ref in (errs["opencv"], errs["pycolmap"]):
        assert _med(ours, "rot") < _med(ref, "rot")
        assert _med(ours, "trans") < _med(ref, "trans")
        assert _p90(ours, "trans") < _p90(ref, "trans")
    # the paper's bare pipeline is worse than the refined one, and still a rotation always
    assert _med(errs["paper"], "trans") > _med(ours, "trans")
    both = zip(ours["R"], errs["pycolmap"]["R"], strict=True)
    diff = [rotation_error_deg(a, b) for a, b in both if a is not None and b is not None]
    assert np.median(diff) <= 0.05  # the issue's cross-check bar


@pytest.mark.slow
def test_temple_all_pairs_issue_bars(dataset):
    errs = _evaluate(dataset(TEMPLE), range(46))
    ours = errs["refined"]
    assert _med(ours, "rot") <= 0.4  # measured 0.23°
    assert _med(ours, "trans") <= 1.2  # measured 0.29°
    assert ours["failed"] <= 5  # the five pairs with 22–48 mutual matches
    for ref in (errs["opencv"], errs["pycolmap"]):
        assert _med(ours, "rot") < _med(ref, "rot")
        assert _med(ours, "trans") < _med(ref, "trans")
