"""Relative pose from an essential matrix, the paper's linear triangulation (Eq. 3–4), and a
nonlinear refinement of (R, t) over the Sampson error.

Convention (DESIGN.md): x_cam2 = R_cam2_from_cam1 · x_cam1 + t_cam2_from_cam1, M1 = K[I|0],
M2 = K[R|t] (Eq. 1); the reconstruction's world frame is camera 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadavoid.recon.epipolar import essential_from_pose, skew

# H&Z Eq. 9.13: E = U diag(1,1,0) Vᵀ has the rotations U W Vᵀ and U Wᵀ Vᵀ.
_W = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def motions_from_essential(E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The four (R, t) decompositions of E (H&Z §9.6.2, Result 9.19).

    Args:
        E: (..., 3, 3) essential matrices.
    Returns:
        R (..., 4, 3, 3) with det(R) = +1, t (..., 4, 3) unit vectors, in the order
        (UWVᵀ, u3), (UWVᵀ, −u3), (UWᵀVᵀ, u3), (UWᵀVᵀ, −u3).
    """
    U, _, Vt = np.linalg.svd(np.asarray(E, dtype=np.float64))
    # SVD may return reflections (det −1); flipping the column paired with the zero singular
    # value changes neither E nor the null space, and makes both factors proper rotations so
    # that U W Vᵀ is a rotation, never a reflection like the paper's Eq. 5 (erratum 2).
    U = U.copy()
    Vt = Vt.copy()
    U[..., :, 2] *= np.where(np.linalg.det(U) < 0, -1.0, 1.0)[..., None]
    Vt[..., 2, :] *= np.where(np.linalg.det(Vt) < 0, -1.0, 1.0)[..., None]
    Ra = U @ _W @ Vt
    Rb = U @ _W.T @ Vt
    u3 = U[..., :, 2]
    R = np.stack([Ra, Ra, Rb, Rb], axis=-3)
    t = np.stack([u3, -u3, u3, -u3], axis=-2)
    return R, t


