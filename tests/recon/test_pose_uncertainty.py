"""The two-view pose covariance against independent references: the Monte-Carlo spread of the
estimate over noise draws (synthetic), and the true errors of real pairs (ground truth)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from quadavoid.recon.confidence import Competitor, PoseAssessment, assess_pose, status_from
from quadavoid.recon.pose import (
    refine_relative_pose,
    relative_pose_covariance,
    rotation_from_vector,
)

F_PX = 500.0


def _scene(rng, n=120):
    X = np.column_stack([rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), rng.uniform(4, 12, n)])
    R = rotation_from_vector(np.radians([2.0, -5.0, 1.0]))
    t = np.array([0.8, 0.1, 0.2])
    t /= np.linalg.norm(t)
    x1 = X[:, :2] / X[:, 2:]
    X2 = X @ R.T + t
    return R, t, x1, X2[:, :2] / X2[:, 2:]


def _draws(noise_px, count, seed=0):
    rng = np.random.default_rng(seed)
    R, t, x1, x2 = _scene(rng)
    sig = noise_px / F_PX
    deltas, betas, covs = [], [], []
    for _ in range(count):
        n1 = x1 + rng.normal(0, sig, x1.shape)
        n2 = x2 + rng.normal(0, sig, x2.shape)
        Rr, tr, _ = refine_relative_pose(R, t, n1, n2, F_PX, loss="linear")
        cov = relative_pose_covariance(Rr, tr, n1, n2, F_PX)
        deltas.append(Rotation.from_matrix(R @ Rr.T).as_rotvec())  # R_true = Exp(δ) R_est
        b = cov.tangent_basis.T @ t
        betas.append(b / np.linalg.norm(b) * np.arccos(np.clip(tr @ t, -1, 1)))
        covs.append(cov)
    return np.array(deltas), np.array(betas), covs


@pytest.mark.slow
def test_covariance_matches_the_monte_carlo_spread():
    # 150 noise draws of 1 px on 120 correspondences, refined each time: the spread of the
    # estimates is the reference the first-order covariance must predict.
    D, B, covs = _draws(1.0, 150)
    emp_sd = np.sqrt(np.diag(np.cov(D.T)))
    pred_sd = np.sqrt(np.diag(np.mean([c.rot_cov for c in covs], axis=0)))
    # each axis, including the weakly observed one (rotation about y couples with t_x)
    np.testing.assert_allclose(pred_sd, emp_sd, rtol=0.2)
    emp_rms = np.sqrt(np.mean((D**2).sum(axis=1)))
    pred_rms = np.mean([c.rot_sigma_rad for c in covs])
    assert pred_rms == pytest.approx(emp_rms, rel=0.15)
    t_rms = np.sqrt(np.mean((B**2).sum(axis=1)))
    assert np.mean([c.trans_dir_sigma_rad for c in covs]) == pytest.approx(t_rms, rel=0.15)
    # the residual σ estimates the injected noise (Sampson distance: one 4-D direction)
    assert np.mean([c.residual_sigma_px for c in covs]) == pytest.approx(1.0, rel=0.05)
    # Mahalanobis distances follow χ²₃: mean 3, 68 % below 3.53
    m2 = np.array([d @ np.linalg.solve(c.rot_cov, d) for d, c in zip(D, covs, strict=True)])
    assert np.mean(m2) == pytest.approx(3.0, rel=0.2)
    assert 0.58 <= np.mean(m2 <= 3.5267) <= 0.78


def test_covariance_scales_with_the_noise():
    # σ ∝ pixel noise (first order): 4× the noise, 4× the predicted spread on the same points.
    _, _, c1 = _draws(0.25, 3, seed=1)
    _, _, c4 = _draws(1.0, 3, seed=1)
    ratio = np.mean([c.rot_sigma_rad for c in c4]) / np.mean([c.rot_sigma_rad for c in c1])
    assert ratio == pytest.approx(4.0, rel=0.1)


def test_noise_free_pose_has_no_spread_and_a_degenerate_one_none():
    rng = np.random.default_rng(3)
    R, t, x1, x2 = _scene(rng)
    cov = relative_pose_covariance(R, t, x1, x2, F_PX)
    assert np.degrees(cov.rot_sigma_rad) < 1e-6
    assert relative_pose_covariance(R, t, x1[:5], x2[:5], F_PX) is None


def test_confidence_rule():
    rng = np.random.default_rng(0)
    R, t, x1, x2 = _scene(rng)
    n = 0.3 / F_PX  # 0.3 px: a precise pose (calibrated σ_R ≈ 0.17°)
    cov = relative_pose_covariance(
        R, t, x1 + rng.normal(0, n, x1.shape), x2 + rng.normal(0, n, x2.shape), F_PX
    )
    good = assess_pose(cov, 5.5, 0.9, 120, 5.0, F_PX)
    assert isinstance(good, PoseAssessment)
    assert 0.0 <= good.confidence <= 1.0
    assert status_from(good, 0.5, 1.0)[0] == "ok"
    # a tenth of the matches agreeing: not to be trusted
    assert status_from(assess_pose(cov, 5.5, 0.1, 12, 5.0, F_PX), 0.5, 1.0)[0] == "uncertain"
    assert status_from(None, 0.5, 1.0)[0] == "uncertain"
    # reported degrees are the covariance's radians
    assert good.rot_sigma_deg >= np.degrees(cov.rot_sigma_rad) * 0.999
    # parallax of 0.05° at f = 500 px is 0.44 px, ~1.5 noise σ: the factor is at its floor
    # (0.5); 5° is 44 px, far above ten σ: 1
    assert assess_pose(cov, 5.5, 0.9, 120, 0.05, F_PX).factors["geometry"] == 0.5
    assert good.factors["geometry"] == 1.0


def test_a_competitor_that_fits_as_well_widens_the_covariance_by_its_distance():
    rng = np.random.default_rng(1)
    R, t, x1, x2 = _scene(rng)
    n = 0.3 / F_PX
    cov = relative_pose_covariance(
        R, t, x1 + rng.normal(0, n, x1.shape), x2 + rng.normal(0, n, x2.shape), F_PX
    )
    Rc = rotation_from_vector(np.radians([0.0, 10.0, 0.0])) @ R  # 10° about camera 2's y
    alone = assess_pose(cov, 5.5, 0.9, 120, 5.0, F_PX)
    # per-match cost differences: the competitor fits worse by 10 standard errors, or better
    worse = Competitor.between(R, t, Rc, t, rng.normal(0.1, 0.1, 100))
    better = Competitor.between(R, t, Rc, t, rng.normal(-0.1, 0.1, 100))
    assert worse.evidence == pytest.approx(10.0, rel=0.3)
    assert worse.rot_diff_deg == pytest.approx(10.0, abs=1e-6)
    assert better.weight > 0.999 and worse.weight < 1e-6
    # a rejected competitor changes nothing; a better one is where the pose may well be: the
    # second moment about the estimate holds its 10° (√(σ² + w·10²))
    assert assess_pose(cov, 5.5, 0.9, 120, 5.0, F_PX, worse).rot_sigma_deg == pytest.approx(
        alone.rot_sigma_deg, rel=1e-3
    )
    wide = assess_pose(cov, 5.5, 0.9, 120, 5.0, F_PX, better)
    assert wide.rot_sigma_deg == pytest.approx(np.hypot(alone.rot_sigma_deg, 10.0), rel=1e-3)
    assert status_from(wide, 0.5, 1.0)[0] == "uncertain"
