"""Pose-error metrics against closed forms: rotations of known angle, translations of known
direction, and the median / p90 / max summary on hand-counted samples."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from quadavoid.recon.metrics import (
    rotation_error_deg,
    summarize,
    translation_direction_error_deg,
)


def _rot(axis, deg):
    """Rodrigues' formula written out: rotation by ``deg`` about the unit ``axis``."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    t = np.radians(deg)
    return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K


@pytest.mark.parametrize("deg", [0.0, 0.01, 1.0, 30.0, 90.0, 179.0, 180.0])
@pytest.mark.parametrize("axis", [(1, 0, 0), (0, 1, 0), (1, 2, -3)])
def test_rotation_error_is_the_angle_between_the_rotations(axis, deg):
    R_gt = _rot((0.3, -0.2, 0.9), 37.0)
    R_est = R_gt @ _rot(axis, deg)  # R_estᵀ R_gt is a rotation by −deg about axis
    assert rotation_error_deg(R_est, R_gt) == pytest.approx(deg, abs=2e-6)
    assert rotation_error_deg(R_gt, R_est) == pytest.approx(deg, abs=2e-6)


def test_rotation_error_of_a_rotation_by_a_small_angle_keeps_precision():
    # arccos near 1 loses digits: 0.01° must still come out to 1e-4 relative
    assert rotation_error_deg(_rot((0, 0, 1), 0.01), np.eye(3)) == pytest.approx(0.01, rel=1e-3)


@pytest.mark.parametrize(
    "t_est, t_gt, expected",
    [
        ((1, 0, 0), (5, 0, 0), 0.0),  # scale does not count
        ((1, 0, 0), (0, 2, 0), 90.0),
        ((1, 0, 0), (-3, 0, 0), 180.0),  # a reversed translation is 180°, not 0°
        ((1, 1, 0), (1, 0, 0), 45.0),
        ((1, 0, 0), (1, np.sqrt(3), 0), 60.0),
    ],
)
def test_translation_direction_error(t_est, t_gt, expected):
    assert translation_direction_error_deg(np.array(t_est), np.array(t_gt)) == pytest.approx(
        expected, abs=1e-6
    )


def test_summarize_median_p90_max_of_finite_values():
    values = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, None, float("nan"), np.inf]
    s = summarize(values)
    # linear-interpolated 90th percentile of 1..10: position 0.9 · 9 = 8.1 -> 9.1
    assert s == {"median": 5.5, "p90": pytest.approx(9.1), "max": 10.0}
    assert summarize([]) == {"median": None, "p90": None, "max": None}
    assert summarize([None, float("nan")]) == {"median": None, "p90": None, "max": None}


def test_a_small_rotation_error_is_not_clamped_to_zero():
    # 0.007° about an oblique axis (OpenCV's Rodrigues builds it), in a matrix that is
    # orthonormal only to ~7 digits, as KITTI's printed poses are
    axis = np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)
    R_gt = cv2.Rodrigues(axis * np.radians(0.007))[0] * (1 + 2e-7)
    assert (np.trace(R_gt) - 1) / 2 > 1  # the arccos of the trace would clamp to 0°
    err = rotation_error_deg(np.eye(3), R_gt)
    assert err == pytest.approx(0.007, rel=1e-4)
    assert f"{err:.3f}" == "0.007"


def test_a_small_translation_direction_error_is_exact():
    a = np.radians(1e-5)
    assert translation_direction_error_deg(
        np.array([0.0, 0.0, 2.0]), np.array([np.sin(a), 0.0, np.cos(a)])
    ) == pytest.approx(1e-5, rel=1e-6)
