"""Two-view reconstruction: matches -> E (8-point + RANSAC) -> R, t -> Eq. 4 points.

``method="paper"`` is the paper's section 2 exactly: Hartley's normalized eight-point inside
RANSAC, the SVD decomposition of E with the cheirality test, and Eq. 4 linear least squares.
``method="refined"`` adds LO-RANSAC, a robust nonlinear refinement of (R, t) over the Sampson
error of the inliers, and a second inlier classification with the refined pose.

A pair that cannot be reconstructed is returned with ``status="failed"`` and a ``reason`` (too
few matches, no parallax, near pure rotation, points behind a camera) — an expected outcome on
real sequences, so not an exception; malformed input raises :class:`ReconstructionError`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quadavoid import checks
from quadavoid.errors import OptionsError
from quadavoid.progress import Laps
from quadavoid.recon.confidence import (
    DEFAULT_MAX_ROT_SIGMA_DEG,
    DEFAULT_MIN_CONFIDENCE,
    Competitor,
    PoseAssessment,
    assess_pose,
    calibrated_sigmas_deg,
    status_from,
)
from quadavoid.recon.epipolar import (
    EightPointEstimator,
    HomographyEstimator,
    essential_from_fundamental,
    essential_from_pose,
    sampson_error_sq,
)
from quadavoid.recon.errors import ReconstructionError
from quadavoid.recon.features import Features, MatchOptions, match_features
from quadavoid.recon.pose import (
    PoseCovariance,
    homography_poses,
    pose_from_essential,
    projection_from_KRt,
    refine_relative_pose,
    relative_pose_covariance,
    rotation_angle_deg,
    triangulate_linear,
    triangulation_angles,
)
from quadavoid.recon.ransac import RansacOptions, ransac

METHODS = ("paper", "refined")
_VOTE_POINTS = 200  # inliers that choose among E's four (R, t) by cheirality
ESTIMATORS = ("essential", "fundamental")
REFINE_LOSSES = ("linear", "soft_l1", "huber", "cauchy", "arctan")  # scipy least_squares


@dataclass(frozen=True)
class TwoViewOptions:
    """Options of :func:`estimate_two_view`; thresholds in pixels, angles in degrees."""

    method: str = "refined"  # "paper" (8-point + RANSAC + SVD + Eq. 4) or "refined" (+ LO, NLS)
    # "fundamental": 8-point on undistorted pixels, then E = KᵀFK projected to (1, 1, 0);
    # "essential": 8-point directly on normalized coordinates K⁻¹x, each minimal solution
    # projected to (1, 1, 0). Measured (benchmarks/bench_recon.py): equal on KITTI, but on
    # templeRing's narrow field of view projecting every 8-point sample onto the essential
    # manifold spoils the hypotheses and several pairs converge to a wrong pose, so F it is.
    estimator: str = "fundamental"
    max_error_px: float = 1.0  # RANSAC inlier threshold on the Sampson distance, px
    confidence: float = 0.999  # RANSAC confidence of drawing one all-inlier sample
    max_num_trials: int = 10_000  # RANSAC hypothesis cap
    min_num_matches: int = 16  # fewer matches than this: failed, "too few matches"
    min_num_inliers: int = 15  # fewer epipolar inliers than this: failed
    min_parallax_px: float = 0.5  # median match displacement below this: failed, "no parallax"
    # Pure rotation: H inliers / E inliers above this and median ray angle below the next.
    # COLMAP flags H/E > 0.8; KITTI's slow first frames (0.1 m between frames) reach 0.85 with
    # a 0.11° median ray angle and still give a good pose, a synthetic pure rotation gives
    # 0.94 and 0.05°: the pair of tests keeps the former and rejects the latter.
    max_H_inlier_ratio: float = 0.9
    min_rotation_tri_angle_deg: float = 0.1
    # False skips the pure-rotation test (and its homography RANSAC): for a caller that knows
    # the cameras are apart, e.g. a vehicle pairing frames its odometry puts ≥ 0.6 m apart.
    check_rotation: bool = True
    min_front_ratio: float = 0.5  # fewer inliers in front of both cameras: failed, "behind"
    max_reproj_error_px: float = 4.0  # triangulated points reprojecting worse are dropped
    # Points seen under a smaller ray angle are dropped: at 0.25° and 0.5 px noise (f ≈ 700 px)
    # depth is already uncertain by ~20 %, and below it a point says nothing about distance.
    min_tri_angle_deg: float = 0.25
    refine_loss: str = "cauchy"  # scipy least_squares loss of the (R, t) refinement
    refine_inlier_multiplier: float = 3.0  # refine on points within this × max_error_px
    # Refine on at most this many of those points, an evenly spaced subset (0: all). Five
    # parameters need far fewer than the hundreds of matches a frame gives; the cost of the
    # numerical Jacobian grows with the points.
    refine_max_points: int = 0
    seed: int = 0  # RANSAC random seed
    # A pose is "uncertain" (estimated, but not to be trusted) when its confidence
    # (recon.confidence) is below this or its calibrated rotation σ above the next; the
    # defaults are the calibrated ones (README: "How sure a pose is").
    min_confidence: float = DEFAULT_MIN_CONFIDENCE
    max_rot_sigma_deg: float = DEFAULT_MAX_ROT_SIGMA_DEG

    def __post_init__(self) -> None:
        checks.one_of(self, "method", METHODS)
        checks.one_of(self, "estimator", ESTIMATORS)
        for name in (
            "max_error_px",
            "max_reproj_error_px",
            "refine_inlier_multiplier",
        ):
            checks.positive(self, name)
        for name in (
            "min_parallax_px",
            "max_H_inlier_ratio",
            "min_rotation_tri_angle_deg",
            "min_tri_angle_deg",
        ):
            checks.non_negative(self, name)
        checks.in_range(self, "confidence", 0.0, 1.0, low_open=True, high_open=True)
        checks.integer(self, "max_num_trials", minimum=1)
        # the eight-point algorithm needs eight correspondences
        checks.integer(self, "min_num_matches", minimum=8)
        checks.integer(self, "min_num_inliers", minimum=8)
        checks.probability(self, "min_front_ratio")
        checks.one_of(self, "refine_loss", REFINE_LOSSES)
        checks.boolean(self, "check_rotation")
        checks.integer(self, "refine_max_points", minimum=0)
        if 0 < self.refine_max_points < 8:
            raise OptionsError(
                "refine_max_points", f"must be 0 or ≥ 8, got {self.refine_max_points}"
            )
        checks.integer(self, "seed", minimum=0)
        checks.probability(self, "min_confidence")
        checks.positive(self, "max_rot_sigma_deg")


@dataclass
class TwoViewResult:
    """Outcome of one pair. Arrays index the N input matches unless stated."""

    # "ok"; "uncertain" (a pose, but its confidence is too low to use it); "failed" (none)
    status: str
    reason: str  # why it failed or is uncertain ("" when ok)
    num_matches: int
    num_inliers: int = 0
    inlier_mask: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  # (N,)
    R_cam2_from_cam1: np.ndarray | None = None  # (3, 3), det = +1
    t_cam2_from_cam1: np.ndarray | None = None  # (3,), unit length (scale unknown)
    E: np.ndarray | None = None  # (3, 3) essential matrix, x2ᵀ E x1 = 0 on normalized coords
    points_in_cam1: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (P, 3)
    point_match_index: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # (P,)
    reproj_rms_px: float | None = None
    median_tri_angle_deg: float | None = None
    h_inlier_ratio: float | None = None
    num_trials: int = 0
    # Uncertainty (recon.confidence): the Gauss–Newton covariance of the pose at the solution,
    # the spread of the inliers' ray angles, and the confidence that combines them.
    covariance: PoseCovariance | None = None
    inlier_ratio: float | None = None  # epipolar inliers / matches
    tri_angle_deg: dict[str, float] | None = None  # p10, p50, p90 of the inliers' ray angles
    assessment: PoseAssessment | None = None  # sigmas (calibrated), confidence, status rule
    # The best distinct pose the homography's decomposition leads to (:func:`plane_competitor`):
    # the evidence against it drives the confidence's "ambiguity" factor; None without one.
    competitor: Competitor | None = None
    time_s: dict[str, float] = field(default_factory=dict)  # per-stage wall times
    cpu_s: dict[str, float] = field(default_factory=dict)  # per-stage process CPU times

    @property
    def ok(self) -> bool:
        """A pose that may be used (status "ok")."""
        return self.status == "ok"

    @property
    def has_pose(self) -> bool:
        """A pose was estimated (status "ok" or "uncertain")."""
        return self.status != "failed"

    def summary(self) -> dict[str, Any]:
        """JSON-ready scalars and the pose (lists of floats)."""
        return {
            "status": self.status,
            "reason": self.reason,
            "num_matches": self.num_matches,
            "num_inliers": self.num_inliers,
            "R_cam2_from_cam1": None
            if self.R_cam2_from_cam1 is None
            else self.R_cam2_from_cam1.tolist(),
            "t_cam2_from_cam1": None
            if self.t_cam2_from_cam1 is None
            else self.t_cam2_from_cam1.tolist(),
            "num_points": len(self.points_in_cam1),
            "reproj_rms_px": self.reproj_rms_px,
            "median_tri_angle_deg": self.median_tri_angle_deg,
            "h_inlier_ratio": self.h_inlier_ratio,
            "num_trials": self.num_trials,
            "inlier_ratio": self.inlier_ratio,
            "tri_angle_deg": self.tri_angle_deg,
            "competitor": None if self.competitor is None else self.competitor.to_dict(),
            **_assessment_fields(self.assessment),
            "time_s": dict(self.time_s),
        }


_NO_ASSESSMENT = dict.fromkeys(
    (
        "rot_sigma_deg",
        "trans_dir_sigma_deg",
        "rot_cov_deg2",
        "trans_dir_cov_deg2",
        "residual_sigma_px",
        "confidence",
        "confidence_factors",
    )
)


def _assessment_fields(assessment: PoseAssessment | None) -> dict[str, Any]:
    return _NO_ASSESSMENT if assessment is None else assessment.to_dict()


def _check_pixels(p: np.ndarray, name: str) -> np.ndarray:
    p = np.asarray(p, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ReconstructionError(f"{name} must be (N, 2) pixel coordinates, got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ReconstructionError(f"{name} contains NaN or infinite coordinates")
    return p


def estimate_two_view(
    pixels1: np.ndarray,
    pixels2: np.ndarray,
    camera: Any,
    options: TwoViewOptions | None = None,
    camera2: Any | None = None,
) -> TwoViewResult:
    """Relative pose and 3-D points from N matched, distorted pixel coordinates (N, 2) each.

    ``camera`` (a :class:`quadavoid.calib.Camera`) is used for both images unless ``camera2``
    is given. Points are triangulated in camera 1's frame with |t| = 1 (scale them by the
    baseline in metres for a metric reconstruction).
    """
    opt = options or TwoViewOptions()
    cam2 = camera2 if camera2 is not None else camera
    p1 = _check_pixels(pixels1, "pixels1")
    p2 = _check_pixels(pixels2, "pixels2")
    if len(p1) != len(p2):
        raise ReconstructionError(f"{len(p1)} points in image 1 but {len(p2)} in image 2")
    n = len(p1)
    lap = Laps()  # lap("stage") adds the wall time since the previous lap
    times = lap.times

    def failed(reason: str, **kw: Any) -> TwoViewResult:
        return TwoViewResult("failed", reason, n, time_s=times, cpu_s=lap.cpu, **kw)

    if n < opt.min_num_matches:
        return failed(f"too few matches: {n} < {opt.min_num_matches}")

    # Geometry runs on undistorted coordinates: normalized K⁻¹x for E, ideal pixels for Eq. 4.
    K1, K2 = camera.K, cam2.K
    n1 = camera.normalized_from_pixels(p1)
    n2 = cam2.normalized_from_pixels(p2)
    u1 = n1 @ K1[:2, :2].T + K1[:2, 2]
    u2 = n2 @ K2[:2, :2].T + K2[:2, 2]
    focal = float(np.mean([K1[0, 0], K1[1, 1], K2[0, 0], K2[1, 1]]))
    lap("undistort")

    parallax = float(np.median(np.linalg.norm(u2 - u1, axis=1)))
    if parallax < opt.min_parallax_px:
        return failed(
            f"no parallax: median match displacement {parallax:.2f} px < "
            f"{opt.min_parallax_px} px (identical or static frames)"
        )

    rng = np.random.default_rng(opt.seed)
    refined = opt.method == "refined"
    ro = RansacOptions(
        max_error=opt.max_error_px / focal if opt.estimator == "essential" else opt.max_error_px,
        confidence=opt.confidence,
        max_num_trials=opt.max_num_trials,
        local_optimization=refined,
    )
    if opt.estimator == "essential":
        data_n = np.hstack([n1, n2])  # (N, 4) normalized
        report = ransac(EightPointEstimator(essential=True), data_n, ro, rng)
        E = report.model
    else:
        data_u = np.hstack([u1, u2])  # (N, 4) undistorted pixels
        report = ransac(EightPointEstimator(), data_u, ro, rng)
        E = None if report.model is None else essential_from_fundamental(report.model, K1, K2)
    lap("ransac")
    if not report.success or report.support < opt.min_num_inliers:
        return failed(
            f"too few epipolar inliers: {report.support} of {n} (need {opt.min_num_inliers})",
            num_inliers=report.support,
            num_trials=report.num_trials,
        )
    inl = report.inlier_mask
    if not refined:
        # Where H&Z Algorithm 11.4 step (iv) re-estimates F nonlinearly from all inliers, the
        # paper's method stays linear: one eight-point fit on all inliers, which then
        # reclassifies the matches (a single pass of step (v), guided matching).
        refit = fundamental_eight_point_inliers(n1, n2, u1, u2, inl, opt.estimator, K1, K2)
        if refit is not None:
            refit_inl = (
                sampson_error_sq(refit, np.hstack([n1, n2])) <= (opt.max_error_px / focal) ** 2
            )
            if np.count_nonzero(refit_inl) >= opt.min_num_inliers:
                E, inl = refit, refit_inl

    # Near pure rotation: a homography explains (almost) the same matches (COLMAP's test).
    # LO on the homography too: a minimal four-point H under noise explains visibly fewer
    # matches than the refit one, which would hide a pure rotation.
    # 300 trials suffice: only an H explaining ≥ 90 % of ≥ 50 % inliers matters, and at that
    # ratio 99.9 % confidence needs ~50 four-point samples (H&Z Eq. 4.18).
    h_ratio = 0.0
    H = None
    if opt.check_rotation:
        h_opt = RansacOptions(
            max_error=opt.max_error_px, confidence=opt.confidence, max_num_trials=300
        )
        h_report = ransac(HomographyEstimator(), np.hstack([u1, u2]), h_opt, rng)
        h_ratio = h_report.support / max(int(np.count_nonzero(inl)), 1)
        H = h_report.model if h_report.success else None
        lap("homography")

    # The cheirality vote between E's four decompositions needs a clear majority, not every
    # inlier: an evenly spaced subset of at most _VOTE_POINTS casts it.
    vote = _evenly_spaced(np.flatnonzero(inl), _VOTE_POINTS)
    choice = pose_from_essential(E, K1, u1[vote], u2[vote])
    R, t = choice.R, choice.t
    lap("pose")

    thr_n_sq = (opt.max_error_px / focal) ** 2
    if refined:
        loose = (
            sampson_error_sq(E, np.hstack([n1, n2])) <= thr_n_sq * opt.refine_inlier_multiplier**2
        )
        sub = np.flatnonzero(loose)
        if opt.refine_max_points:
            sub = _evenly_spaced(sub, opt.refine_max_points)
        R, t, _ = refine_relative_pose(
            R, t, n1[sub], n2[sub], focal, loss_scale_px=opt.max_error_px, loss=opt.refine_loss
        )
        E = essential_from_pose(R, t)
        inl = sampson_error_sq(E, np.hstack([n1, n2])) <= thr_n_sq
        # The Sampson error cannot tell t from −t or R from its twisted pair (all four share
        # E up to sign), so the optimizer may wander into another candidate: pick it again by
        # cheirality on the new inliers (H&Z §9.6.3).
        if np.count_nonzero(inl) >= opt.min_num_inliers:
            choice = pose_from_essential(E, K1, u1[inl], u2[inl])
            R, t = choice.R, choice.t
        lap("refine")
    cov = relative_pose_covariance(R, t, n1[inl], n2[inl], focal)
    lap("covariance")
    # The other branch of a plane (or of the far points) the homography describes: refined,
    # it is either the estimate again or a distinct pose whose fit, better or worse, weighs
    # in the reported covariance (recon.confidence.Competitor). It never replaces the
    # estimate: on templeRing's repeated columns a branch 23° off fits three times the matches.
    # Only a refined estimate is compared (a refined branch would beat an unrefined "paper"
    # pose in its own basin).
    competitor = None
    if refined and H is not None and cov is not None:
        competitor = plane_competitor(H, K1, K2, R, t, n1, n2, focal, opt, cov)
        lap("competitor")
    num_inliers = int(np.count_nonzero(inl))

    # Eq. 1 and Eq. 3–4 on the inliers, then keep points in front, well reprojected and with
    # enough parallax.
    M1 = projection_from_KRt(K1, np.eye(3), np.zeros(3))
    M2 = projection_from_KRt(K2, R, t)
    idx = np.flatnonzero(inl)
    X = triangulate_linear(M1, M2, u1[idx], u2[idx])  # (P, 3) in camera 1
    z1 = X[:, 2]
    X2 = X @ R.T + t
    z2 = X2[:, 2]
    front = (z1 > 0) & (z2 > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        e1 = np.linalg.norm(X[:, :2] / z1[:, None] @ K1[:2, :2].T + K1[:2, 2] - u1[idx], axis=1)
        e2 = np.linalg.norm(X2[:, :2] / z2[:, None] @ K2[:2, :2].T + K2[:2, 2] - u2[idx], axis=1)
    angles = np.degrees(triangulation_angles(R, t, X))
    lap("triangulate")
    front_ratio = float(np.mean(front)) if len(front) else 0.0
    med_angle = float(np.median(angles[front])) if np.any(front) else 0.0
    common = {
        "num_inliers": num_inliers,
        "inlier_mask": inl,
        "h_inlier_ratio": float(h_ratio),
        "median_tri_angle_deg": med_angle,
        "num_trials": report.num_trials,
    }
    if front_ratio < opt.min_front_ratio:
        return failed(
            f"most points behind a camera: {front_ratio:.0%} of inliers in front "
            f"(need {opt.min_front_ratio:.0%})",
            **common,
        )
    if h_ratio > opt.max_H_inlier_ratio and med_angle < opt.min_rotation_tri_angle_deg:
        return failed(
            f"near pure rotation: a homography explains {h_ratio:.0%} of the epipolar inliers and "
            f"the median ray angle is {med_angle:.2f}° (< {opt.min_rotation_tri_angle_deg}°); "
            "translation is not observable",
            **common,
        )
    keep = (
        front
        & (e1 <= opt.max_reproj_error_px)
        & (e2 <= opt.max_reproj_error_px)
        & (angles >= opt.min_tri_angle_deg)
    )
    rms = float(np.sqrt(np.mean(np.r_[e1[keep], e2[keep]] ** 2))) if np.any(keep) else None
    inlier_ratio = num_inliers / n
    tri = angles[front]
    tri_q = {f"p{q}": float(np.percentile(tri, q)) for q in (10, 50, 90)}
    angle_deg = rotation_angle_deg(R, np.eye(3))
    assessment = assess_pose(
        cov, angle_deg, inlier_ratio, num_inliers, tri_q["p90"], focal, competitor
    )
    status, reason = status_from(assessment, opt.min_confidence, opt.max_rot_sigma_deg)
    return TwoViewResult(
        status,
        reason,
        n,
        covariance=cov,
        inlier_ratio=inlier_ratio,
        tri_angle_deg=tri_q,
        assessment=assessment,
        R_cam2_from_cam1=R,
        t_cam2_from_cam1=t,
        E=E,
        points_in_cam1=X[keep],
        point_match_index=idx[keep],
        reproj_rms_px=rms,
        competitor=competitor,
        time_s=times,
        cpu_s=lap.cpu,
        **common,
    )


def _evenly_spaced(idx: np.ndarray, k: int) -> np.ndarray:
    """At most ``k`` of the indices ``idx`` (M,), evenly spaced through them."""
    if len(idx) <= k:
        return idx
    return idx[np.linspace(0, len(idx) - 1, k).astype(np.int64)]


COMPETITOR_MAX_POINTS = 200  # points the competitor's refinement runs on (evenly spaced)
DISTINCT_SIGMAS = 3.0  # a competitor within this many calibrated σ is the estimate itself


def plane_competitor(
    H: np.ndarray,
    K1: np.ndarray,
    K2: np.ndarray,
    R: np.ndarray,
    t: np.ndarray,
    n1: np.ndarray,
    n2: np.ndarray,
    focal: float,
    opt: TwoViewOptions,
    cov: PoseCovariance,
) -> Competitor | None:
    """The best pose distinct from (R, t) that a branch of H's decomposition refines to.

    A scene that is (mostly) one plane, or whose matches are mostly far points, is explained by
    a homography; its Euclidean decomposition has two branches (:func:`homography_poses`). Each
    branch is refined over the Sampson error like the estimate (on the matches near either
    model); one that converges within ``DISTINCT_SIGMAS`` calibrated σ of (R, t) is the
    estimate itself. Of the others, the one with the lowest truncated Sampson cost over all
    matches is returned: the evidence against it says whether the matches decide between the
    two. Forward motion through a street gives a homography of the road or of the far points
    that explains 70–85 % of the matches, yet its other branch loses hundreds of px² of cost
    on the rest: no ambiguity, where an H/F inlier ratio alone would call one.
    """
    data = np.hstack([n1, n2])
    thr_sq = (opt.max_error_px / focal) ** 2
    loose_sq = thr_sq * opt.refine_inlier_multiplier**2

    def costs(Rx: np.ndarray, tx: np.ndarray) -> np.ndarray:
        e = sampson_error_sq(essential_from_pose(Rx, tx), data)
        return np.minimum(e, thr_sq) * focal**2

    c_ours = costs(R, t)
    near_ours = sampson_error_sq(essential_from_pose(R, t), data) <= loose_sq
    rot_sigma, t_sigma = calibrated_sigmas_deg(cov, rotation_angle_deg(R, np.eye(3)))
    best: Competitor | None = None
    for Rk, tk in homography_poses(H, K1, K2):
        near = near_ours | (sampson_error_sq(essential_from_pose(Rk, tk), data) <= loose_sq)
        sub = np.flatnonzero(near)
        if len(sub) < 8:
            continue
        sub = _evenly_spaced(sub, COMPETITOR_MAX_POINTS)
        Rc, tc, _ = refine_relative_pose(
            Rk, tk, n1[sub], n2[sub], focal, loss_scale_px=opt.max_error_px, loss=opt.refine_loss
        )
        # ±t give the same E: keep the sign nearer the estimate (cheirality decides later)
        tc = tc if float(tc @ t) >= 0 else -tc
        cand = Competitor.between(R, t, Rc, tc, costs(Rc, tc) - c_ours)
        if (
            cand.rot_diff_deg <= DISTINCT_SIGMAS * rot_sigma
            and cand.trans_dir_diff_deg <= DISTINCT_SIGMAS * t_sigma
        ):
            continue  # converged to the estimate
        if best is None or cand.cost_excess_px2 < best.cost_excess_px2:
            best = cand
    return best


def fundamental_eight_point_inliers(
    n1: np.ndarray,
    n2: np.ndarray,
    u1: np.ndarray,
    u2: np.ndarray,
    inl: np.ndarray,
    estimator: str,
    K1: np.ndarray,
    K2: np.ndarray,
) -> np.ndarray | None:
    """Linear eight-point E on all inliers (the non-minimal refit); None if degenerate."""
    if np.count_nonzero(inl) < 8:
        return None
    if estimator == "essential":
        E = EightPointEstimator(essential=True).fit_batch(np.hstack([n1, n2])[inl][None])
        return E[0] if len(E) else None
    F = EightPointEstimator().fit_batch(np.hstack([u1, u2])[inl][None])
    return essential_from_fundamental(F[0], K1, K2) if len(F) else None


def reconstruct_pair(
    features1: Features,
    features2: Features,
    camera: Any,
    options: TwoViewOptions | None = None,
    match_options: MatchOptions | None = None,
) -> tuple[np.ndarray, TwoViewResult]:
    """Match two images' features and reconstruct; returns (matches (M, 2), result)."""
    tic = time.perf_counter()
    matches = match_features(features1, features2, match_options)
    t_match = time.perf_counter() - tic
    result = estimate_two_view(
        features1.keypoints[matches[:, 0]], features2.keypoints[matches[:, 1]], camera, options
    )
    result.time_s = {"match": t_match, **result.time_s}
    return matches, result
