"""Trajectory accuracy of a sequence model against ground truth (evaluation only).

Nothing here is fed back into the reconstruction. Conventions: poses are ``T_world_from_cam``
(4, 4); the estimated and true trajectories are compared on the frames both have.

* ATE (absolute trajectory error, Sturm et al. 2012): RMSE of the camera centres after the
  least-squares alignment of Umeyama (1991): a similarity (Sim3, with scale) for ``ate_rmse_m``,
  a rigid motion (SE3, the model's own metric scale) for ``ate_rmse_m_metric``.
* RPE (relative pose error, same paper): over frame pairs ``delta`` apart, the error of the
  relative motion; translation as a percentage of the distance travelled, rotation in degrees
  per metre travelled (KITTI's units).
* Scale drift: the model's local scale (estimated / true path length) over the last quarter of
  the frames relative to the first quarter, in percent.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from quadavoid.recon.metrics import rotation_error_deg, summarize


@dataclass(frozen=True)
class Similarity:
    """``dst ≈ scale · R · src + t``."""

    scale: float
    R: np.ndarray  # (3, 3)
    t: np.ndarray  # (3,)

    def apply(self, points: np.ndarray) -> np.ndarray:
        return self.scale * points @ self.R.T + self.t


def umeyama(src: np.ndarray, dst: np.ndarray, with_scale: bool = True) -> Similarity:
    """Least-squares similarity (or rigid motion) taking ``src`` (N, 3) onto ``dst`` (N, 3).

    Umeyama 1991, Eq. 40–42: from the SVD of the cross-covariance, with the reflection guard.
    """
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 3 or len(src) < 3:
        raise ValueError(f"need two (N >= 3, 3) point sets, got {src.shape} and {dst.shape}")
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    cov = xd.T @ xs / len(src)
    U, D, Vt = np.linalg.svd(cov)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1.0
    R = U @ S @ Vt
    var_s = (xs**2).sum() / len(src)
    scale = float(np.trace(np.diag(D) @ S) / var_s) if with_scale and var_s > 0 else 1.0
    return Similarity(scale, R, mu_d - scale * R @ mu_s)


def _project_to_rotation(M: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(M)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


def _rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def trajectory_metrics(T_est: np.ndarray, T_gt: np.ndarray, rpe_delta: int = 10) -> dict[str, Any]:
    """ATE (Sim3 and SE3), RPE, scale drift and rotation errors of matched poses (N, 4, 4).

    ``T_est[k]`` and ``T_gt[k]`` are the same frame's ``T_world_from_cam``, in frame order.
    """
    T_est = np.asarray(T_est, dtype=np.float64)
    T_gt = np.asarray(T_gt, dtype=np.float64)
    n = len(T_est)
    if n < 3:
        return {"evaluated_frames": n}
    c_est, c_gt = T_est[:, :3, 3], T_gt[:, :3, 3]
    sim = umeyama(c_est, c_gt, with_scale=True)
    se3 = umeyama(c_est, c_gt, with_scale=False)
    aligned = sim.apply(c_est)
    err = np.linalg.norm(aligned - c_gt, axis=1)
    extent = float(np.max(np.linalg.norm(c_gt[:, None] - c_gt[None], axis=-1)))
    # Orientations aligned on their own (the chordal L2 mean of R_gt R_estᵀ, Hartley et al.
    # 2013): a straight path's centres leave the roll about it unobservable.
    Ra = _project_to_rotation(np.einsum("kij,klj->il", T_gt[:, :3, :3], T_est[:, :3, :3]))
    rot_err = [rotation_error_deg(Ra @ T_est[k, :3, :3], T_gt[k, :3, :3]) for k in range(n)]
    out: dict[str, Any] = {
        "evaluated_frames": n,
        "ate_rmse_m": _rmse(aligned, c_gt),
        "ate_max_m": float(err.max()),
        "ate_rmse_m_metric": _rmse(se3.apply(c_est), c_gt),
        "sim3_scale": sim.scale,
        "trajectory_extent_m": extent,
        "ate_pct_of_extent": 100.0 * _rmse(aligned, c_gt) / extent if extent > 0 else None,
        "rot_err_deg": summarize(rot_err),
        "path_length_m": float(np.linalg.norm(np.diff(c_gt, axis=0), axis=1).sum()),
    }
    out.update(relative_pose_error(T_est, T_gt, min(rpe_delta, n - 1)))
    out["scale_drift_pct"] = scale_drift_pct(c_est, c_gt)
    return out


def relative_pose_error(T_est: np.ndarray, T_gt: np.ndarray, delta: int) -> dict[str, Any]:
    """RPE over the pairs (k, k + delta): translation % of distance, rotation ° per metre."""
    t_err, r_err, dist = [], [], []
    for k in range(len(T_est) - delta):
        rel_est = np.linalg.inv(T_est[k]) @ T_est[k + delta]
        rel_gt = np.linalg.inv(T_gt[k]) @ T_gt[k + delta]
        E = np.linalg.inv(rel_gt) @ rel_est
        t_err.append(np.linalg.norm(E[:3, 3]))
        r_err.append(rotation_error_deg(E[:3, :3], np.eye(3)))
        dist.append(np.linalg.norm(rel_gt[:3, 3]))
    total = float(np.sum(dist))
    if not dist or total <= 0:
        return {"rpe_delta_frames": delta, "rpe_trans_pct": None, "rpe_rot_deg_per_m": None}
    return {
        "rpe_delta_frames": delta,
        "rpe_trans_pct": 100.0 * float(np.sum(t_err)) / total,
        "rpe_rot_deg_per_m": float(np.sum(r_err)) / total,
    }


def scale_drift_pct(c_est: np.ndarray, c_gt: np.ndarray) -> float | None:
    """100 · (s_last / s_first − 1), s = estimated / true path length over a quarter of the
    frames at each end (at least two steps); None when the truth does not move there."""
    n = len(c_est)
    q = max(3, n // 4)
    if n < 2 * q - 1:
        q = max(2, (n + 1) // 2)

    def local(a: np.ndarray, b: np.ndarray) -> float | None:
        lb = np.linalg.norm(np.diff(b, axis=0), axis=1).sum()
        la = np.linalg.norm(np.diff(a, axis=0), axis=1).sum()
        return None if lb <= 0 else float(la / lb)

    s0 = local(c_est[:q], c_gt[:q])
    s1 = local(c_est[-q:], c_gt[-q:])
    if s0 is None or s1 is None or s0 <= 0:
        return None
    return 100.0 * (s1 / s0 - 1.0)