def projection_from_KRt(K: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """M = K [R | t] (Eq. 1); K (3, 3), R (..., 3, 3), t (..., 3) -> (..., 3, 4)."""
    Rt = np.concatenate([R, np.asarray(t)[..., :, None]], axis=-1)
    return K @ Rt


def triangulate_linear(
    M1: np.ndarray, M2: np.ndarray, x1: np.ndarray, x2: np.ndarray
) -> np.ndarray:
    """The paper's Eq. 3–4: each point from four linear equations, solved in least squares.

    Eq. 3 ``z (u, v, 1)ᵀ = M (X, Y, Z, 1)ᵀ``; eliminating z gives, per view, the two rows
    ``(u m3 − m1)·X = m14 − u m34`` and ``(v m3 − m2)·X = m24 − v m34`` (Eq. 4): an
    overdetermined 4×3 system per point. All points (and all leading batches of projection
    matrices, e.g. the four pose candidates) are solved in one batched pseudo-inverse.

    Args:
        M1, M2: (..., 3, 4) projection matrices.
        x1, x2: (N, 2) image points in the coordinates of M (undistorted pixels for K[R|t]).
    Returns:
        (..., N, 3) points in the frame where M1 = K[I|0] (camera 1).
    """
    x1 = np.asarray(x1, dtype=np.float64)
    x2 = np.asarray(x2, dtype=np.float64)
    if x1.shape != x2.shape or x1.ndim != 2 or x1.shape[1] != 2:
        raise ValueError(f"x1, x2 must both be (N, 2), got {x1.shape} and {x2.shape}")
    M1 = np.asarray(M1, dtype=np.float64)[..., None, :, :]  # (..., 1, 3, 4)
    M2 = np.asarray(M2, dtype=np.float64)[..., None, :, :]
    # The four rows [a | −b] of Eq. 4 per point, each coefficient an (..., N) array: the
    # system's entries are elementwise products, so no (..., N, 4, 4) stack is built.
    rows = []
    for M, x in ((M1, x1), (M2, x2)):
        for k in (0, 1):
            # [u m31 − m11, u m32 − m12, u m33 − m13 | m14 − u m34], each (..., N)
            rows.append([x[:, k] * M[..., 2, j] - M[..., k, j] for j in range(4)])

    # Least squares through the 3×3 normal equations AᵀA X = Aᵀb, solved in closed form
    # (the adjugate over the determinant, AᵀA being symmetric): an order of magnitude faster
    # than a per-point SVD and exact to ~1e-10 on noise-free data; a degenerate point (both
    # rays parallel) gets NaN instead of an arbitrary value.
    def dot(i: int, j: int) -> np.ndarray:
        return sum(r[i] * r[j] for r in rows)

    a, b, c = dot(0, 0), dot(0, 1), dot(0, 2)
    d, e, f = dot(1, 1), dot(1, 2), dot(2, 2)
    g = [-dot(i, 3) for i in range(3)]  # Aᵀb, with b = −(fourth column)
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * c00 + b * c01 + c * c02
    scale = (a + d + f) ** 3  # det relative to the matrix's size
    ok = np.abs(det) > 1e-14 * np.maximum(scale, 1e-300)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_det = np.where(ok, 1.0 / np.where(ok, det, 1.0), np.nan)
    X = np.stack(
        [
            c00 * g[0] + c01 * g[1] + c02 * g[2],
            c01 * g[0] + c11 * g[1] + c12 * g[2],
            c02 * g[0] + c12 * g[1] + c22 * g[2],
        ],
        axis=-1,
    )
    return X * inv_det[..., None]


def depths(
    R: np.ndarray, t: np.ndarray, points_in_cam1: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """z in camera 1 and camera 2 of points (..., N, 3) under (R (..., 3, 3), t (..., 3))."""
    z1 = points_in_cam1[..., 2]
    z2 = np.einsum("...j,...nj->...n", R[..., 2, :], points_in_cam1) + t[..., None, 2]
    return z1, z2


def ray_angles(K: np.ndarray, R: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """Angle (rad) between the rays of pixels x1 (N, 2) in camera 1 and x2 (N, 2) in camera 2
    (both of intrinsics K, x2 = R x1 + t): the parallax the two observations show, whatever
    point a triangulation returns for them. (N,)"""
    Kinv = np.linalg.inv(K)
    b1 = np.c_[x1, np.ones(len(x1))] @ Kinv.T
    b2 = np.c_[x2, np.ones(len(x2))] @ Kinv.T @ R  # camera 2's rays, turned into camera 1
    cos = (b1 * b2).sum(-1) / (np.linalg.norm(b1, axis=-1) * np.linalg.norm(b2, axis=-1))
    return np.arccos(np.clip(cos, -1.0, 1.0))


def triangulation_angles(R: np.ndarray, t: np.ndarray, points_in_cam1: np.ndarray) -> np.ndarray:
    """Angle (rad) at each point between the rays to the two camera centres; (N, 3) -> (N,)."""
    c2 = -R.T @ t  # camera 2's centre in camera 1
    r1 = points_in_cam1
    r2 = points_in_cam1 - c2
    cos = (r1 * r2).sum(-1) / np.maximum(
        np.linalg.norm(r1, axis=-1) * np.linalg.norm(r2, axis=-1), 1e-300
    )
    return np.arccos(np.clip(cos, -1.0, 1.0))


@dataclass(frozen=True)
class PoseChoice:
    R: np.ndarray  # (3, 3) R_cam2_from_cam1
    t: np.ndarray  # (3,) unit t_cam2_from_cam1
    points_in_cam1: np.ndarray  # (N, 3)
    in_front: np.ndarray  # (N,) bool, positive depth in both cameras
    candidate_counts: np.ndarray  # (4,) points in front for each candidate


def pose_from_essential(
    E: np.ndarray, K: np.ndarray, pixels1: np.ndarray, pixels2: np.ndarray
) -> PoseChoice:
    """Cheirality test (H&Z §9.6.3): triangulate with all four candidates in one call and keep
    the one with most points in front of both cameras.

    ``pixels1/2`` are undistorted pixels (N, 2) of the inlier correspondences.
    """
    R4, t4 = motions_from_essential(E)  # (4, 3, 3), (4, 3)
    M1 = projection_from_KRt(K, np.eye(3), np.zeros(3))
    M2 = projection_from_KRt(K, R4, t4)  # (4, 3, 4)
    X = triangulate_linear(np.broadcast_to(M1, M2.shape), M2, pixels1, pixels2)  # (4, N, 3)
    z1, z2 = depths(R4, t4, X)
    front = (z1 > 0) & (z2 > 0)  # (4, N)
    counts = front.sum(axis=1)
    k = int(np.argmax(counts))
    return PoseChoice(R4[k], t4[k], X[k], front[k], counts)


# ------------------------------------------------------------------------------------------
# Nonlinear refinement
# ------------------------------------------------------------------------------------------


def rotation_from_vector(w: np.ndarray) -> np.ndarray:
    """Rodrigues' formula (H&Z §A4.3.2); w (3,) axis × angle -> (3, 3)."""
    theta = float(np.linalg.norm(w))
    if theta < 1e-12:
        return np.eye(3) + _skew3(w)
    k = w / theta
    Kx = _skew3(k)
    return np.eye(3) + np.sin(theta) * Kx + (1 - np.cos(theta)) * (Kx @ Kx)


def _skew3(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _tangent_basis(t: np.ndarray) -> np.ndarray:
    """(3, 2) orthonormal basis of the plane orthogonal to the unit vector t."""
    a = np.eye(3)[int(np.argmin(np.abs(t)))]
    b1 = np.cross(t, a)
    b1 /= np.linalg.norm(b1)
    return np.stack([b1, np.cross(t, b1)], axis=1)


def signed_sampson(E: np.ndarray, x1n: np.ndarray, x2n: np.ndarray) -> np.ndarray:
    """Signed Sampson distance (H&Z Eq. 11.9, square root) of normalized points (N, 2) each
    under E (3, 3) -> (N,), or under a batch E (M, 3, 3) -> (M, N)."""
    h1 = np.column_stack([x1n, np.ones(len(x1n))])
    h2 = np.column_stack([x2n, np.ones(len(x2n))])
    Ex1 = h1 @ np.swapaxes(E, -1, -2)  # (..., N, 3)
    Etx2 = h2 @ E  # (..., N, 3)
    num = (h2 * Ex1).sum(axis=-1)
    den = np.sqrt(Ex1[..., 0] ** 2 + Ex1[..., 1] ** 2 + Etx2[..., 0] ** 2 + Etx2[..., 1] ** 2)
    return num / np.maximum(den, 1e-300)


class _PoseIncrements:
    """The refinement's five parameters around (R0, t0): p (5,) -> (R, unit t), and the Sampson
    residuals of many parameter vectors at once (the finite-difference Jacobian's columns)."""

    def __init__(self, R0: np.ndarray, t0: np.ndarray, x1n, x2n, focal_px: float):
        self.R0 = np.asarray(R0, dtype=np.float64)
        self.t0 = np.asarray(t0, dtype=np.float64) / np.linalg.norm(t0)
        self.B = _tangent_basis(self.t0)
        self.x1n, self.x2n, self.focal = x1n, x2n, focal_px

    def unpack(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        Rp = rotation_from_vector(p[:3]) @ self.R0
        tp = self.t0 + self.B @ p[3:]
        return Rp, tp / np.linalg.norm(tp)

    def residuals(self, P: np.ndarray) -> np.ndarray:
        """Sampson distances in px (M, N) of the parameter vectors P (M, 5)."""
        Rs = _rotations_from_vectors(P[:, :3]) @ self.R0  # (M, 3, 3)
        ts = self.t0 + P[:, 3:] @ self.B.T  # (M, 3)
        ts /= np.linalg.norm(ts, axis=1, keepdims=True)
        return self.focal * signed_sampson(essential_from_pose(Rs, ts), self.x1n, self.x2n)


def _rotations_from_vectors(W: np.ndarray) -> np.ndarray:
    """Rodrigues' formula for a batch of rotation vectors (M, 3) -> (M, 3, 3), as
    :func:`rotation_from_vector` computes each."""
    theta = np.linalg.norm(W, axis=1)  # (M,)
    small = theta < 1e-12
    k = W / np.where(small, 1.0, theta)[:, None]
    Kx = skew(np.where(small[:, None], W, k))
    s = np.where(small, 1.0, np.sin(theta))[:, None, None]
    c = np.where(small, 0.0, 1.0 - np.cos(theta))[:, None, None]
    return np.eye(3) + s * Kx + c * (Kx @ Kx)


def refine_relative_pose(
    R: np.ndarray,
    t: np.ndarray,
    x1n: np.ndarray,
    x2n: np.ndarray,
    focal_px: float,
    loss_scale_px: float = 1.0,
    loss: str = "cauchy",
    max_nfev: int = 100,
) -> tuple[np.ndarray, np.ndarray, float]:
    """Minimize the robust Sampson error of (R, t) over normalized correspondences.

    The five degrees of freedom are a rotation increment (3, Rodrigues) and a step in the tangent
    plane of the unit translation (2), so |t| = 1 is kept without a constraint (the
    minimal parametrization of E, H&Z §11.4.2 / Hartley & Kahl). Residuals are scaled by
    ``focal_px`` so that ``loss_scale_px`` is in pixels; ``loss`` is one of scipy's
    ``least_squares`` losses, minimised by Levenberg–Marquardt on reweighted Gauss–Newton steps
    with a forward-difference Jacobian whose five columns are evaluated in one batch;
    ``max_nfev`` bounds the iterations.

    Returns:
        R (3, 3), unit t (3,), final RMS Sampson error in px over the given points.
    """
    inc = _PoseIncrements(R, t, x1n, x2n, focal_px)
    weight, rho, curvature = _LOSSES[loss]
    s2 = float(loss_scale_px) ** 2

    def evaluate(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        # residuals (N,), the forward-difference Jacobian (N, 5) with scipy's "2-point"
        # steps (√eps · max(1, |p|)), and the robust cost, from one batch of six poses
        h = _SQRT_EPS * np.where(p >= 0, 1.0, -1.0) * np.maximum(1.0, np.abs(p))
        h = (p + h) - p  # the step actually taken in floating point
        r = inc.residuals(np.vstack([p, p + np.diag(h)]))  # (6, N)
        J = ((r[1:] - r[0]) / h[:, None]).T
        return r[0], J, 0.5 * s2 * float(rho(r[0] ** 2 / s2).sum())

    # Levenberg–Marquardt on the robustified Gauss–Newton model of Σ ½ s² ρ(r²/s²) (Triggs et
    # al. 2000, §4.3): gradient Jᵀ ρ' r, Hessian Jᵀ (ρ' + 2 ρ'' r²/s²) J with the curvature
    # floored at a small positive value as scipy's least_squares does. Without the ρ'' term
    # (plain reweighting) a start 13° off on a KITTI pair settled in a worse basin (Cauchy
    # cost 23.4 against 20.4). A step is kept only when it lowers the cost.
    p = np.zeros(5)
    r, J, cost = evaluate(p)
    lam = 1e-3
    for _ in range(max_nfev):
        z = r**2 / s2
        w = weight(z)
        A = J.T @ (np.maximum(w + 2.0 * z * curvature(z), _CURVATURE_FLOOR)[:, None] * J)
        g = J.T @ (w * r)
        try:
            step = np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-12), -g)
        except np.linalg.LinAlgError:
            break
        r_new, J_new, cost_new = evaluate(p + step)
        if cost_new < cost:
            p, r, J = p + step, r_new, J_new
            # converged: a step below 1e-7 rad (6e-6°, far under any pose's noise)
            done = cost - cost_new <= 1e-9 * cost or np.abs(step).max() < 1e-7
            cost = cost_new
            lam = max(lam / 10.0, 1e-9)
            if done:
                break
        else:
            lam *= 10.0
            if lam > 1e8:
                break
    Rr, tr = inc.unpack(p)
    # Re-orthonormalize: accumulated rounding must not leave det(R) ≠ 1.
    U, _, Vt = np.linalg.svd(Rr)
    Rr = U @ Vt
    rms = float(np.sqrt(np.mean(r**2))) if len(x1n) else 0.0
    return Rr, tr, rms


# Robust losses of the refinement, as scipy.optimize.least_squares names and defines them on
# z = (r / s)²: ρ'(z) (the IRLS weight), ρ(z) and ρ''(z) (the curvature the Hessian needs).
_LOSSES = {
    "linear": (np.ones_like, lambda z: z, np.zeros_like),
    "soft_l1": (
        lambda z: (1.0 + z) ** -0.5,
        lambda z: 2.0 * ((1.0 + z) ** 0.5 - 1.0),
        lambda z: -0.5 * (1.0 + z) ** -1.5,
    ),
    "huber": (
        lambda z: np.where(z <= 1.0, 1.0, np.maximum(z, 1.0) ** -0.5),
        lambda z: np.where(z <= 1.0, z, 2.0 * np.maximum(z, 1.0) ** 0.5 - 1.0),
        lambda z: np.where(z <= 1.0, 0.0, -0.5 * np.maximum(z, 1.0) ** -1.5),
    ),
    "cauchy": (lambda z: 1.0 / (1.0 + z), np.log1p, lambda z: -1.0 / (1.0 + z) ** 2),
    "arctan": (
        lambda z: 1.0 / (1.0 + z**2),
        np.arctan,
        lambda z: -2.0 * z / (1.0 + z**2) ** 2,
    ),
}


_SQRT_EPS = float(np.sqrt(np.finfo(np.float64).eps))
_CURVATURE_FLOOR = float(np.finfo(np.float64).eps)  # scipy's floor of ρ' + 2ρ''z


# ------------------------------------------------------------------------------------------
# Uncertainty of the refined pose
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PoseCovariance:
    """First-order covariance of a relative pose (R, t/|t|) from the Sampson residuals.

    Perturbation model (the refinement's own parametrization): ``R_true = Exp(δ) · R`` with
    δ (3,) in radians along camera 2's axes, and ``t_true ∝ t + B · β`` with β (2,) in
    radians along the columns of ``tangent_basis`` B (3, 2), orthonormal and ⟂ t, so that
    a small β rotates the unit direction by |β| rad. ``cov`` is the joint (5, 5) covariance
    of (δ, β) in rad²; it is σ² (JᵀJ)⁻¹ with J the Jacobian of the Sampson distances in px
    and σ² = SSR / (n − 5) (the Gauss–Newton approximation, H&Z §5.2.3 / Triggs et al.).
    """

    cov: np.ndarray  # (5, 5) rad², order (δx, δy, δz, β1, β2)
    tangent_basis: np.ndarray  # (3, 2) B: the translation-direction axes, in camera 2
    residual_sigma_px: float  # σ = √(SSR / (n − 5)) of the Sampson distances, px
    num_points: int  # n, the residuals used
    condition: float  # condition number of JᵀJ (large: a direction is not observed)

    @property
    def rot_cov(self) -> np.ndarray:
        """(3, 3) rad²: covariance of δ, camera 2's axes."""
        return self.cov[:3, :3]

    @property
    def trans_dir_cov(self) -> np.ndarray:
        """(3, 3) rad² (rank 2): covariance of the unit direction's change, camera 2's axes."""
        B = self.tangent_basis
        return B @ self.cov[3:, 3:] @ B.T

    @property
    def rot_sigma_rad(self) -> float:
        """√trace: the RMS of the rotation-error angle |δ| predicted by the covariance."""
        return float(np.sqrt(max(np.trace(self.rot_cov), 0.0)))

    @property
    def trans_dir_sigma_rad(self) -> float:
        """√trace: the RMS angle between the true and the estimated translation direction."""
        return float(np.sqrt(max(np.trace(self.cov[3:, 3:]), 0.0)))


def relative_pose_covariance(
    R: np.ndarray, t: np.ndarray, x1n: np.ndarray, x2n: np.ndarray, focal_px: float
) -> PoseCovariance | None:
    """Gauss–Newton covariance of (R, t) at the solution over normalized inliers (N, 2) each.

    The Jacobian of the Sampson distances (px, scaled by ``focal_px`` as in
    :func:`refine_relative_pose`) is taken by central differences in the refinement's five
    parameters; None when fewer than six points or JᵀJ is singular.
    """
    n = len(x1n)
    if n < 6:
        return None
    inc = _PoseIncrements(R, t, x1n, x2n, focal_px)
    B = inc.B
    h = 1e-6
    steps = h * np.eye(5)
    r = inc.residuals(np.vstack([np.zeros(5), steps, -steps]))  # (11, N) in one batch
    r0 = r[0]
    J = ((r[1:6] - r[6:11]) / (2 * h)).T  # (N, 5) central differences
    JtJ = J.T @ J
    s = np.linalg.svd(JtJ, compute_uv=False)
    if not np.all(np.isfinite(s)) or s[-1] <= 1e-12 * s[0]:
        return None
    sigma2 = float(r0 @ r0) / (n - 5)
    cov = sigma2 * np.linalg.inv(JtJ)
    cov = 0.5 * (cov + cov.T)
    return PoseCovariance(cov, B, float(np.sqrt(sigma2)), n, float(s[0] / s[-1]))


def homography_poses(
    H: np.ndarray, K1: np.ndarray, K2: np.ndarray
) -> list[tuple[np.ndarray, np.ndarray]]:
    """The (R, unit t) a homography of undistorted pixels decomposes into, distinct rotations.

    A plane n·X = d seen from two cameras gives H ~ K2 (R + t nᵀ/d) K1⁻¹ (H&Z Result 13.1);
    its Euclidean decomposition (Malis and Vargas 2007, ``cv2.decomposeHomographyMat``) has
    two physically distinct solutions, the two-fold ambiguity of a planar scene, each listed
    once (±t, n give the same R). Far points (H ≈ K2 R K1⁻¹) give two nearly equal rotations
    and a translation the homography does not determine.
    """
    import cv2

    Hn = np.linalg.inv(K2) @ np.asarray(H, dtype=np.float64) @ K1
    s = np.linalg.svd(Hn, compute_uv=False)
    if not np.all(np.isfinite(s)) or s[1] <= 0:
        return []
    _, Rs, Ts, _ = cv2.decomposeHomographyMat(Hn / s[1], np.eye(3))  # σ₂(R + t nᵀ/d) = 1
    out: list[tuple[np.ndarray, np.ndarray]] = []
    for R, t in zip(Rs, Ts, strict=True):
        R = np.asarray(R, dtype=np.float64)
        t = np.asarray(t, dtype=np.float64).ravel()
        if not np.all(np.isfinite(R)) or np.linalg.det(R) < 0.5:
            continue  # a degenerate H can decompose into a reflection: no pose
        if any(np.allclose(R, Q, atol=1e-9) for Q, _ in out):
            continue
        nt = np.linalg.norm(t)
        # a zero t (a pure rotation): any direction is as good, take the optical axis
        out.append((R, t / nt if nt > 1e-12 else np.array([0.0, 0.0, 1.0])))
    return out


def rotation_angle_deg(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """The geodesic angle between two rotations, degrees."""
    c = (np.trace(np.asarray(R_a) @ np.asarray(R_b).T) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
