"""The generic RANSAC loop: trial count formula, exact inlier masks, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from quadavoid.errors import OptionsError
from quadavoid.recon.epipolar import (
    EightPointEstimator,
    essential_from_pose,
    fundamental_from_essential,
    sampson_error_sq,
)
from quadavoid.recon.ransac import RansacOptions, draw_samples, num_trials_required, ransac


def test_num_trials_required_exact_numbers():
    # k = ceil(log(1 - p) / log(1 - w^s)), H&Z Eq. 4.18:
    # log(0.01) / log(1 - 0.5**8) = 1176.62 -> 1177
    assert num_trials_required(500, 1000, 8, 0.99) == 1177
    # 70 % inliers, 99.9 %: log(0.001) / log(1 - 0.7**8) = 116.4 -> 117
    assert num_trials_required(700, 1000, 8, 0.999) == 117
    # 80 % inliers, 4-point homography: log(0.01) / log(1 - 0.8**4) = 8.4 -> 9
    assert num_trials_required(800, 1000, 4, 0.99) == 9
    assert num_trials_required(1000, 1000, 8, 0.99) == 1  # all inliers: one trial suffices
    assert num_trials_required(7, 1000, 8, 0.99) == np.iinfo(np.int64).max  # cannot succeed
    assert num_trials_required(0, 0, 8, 0.99) == 0


def test_draw_samples_are_distinct_and_in_range():
    idx = draw_samples(np.random.default_rng(0), 20, 8, 500)
    assert idx.shape == (500, 8)
    assert idx.min() >= 0 and idx.max() < 20
    assert all(len(set(row)) == 8 for row in idx)
    # every index is drawn about equally often (uniform subsets): 500*8/20 = 200 each
    counts = np.bincount(idx.ravel(), minlength=20)
    assert counts.min() > 140 and counts.max() < 260


def test_options_are_validated():
    for kwargs, field in (
        ({"max_error": 0}, "max_error"),
        ({"max_error": float("nan")}, "max_error"),
        ({"confidence": 1.0}, "confidence"),
        ({"min_num_trials": 100, "max_num_trials": 10}, "max_num_trials"),
        ({"min_num_trials": 2.5}, "min_num_trials"),
        ({"min_inlier_ratio": 1.5}, "min_inlier_ratio"),
        ({"lo_threshold_multiplier": 0.5}, "lo_threshold_multiplier"),
    ):
        with pytest.raises(OptionsError, match=f"^{field} ") as info:
            RansacOptions(**kwargs)
        assert info.value.field == field


def _noise_free_with_outliers(scene_factory, seed=1):
    s = scene_factory(n=500, outlier_ratio=0.3, seed=seed)
    K = s.camera.K
    F = fundamental_from_essential(essential_from_pose(s.R, s.t / np.linalg.norm(s.t)), K, K)
    data = np.hstack([s.pixels1, s.pixels2])
    # Random outliers that happen to land within 5 px of their epipolar line are, by any
    # definition, inliers of the true F; make the truth exact by moving them away.
    near = s.outlier & (sampson_error_sq(F, data) < 25.0)
    data = data[~near]
    truth = s.outlier[~near]
    return data, truth, F


@pytest.mark.parametrize("local_optimization", [False, True])
def test_injected_outliers_give_exact_inlier_mask(scene_factory, local_optimization):
    data, outlier, F_true = _noise_free_with_outliers(scene_factory)
    opts = RansacOptions(max_error=1.0, local_optimization=local_optimization)
    report = ransac(EightPointEstimator(), data, opts, np.random.default_rng(0))
    assert report.success
    np.testing.assert_array_equal(report.inlier_mask, ~outlier)
    assert report.support == np.count_nonzero(~outlier)
    # the model is the true F up to scale and sign
    F = report.model / np.linalg.norm(report.model)
    F *= np.sign(F.ravel() @ F_true.ravel())
    np.testing.assert_allclose(F, F_true, atol=1e-8)


def test_trial_count_adapts_to_inlier_ratio(scene_factory):
    data, outlier, _ = _noise_free_with_outliers(scene_factory)
    opts = RansacOptions(max_error=1.0, min_num_trials=1, batch_size=16, local_optimization=False)
    report = ransac(EightPointEstimator(), data, opts, np.random.default_rng(0))
    w = np.mean(~outlier)
    needed = num_trials_required(int(np.sum(~outlier)), len(data), 8, opts.confidence)
    assert w < 0.75
    # stops within one batch of the number the formula asks for, far below the cap
    assert report.num_trials <= needed + opts.batch_size
    assert report.num_trials < opts.max_num_trials


def test_same_seed_same_result(scene_factory):
    s = scene_factory(n=300, noise_px=0.5, outlier_ratio=0.3, seed=3)
    data = np.hstack([s.pixels1, s.pixels2])
    a = ransac(EightPointEstimator(), data, RansacOptions(), np.random.default_rng(7))
    b = ransac(EightPointEstimator(), data, RansacOptions(), np.random.default_rng(7))
    np.testing.assert_array_equal(a.model, b.model)
    assert a.num_trials == b.num_trials


def test_too_few_points_is_a_failed_report_not_an_exception():
    data = np.random.default_rng(0).uniform(0, 100, (7, 4))
    report = ransac(EightPointEstimator(), data, RansacOptions(), np.random.default_rng(0))
    assert not report.success
    assert report.num_trials == 0
    assert "need >= 8" in report.reason
    assert report.inlier_mask.shape == (7,)


def test_bad_shape_raises():
    with pytest.raises(ValueError, match=r"\(N, D\)"):
        ransac(EightPointEstimator(), np.zeros(12), RansacOptions(), np.random.default_rng(0))
