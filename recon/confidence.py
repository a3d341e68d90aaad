"""How sure a two-view pose is: calibrated standard deviations and one confidence in [0, 1].

Covariance. The refinement's Jacobian at the solution gives the first-order (Gauss–Newton)
covariance Σ of the pose (:func:`quadavoid.recon.pose.relative_pose_covariance`), exact for
independent Gaussian pixel noise (a Monte-Carlo test checks it). Real images add errors that
do not average out over the matches: lens calibration, SIFT localisation errors correlated
across neighbouring keypoints, ground truth that is itself noisy. The reported covariance is
therefore calibrated against ground truth (``benchmarks/calib_pose_uncertainty.py``)::

    Σ_R = k² Σ_GN,R + (σ_0² + (c·θ)²) / 3 · I     (rotation, θ the estimated rotation angle)
    Σ_t = k² Σ_GN,t + σ_t0² / 2 · (I − t tᵀ)       (translation direction)

with k = ``SIGMA_INFLATION``, σ_0 = ``ROT_SIGMA_FLOOR_DEG`` (no two-view rotation is claimed
better), c = ``ROT_SIGMA_PER_DEG`` (a relative error of the rotation angle, as a 1–2 % error of
the focal length gives) and σ_t0 = ``TRANS_DIR_SIGMA_FLOOR_DEG``. ``rot_sigma_deg`` and
``trans_dir_sigma_deg`` are √trace of these: the predicted RMS of the error angle.

Confidence. The covariance assumes that the inliers are right; it says nothing of a pose in
the wrong basin (a twisted pair, a plane's two-fold ambiguity, matches agreeing on a wrong
geometry). The confidence multiplies five factors in [0, 1], each one question a
photogrammetrist asks of a pair:

- ``precision``: ``1 / (1 + (σ_R / ROT_SIGMA_SCALE_DEG)²)``, the rotation determined?
- ``direction``: ``1 / (1 + (σ_t / TRANS_SIGMA_SCALE_DEG)²)``, the baseline's direction?
- ``support``: do most matches agree? The inlier ratio ramped from ``INLIER_RATIO_LOW`` (0) to
  ``INLIER_RATIO_HIGH`` (1), times ``1 − exp(−n / INLIERS_SCALE)`` for n inliers.
- ``geometry``: is there parallax? The 90th percentile of the inliers' ray angles over
  ``TRI_ANGLE_SCALE_DEG``, capped at 1 and floored at ``TRI_ANGLE_FLOOR``: near points must
  see the baseline (a pure rotation has none); the median is not used, since a forward motion
  through a street (far points, tenths of a degree) gives an excellent rotation.
- ``epipolar``: is the scene more than one plane? 1 up to an H/F inlier ratio of
  ``H_RATIO_LOW``, falling linearly to 0 at ``H_RATIO_HIGH``. On a dominant plane the
  eight-point F is degenerate and E has a two-fold ambiguity: the calibration's largest
  errors among otherwise confident pairs (4–6° on a rendered end wall) all had H/F ≥ 0.7.

Status (:func:`status_from`): ``uncertain`` when the confidence is below ``min_confidence`` or
``rot_sigma_deg`` exceeds ``max_rot_sigma_deg``, else ``ok``; ``failed`` (no pose) is decided
before. The constants and the defaults below were chosen on the calibration sets (README: "How
sure a pose is").
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quadavoid.recon.pose import PoseCovariance

SIGMA_INFLATION = 1.5  # k: the Gauss–Newton σ is ~1.5× optimistic on rendered and real images
ROT_SIGMA_FLOOR_DEG = 0.015  # σ_0
ROT_SIGMA_PER_DEG = 0.02  # c: σ per degree of rotation
TRANS_DIR_SIGMA_FLOOR_DEG = 0.5  # σ_t0
ROT_SIGMA_SCALE_DEG = 0.5
TRANS_SIGMA_SCALE_DEG = 5.0
INLIER_RATIO_LOW = 0.15
INLIER_RATIO_HIGH = 0.5
INLIERS_SCALE = 30.0
TRI_ANGLE_SCALE_DEG = 0.5
TRI_ANGLE_FLOOR = 0.5
H_RATIO_LOW = 0.6
H_RATIO_HIGH = 0.95
DEFAULT_MIN_CONFIDENCE = 0.5  # the calibrated default of ``min_confidence``
DEFAULT_MAX_ROT_SIGMA_DEG = 1.0  # an "ok" pose's rot_sigma_deg is at most this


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
    rotation_angle_deg: float,
    inlier_ratio: float,
    num_inliers: int,
    tri_angle_p90_deg: float,
    h_inlier_ratio: float,
) -> PoseAssessment | None:
    """The calibrated sigmas and the confidence of one pose; None without a covariance.

    ``rotation_angle_deg`` is the estimated rotation's angle (θ of the module doc).
    """
    if covariance is None:
        return None
    deg2 = np.degrees(1.0) ** 2
    k2 = SIGMA_INFLATION**2
    extra = ROT_SIGMA_FLOOR_DEG**2 + (ROT_SIGMA_PER_DEG * rotation_angle_deg) ** 2
    rot_cov = covariance.rot_cov * k2 * deg2 + extra / 3.0 * np.eye(3)
    B = covariance.tangent_basis
    # B Bᵀ = I − t tᵀ: the floor spreads the direction in its tangent plane only
    t_cov = covariance.trans_dir_cov * k2 * deg2 + TRANS_DIR_SIGMA_FLOOR_DEG**2 / 2.0 * (B @ B.T)
    rot_sigma = float(np.sqrt(max(np.trace(rot_cov), 0.0)))
    t_sigma = float(np.sqrt(max(np.trace(t_cov), 0.0)))
    factors = {
        "precision": 1.0 / (1.0 + (rot_sigma / ROT_SIGMA_SCALE_DEG) ** 2),
        "direction": 1.0 / (1.0 + (t_sigma / TRANS_SIGMA_SCALE_DEG) ** 2),
        "support": _ramp(inlier_ratio, INLIER_RATIO_LOW, INLIER_RATIO_HIGH)
        * (1.0 - float(np.exp(-num_inliers / INLIERS_SCALE))),
        "geometry": max(TRI_ANGLE_FLOOR, min(1.0, tri_angle_p90_deg / TRI_ANGLE_SCALE_DEG)),
        "epipolar": 1.0 - _ramp(h_inlier_ratio, H_RATIO_LOW, H_RATIO_HIGH),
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
        return "uncertain", "no covariance: fewer than 6 inliers left, or a rank-deficient Jacobian"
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
