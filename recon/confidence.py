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

Competitor. A pose can sit in the wrong basin (a plane's two-fold ambiguity, matches agreeing
on a wrong geometry), where its first-order covariance says nothing. Each branch of the
decomposition of the pair's best homography is refined like the estimate
(:func:`quadavoid.recon.twoview.plane_competitor`); a branch that converges elsewhere is a
:class:`Competitor`, with the paired z-statistic of its per-match cost excess as evidence and
weight w = Φ(−z), the probability that it is the better pose after all. The reported
covariances are the second moments about the estimate of "the estimate, or the competitor
with probability w"::

    Σ_R ← Σ_R + w · δ δᵀ,    Σ_t ← Σ_t + w · β βᵀ      (δ, β: the competitor's offsets, °)

A competitor rejected by the matches (KITTI: the road plane's other branch, 0.3–8° away, fits
the off-road matches 9–50 standard errors worse) changes nothing; one that fits as well or
better (a rendered end wall, templeRing's repeated columns) widens σ by its distance, and the
pose comes out ``uncertain`` through ``precision`` and ``max_rot_sigma_deg``. The estimate is
never replaced by a better-fitting competitor: on templeRing such a branch was 23° wrong.

Confidence: the product of four factors in [0, 1], each one question a photogrammetrist asks
of a pair:

- ``precision``: ``1 / (1 + (σ_R / ROT_SIGMA_SCALE_DEG)²)``, the rotation determined?
- ``direction``: ``1 / (1 + (σ_t / TRANS_SIGMA_SCALE_DEG)²)``, the baseline's direction?
- ``support``: do most matches agree? The inlier ratio ramped from ``INLIER_RATIO_LOW`` (0) to
  ``INLIER_RATIO_HIGH`` (1), times ``1 − exp(−n / INLIERS_SCALE)`` for n inliers.
- ``geometry``: is there parallax? The 90th percentile of the inliers' ray angles as image
  motion (f·tan, px) over ``PARALLAX_SNR`` residual σ, capped at 1 and floored at
  ``TRI_ANGLE_FLOOR``. Judged against the noise, not as an angle: a forward motion sees its
  near points under small ray angles (the parallax of a point grows with its distance from
  the epipole, which is inside the image), yet KITTI's 0.25° at f = 718 px is 3 px, twenty
  times its 0.14 px residuals.

(The H/F inlier ratio is no factor: forward motion through a street gives 0.7–0.85 because
the road and the far points fit one homography within a pixel, with poses 0.02° right.)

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
PARALLAX_SNR = 10.0  # the geometry factor is 1 from this parallax (p90, px) / σ_px on
MIN_RESIDUAL_SIGMA_PX = 0.1  # σ_px below this is taken as this (no feature is that good)
TRI_ANGLE_FLOOR = 0.5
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


def calibrated_covariances(
    covariance: PoseCovariance, rotation_angle_deg: float
) -> tuple[np.ndarray, np.ndarray]:
    """(Σ_R, Σ_t) in °², camera 2's axes: the calibrated covariances of the module doc."""
    deg2 = np.degrees(1.0) ** 2
    k2 = SIGMA_INFLATION**2
    extra = ROT_SIGMA_FLOOR_DEG**2 + (ROT_SIGMA_PER_DEG * rotation_angle_deg) ** 2
    rot_cov = covariance.rot_cov * k2 * deg2 + extra / 3.0 * np.eye(3)
    B = covariance.tangent_basis
    # B Bᵀ = I − t tᵀ: the floor spreads the direction in its tangent plane only
    t_cov = covariance.trans_dir_cov * k2 * deg2 + TRANS_DIR_SIGMA_FLOOR_DEG**2 / 2.0 * (B @ B.T)
    return rot_cov, t_cov


def calibrated_sigmas_deg(
    covariance: PoseCovariance, rotation_angle_deg: float
) -> tuple[float, float]:
    """(rot_sigma_deg, trans_dir_sigma_deg): √trace of :func:`calibrated_covariances`."""
    rot_cov, t_cov = calibrated_covariances(covariance, rotation_angle_deg)
    return (
        float(np.sqrt(max(np.trace(rot_cov), 0.0))),
        float(np.sqrt(max(np.trace(t_cov), 0.0))),
    )


def _rotvec_deg(R: np.ndarray) -> np.ndarray:
    """log(R) as a rotation vector, degrees."""
    from scipy.spatial.transform import Rotation

    return np.degrees(Rotation.from_matrix(R).as_rotvec())


@dataclass(frozen=True)
class Competitor:
    """A pose other than the estimate that also explains the matches (a plane's other branch).

    ``rot_delta_deg`` is δ with ``R_competitor = Exp(δ) · R``, and ``trans_delta_deg`` the
    small rotation taking the estimate's direction to the competitor's, both on camera 2's
    axes, in degrees. ``cost_excess_px2`` is ΔC = Σ dᵢ, how much larger the competitor's
    truncated Sampson cost Σ min(eᵢ², τ²) over all matches is (px², τ the inlier threshold);
    ``evidence`` is the paired z-statistic of the per-match differences dᵢ,
    Σ dᵢ / √(Σ (dᵢ − d̄)²): how many standard errors worse the competitor fits (negative: it
    fits better), a figure that needs no noise model. ``weight`` = Φ(−z), the one-sided
    probability that the competitor is the better pose after all.
    """

    R_cam2_from_cam1: np.ndarray
    t_cam2_from_cam1: np.ndarray
    rot_delta_deg: np.ndarray  # (3,)
    trans_delta_deg: np.ndarray  # (3,)
    cost_excess_px2: float
    evidence: float
    per_match_excess: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))

    @classmethod
    def between(
        cls, R: np.ndarray, t: np.ndarray, Rc: np.ndarray, tc: np.ndarray, d: np.ndarray
    ) -> Competitor:
        """The competitor (Rc, tc) of the estimate (R, t), d its per-match cost excess."""
        excess = float(np.sum(d))
        spread = float(np.sqrt(np.sum((d - np.mean(d)) ** 2))) if len(d) else 0.0
        z = excess / spread if spread > 0 else 0.0
        axis = np.cross(t, tc)
        na = np.linalg.norm(axis)
        ang = float(np.degrees(np.arctan2(na, float(t @ tc))))
        t_delta = axis / na * ang if na > 0 else np.zeros(3)
        return cls(Rc, tc, _rotvec_deg(Rc @ R.T), t_delta, excess, z, np.asarray(d))

    @property
    def rot_diff_deg(self) -> float:
        return float(np.linalg.norm(self.rot_delta_deg))

    @property
    def trans_dir_diff_deg(self) -> float:
        return float(np.linalg.norm(self.trans_delta_deg))

    @property
    def weight(self) -> float:
        from math import erfc, sqrt

        return 0.5 * erfc(self.evidence / sqrt(2.0))

    def to_dict(self) -> dict[str, Any]:
        return {
            "rot_diff_deg": self.rot_diff_deg,
            "trans_dir_diff_deg": self.trans_dir_diff_deg,
            "cost_excess_px2": self.cost_excess_px2,
            "evidence": self.evidence,
            "weight": self.weight,
        }


