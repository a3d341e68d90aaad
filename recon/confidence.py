"""How sure a two-view pose is: calibrated standard deviations and one confidence in [0, 1].

The covariance comes from the refinement's Jacobian at the solution
(:func:`quadavoid.recon.pose.relative_pose_covariance`). It is first-order and assumes that
the inliers are right and their errors independent; it says nothing of a pose that sits in
the wrong basin (a twisted pair, a reversed translation, a pose fitted to a repeated pattern)
or of matches that agree on a wrong geometry. The confidence therefore multiplies four
factors, each in [0, 1], which each answer one question a photogrammetrist asks of a pair:

- ``precision``: is the rotation determined to a fraction of a degree? ``1 / (1 + (σ_R / s)²)``
  with σ_R the calibrated ``rot_sigma_deg`` and s = ``ROT_SIGMA_SCALE_DEG``.
- ``support``: do most matches agree? The inlier ratio, ramped from ``INLIER_RATIO_LOW`` (0)
  to ``INLIER_RATIO_HIGH`` (1), times ``1 − exp(−n / INLIERS_SCALE)`` for n inliers.
- ``geometry``: is there parallax? The median ray angle of the inliers over
  ``TRI_ANGLE_SCALE_DEG`` (capped at 1), floored at ``TRI_ANGLE_FLOOR``: a small baseline
  spoils the translation direction more than the rotation, which the covariance already says.
- ``epipolar``: does an epipolar geometry explain the matches better than a homography?
  ``1`` for H/F inlier ratios up to ``H_RATIO_LOW``, falling linearly to 0 at 1.

Status (:func:`status_from`): ``failed`` when no pose was estimated, ``uncertain`` when the
confidence is below ``min_confidence`` or the calibrated 3σ rotation bound exceeds
``max_rot_sigma_deg``·3, ``ok`` otherwise. The constants below were chosen on the calibration
sets of ``benchmarks/calib_pose_uncertainty.py`` (README: "How sure a pose is").
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quadavoid.recon.pose import PoseCovariance

# The Gauss–Newton σ is multiplied by this before it is reported: on real images the Sampson
# residuals of the inliers are truncated at the inlier threshold and not independent (matches
# cluster on texture, SIFT localisation errors correlate across scales), so the raw σ is
# optimistic. Chosen on the calibration sets so that ~68 % of true rotation errors fall
# within 1σ (benchmarks/calib_pose_uncertainty.py prints the raw and the inflated coverage).
SIGMA_INFLATION = 1.0
ROT_SIGMA_SCALE_DEG = 0.5
INLIER_RATIO_LOW = 0.15
INLIER_RATIO_HIGH = 0.5
INLIERS_SCALE = 30.0
TRI_ANGLE_SCALE_DEG = 1.0
TRI_ANGLE_FLOOR = 0.5
H_RATIO_LOW = 0.8
DEFAULT_MIN_CONFIDENCE = 0.5  # the calibrated default of ``min_confidence``
DEFAULT_MAX_ROT_SIGMA_DEG = 1.0  # an "ok" pose's calibrated rotation σ is at most this


@dataclass(frozen=True)
class PoseAssessment:
    """What a pose's uncertainty is, in degrees, and how far to trust it.

    Frames: rotation covariances are of δ in ``R_true = Exp(δ) · R_cam2_from_cam1``, on
    camera 2's axes (x right, y down, z forward); the translation-direction covariance is of
    the unit direction's small rotation, also on camera 2's axes (rank 2: no spread along t).
    """

    rot_sigma_deg: float  # √trace of the rotation covariance (calibrated): RMS error angle, °
    trans_dir_sigma_deg: float  # √trace of the direction covariance (calibrated): RMS angle, °
    rot_cov_deg2: np.ndarray  # (3, 3) °², camera 2
    trans_dir_cov_deg2: np.ndarray  # (3, 3) °², camera 2, rank 2
    residual_sigma_px: float  # σ of the inliers' Sampson distances, px
    confidence: float  # product of the factors, in [0, 1]
    factors: dict[str, float] = field(default_factory=dict)  # precision, support, geometry, …

    def to_dict(self) -> dict[str, Any]:
        return {
            "rot_sigma_deg": self.rot_sigma_deg,
            "trans_dir_sigma_deg": self.trans_dir_sigma_deg,
            "rot_cov_deg2": self.rot_cov_deg2.tolist(),
            "trans_dir_cov_deg2": self.trans_dir_cov_deg2.tolist(),
            "residual_sigma_px": self.residual_sigma_px,
            "confidence": self.confidence,
            "confidence_factors": dict(self.factors),
        }


def _ramp(x: float, lo: float, hi: float) -> float:
    return float(np.clip((x - lo) / (hi - lo), 0.0, 1.0))


def assess_pose(
    covariance: PoseCovariance | None,
    inlier_ratio: float,
    num_inliers: int,
    median_tri_angle_deg: float,
    h_inlier_ratio: float,
) -> PoseAssessment | None:
    """The calibrated sigmas and the confidence of one pose; None without a covariance."""
    if covariance is None:
        return None
    k2 = SIGMA_INFLATION**2
    deg2 = np.degrees(1.0) ** 2
    rot_cov = covariance.rot_cov * k2 * deg2
    t_cov = covariance.trans_dir_cov * k2 * deg2
    rot_sigma = float(np.sqrt(max(np.trace(rot_cov), 0.0)))
    t_sigma = float(np.sqrt(max(np.trace(t_cov), 0.0)))
    factors = {
        "precision": 1.0 / (1.0 + (rot_sigma / ROT_SIGMA_SCALE_DEG) ** 2),
        "support": _ramp(inlier_ratio, INLIER_RATIO_LOW, INLIER_RATIO_HIGH)
        * (1.0 - float(np.exp(-num_inliers / INLIERS_SCALE))),
        "geometry": max(TRI_ANGLE_FLOOR, min(1.0, median_tri_angle_deg / TRI_ANGLE_SCALE_DEG)),
        "epipolar": 1.0 - _ramp(h_inlier_ratio, H_RATIO_LOW, 1.0),
    }
    conf = float(np.prod(list(factors.values())))
    return PoseAssessment(
        rot_sigma,
        t_sigma,
        rot_cov,
        t_cov,
        covariance.residual_sigma_px,
        conf,
        factors,
    )


def status_from(
    assessment: PoseAssessment | None, min_confidence: float, max_rot_sigma_deg: float
) -> tuple[str, str]:
    """(status, reason) of an estimated pose: ``ok`` or ``uncertain`` (see the module doc)."""
    if assessment is None:
        return "uncertain", "no covariance: the pose's Jacobian is rank-deficient"
    if assessment.confidence < min_confidence:
        worst = min(assessment.factors, key=assessment.factors.get)
        return (
            "uncertain",
            f"confidence {assessment.confidence:.2f} < {min_confidence:g} "
            f"(weakest: {worst} {assessment.factors[worst]:.2f})",
        )
    if assessment.rot_sigma_deg > max_rot_sigma_deg:
        return (
            "uncertain",
            f"rotation σ {assessment.rot_sigma_deg:.2f}° > {max_rot_sigma_deg:g}°",
        )
    return "ok", ""