def parallax_factor(tri_angle_p90_deg: float, focal_px: float, residual_sigma_px: float) -> float:
    """Is there parallax? The 90th-percentile ray angle as image motion, px, over the noise."""
    parallax_px = focal_px * float(np.tan(np.radians(tri_angle_p90_deg)))
    snr = parallax_px / max(residual_sigma_px, MIN_RESIDUAL_SIGMA_PX)
    return max(TRI_ANGLE_FLOOR, min(1.0, snr / PARALLAX_SNR))


def assess_pose(
    covariance: PoseCovariance | None,
    rotation_angle_deg: float,
    inlier_ratio: float,
    num_inliers: int,
    tri_angle_p90_deg: float,
    focal_px: float,
    competitor: Competitor | None = None,
) -> PoseAssessment | None:
    """The calibrated sigmas and the confidence of one pose; None without a covariance.

    ``rotation_angle_deg`` is the estimated rotation's angle (θ of the module doc);
    ``focal_px`` the focal length (turns ray angles into pixels); ``competitor`` the best
    distinct competing pose, if any: its weight w adds w·ΔΔᵀ to both covariances (the
    second moment about the estimate of a pose that is the competitor with probability w).
    """
    if covariance is None:
        return None
    rot_cov, t_cov = calibrated_covariances(covariance, rotation_angle_deg)
    if competitor is not None:
        w = competitor.weight
        rot_cov = rot_cov + w * np.outer(competitor.rot_delta_deg, competitor.rot_delta_deg)
        t_cov = t_cov + w * np.outer(competitor.trans_delta_deg, competitor.trans_delta_deg)
    rot_sigma = float(np.sqrt(max(np.trace(rot_cov), 0.0)))
    t_sigma = float(np.sqrt(max(np.trace(t_cov), 0.0)))
    factors = {
        "precision": 1.0 / (1.0 + (rot_sigma / ROT_SIGMA_SCALE_DEG) ** 2),
        "direction": 1.0 / (1.0 + (t_sigma / TRANS_SIGMA_SCALE_DEG) ** 2),
        "support": _ramp(inlier_ratio, INLIER_RATIO_LOW, INLIER_RATIO_HIGH)
        * (1.0 - float(np.exp(-num_inliers / INLIERS_SCALE))),
        "geometry": parallax_factor(tri_angle_p90_deg, focal_px, covariance.residual_sigma_px),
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
