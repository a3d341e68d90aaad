"""Epipolar geometry: Hartley's normalized eight-point algorithm, Sampson error, E ↔ F, and the
four-point homography used to detect pure rotation. All vectorized over a leading batch axis.

Convention: ``x2ᵀ F x1 = 0`` with x1 in image 1 and x2 in image 2 (homogeneous); correspondences
are packed as ``(N, 4)`` rows ``[x1, y1, x2, y2]``.
"""

from __future__ import annotations

import numpy as np


def _check_corr(data: np.ndarray) -> np.ndarray:
    data = np.asarray(data, dtype=np.float64)
    if data.ndim < 2 or data.shape[-1] != 4:
        raise ValueError(f"correspondences must be (..., N, 4) [x1 y1 x2 y2], got {data.shape}")
    return data


def hartley_normalization(points: np.ndarray) -> np.ndarray:
    """Similarity ``normed_from_orig`` (..., 3, 3) for points (..., N, 2).

    Translates the centroid to the origin and scales the mean distance to √2 (Hartley 1997;
    Hartley & Zisserman §4.4.4), which makes the eight-point design matrix well conditioned.
    """
    centroid = points.mean(axis=-2)  # (..., 2)
    dist = np.linalg.norm(points - centroid[..., None, :], axis=-1).mean(axis=-1)  # (...,)
    scale = np.sqrt(2.0) / np.maximum(dist, 1e-300)
    T = np.zeros((*points.shape[:-2], 3, 3))
    T[..., 0, 0] = scale
    T[..., 1, 1] = scale
    T[..., :2, 2] = -scale[..., None] * centroid
    T[..., 2, 2] = 1.0
    return T


def _apply(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply affine (..., 3, 3) to points (..., N, 2)."""
    return points @ np.swapaxes(T[..., :2, :2], -1, -2) + T[..., None, :2, 2]


def _null_vector(A: np.ndarray) -> np.ndarray:
    """Right singular vector of the smallest singular value of each (..., r, c) matrix.

    A minimal sample (r < c, e.g. eight-point's 8 × 9) has an exact null space: the last
    column of Q in the complete QR factorization of Aᵀ is orthogonal to A's row space, the
    same vector as the SVD's last right singular vector (up to sign, ~1e-16), for a third of
    the cost of the SVD of a batch of 8 × 9 samples.
    """
    if A.shape[-2] < A.shape[-1]:
        Q, _ = np.linalg.qr(np.swapaxes(A, -1, -2), mode="complete")
        return Q[..., :, -1]
    _, _, Vt = np.linalg.svd(A, full_matrices=False)
    return Vt[..., -1, :]


def fundamental_eight_point(data: np.ndarray, essential: bool = False) -> np.ndarray:
    """Hartley's normalized eight-point algorithm (H&Z Algorithm 11.1), batched.

    Args:
        data: (..., N, 4) correspondences, N >= 8 (pixels, or normalized coordinates for E).
        essential: project onto the essential manifold (singular values (1, 1, 0), H&Z §9.6.1
            Thm 9.19) instead of only enforcing rank 2 (§11.1.1).
    Returns:
        (..., 3, 3) matrices with x2ᵀ F x1 = 0: F with unit Frobenius norm, E with singular
        values (1, 1, 0).
    """
    data = _check_corr(data)
    if data.shape[-2] < 8:
        raise ValueError(f"the eight-point algorithm needs >= 8 correspondences, got {data.shape}")
    T1 = hartley_normalization(data[..., :2])
    T2 = hartley_normalization(data[..., 2:])
    p1 = _apply(T1, data[..., :2])
    p2 = _apply(T2, data[..., 2:])
    x1, y1 = p1[..., 0], p1[..., 1]
    x2, y2 = p2[..., 0], p2[..., 1]
    one = np.ones_like(x1)
    # Each row is the Kronecker product x2 ⊗ x1, so A·vec(F) = x2ᵀ F x1 (H&Z Eq. 11.3).
    A = np.stack([x2 * x1, x2 * y1, x2, y2 * x1, y2 * y1, y2, x1, y1, one], axis=-1)
    F_normed = _null_vector(A).reshape(*A.shape[:-2], 3, 3)
    U, S, Vt = np.linalg.svd(F_normed)
    if essential:
        # Closest essential matrix to the normalized-coordinate estimate; the Hartley
        # similarity is undone first because (1, 1, 0) must hold in the original coordinates.
        F = np.swapaxes(T2, -1, -2) @ F_normed @ T1
        return project_to_essential(F)
    S = S.copy()
    S[..., 2] = 0.0  # rank 2: the closest singular matrix in Frobenius norm (H&Z §11.1.1)
    F_normed = (U * S[..., None, :]) @ Vt
    F = np.swapaxes(T2, -1, -2) @ F_normed @ T1  # de-normalize: F = T2ᵀ F̂ T1
    return F / np.linalg.norm(F, axis=(-2, -1), keepdims=True)


def project_to_essential(E: np.ndarray) -> np.ndarray:
    """Closest essential matrix (singular values (1, 1, 0)) to each (..., 3, 3) matrix.

    H&Z §11.7.3 (Eq. 11.10 ff.); unit singular values fix the scale as well, so that
    ``E = [t]× R`` with |t| = 1.
    """
    U, _, Vt = np.linalg.svd(E)
    return (U * np.array([1.0, 1.0, 0.0])) @ Vt


def essential_from_fundamental(F: np.ndarray, K1: np.ndarray, K2: np.ndarray) -> np.ndarray:
    """E = K2ᵀ F K1 (H&Z Eq. 9.12), projected to singular values (1, 1, 0)."""
    return project_to_essential(np.swapaxes(K2, -1, -2) @ F @ K1)


def fundamental_from_essential(E: np.ndarray, K1: np.ndarray, K2: np.ndarray) -> np.ndarray:
    """F = K2⁻ᵀ E K1⁻¹ (H&Z Eq. 9.12), unit Frobenius norm."""
    F = np.linalg.inv(K2).T @ E @ np.linalg.inv(K1)
    return F / np.linalg.norm(F, axis=(-2, -1), keepdims=True)


def essential_from_pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """E = [t]× R for x2 = R x1 + t (H&Z Eq. 9.11); R (..., 3, 3), t (..., 3)."""
    return skew(t) @ R


def skew(v: np.ndarray) -> np.ndarray:
    """[v]× (..., 3, 3) with [v]× w = v × w."""
    v = np.asarray(v, dtype=np.float64)
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def _homogeneous_rows(points: np.ndarray) -> np.ndarray:
    """Points (N, 2) as the C-contiguous rows (3, N) of their homogeneous coordinates."""
    out = np.ones((3, len(points)))
    out[:2] = points.T
    return out


def sampson_error_sq(F: np.ndarray, data: np.ndarray) -> np.ndarray:
    """Squared Sampson distance (H&Z Eq. 11.9) of N correspondences under M matrices.

    Args:
        F: (M, 3, 3) or (3, 3).
        data: (N, 4) correspondences.
    Returns:
        (M, N) or (N,): first-order approximation of the squared geometric distance, in the
        units of ``data``.
    """
    data = _check_corr(data)
    single = np.ndim(F) == 2
    F = np.asarray(F, dtype=np.float64).reshape(-1, 3, 3)
    x1 = _homogeneous_rows(data[:, :2])  # (3, N)
    x2 = _homogeneous_rows(data[:, 2:])
    # Batched matmul rather than einsum: BLAS makes this the cheap part of a RANSAC trial.
    # Every operand is C-contiguous (a transposed view would send matmul and the elementwise
    # work below down their strided paths, several times slower).
    Fx1 = F @ x1  # (M, 3, N)
    # (M, 2, N), only the first two rows are needed
    Ftx2 = np.ascontiguousarray(np.swapaxes(F, -1, -2)[:, :2]) @ x2
    num = x2[0] * Fx1[:, 0]  # (M, N) = x2ᵀ F x1
    num += x2[1] * Fx1[:, 1]
    num += Fx1[:, 2]
    num *= num
    den = np.square(Fx1[:, :2]).sum(axis=1)
    den += np.square(Ftx2).sum(axis=1)
    np.maximum(den, 1e-300, out=den)
    out = np.divide(num, den, out=num)
    return out[0] if single else out


def homography_four_point(data: np.ndarray) -> np.ndarray:
    """Normalized DLT homography x2 ~ H x1 (H&Z Algorithm 4.2), batched; (..., N>=4, 4)."""
    data = _check_corr(data)
    T1 = hartley_normalization(data[..., :2])
    T2 = hartley_normalization(data[..., 2:])
    p1 = _apply(T1, data[..., :2])
    p2 = _apply(T2, data[..., 2:])
    x, y = p1[..., 0], p1[..., 1]
    u, v = p2[..., 0], p2[..., 1]
    z, o = np.zeros_like(x), np.ones_like(x)
    # Two rows of x2 × (H x1) = 0 per correspondence (H&Z Eq. 4.3).
    r1 = np.stack([z, z, z, -x, -y, -o, v * x, v * y, v], axis=-1)
    r2 = np.stack([x, y, o, z, z, z, -u * x, -u * y, -u], axis=-1)
    A = np.concatenate([r1, r2], axis=-2)
    H_normed = _null_vector(A).reshape(*A.shape[:-2], 3, 3)
    H = np.linalg.inv(T2) @ H_normed @ T1
    return H / np.linalg.norm(H, axis=(-2, -1), keepdims=True)


def homography_transfer_error_sq(H: np.ndarray, data: np.ndarray) -> np.ndarray:
    """Squared transfer error |x2 − H x1|² in image 2; (M, 3, 3) × (N, 4) -> (M, N)."""
    data = _check_corr(data)
    H = np.asarray(H, dtype=np.float64).reshape(-1, 3, 3)
    x1 = np.concatenate([data[:, :2], np.ones((len(data), 1))], axis=1).T  # (3, N)
    Hx1 = H @ x1  # (M, 3, N), batched BLAS as in sampson_error_sq
    w = Hx1[:, 2]
    w = np.where(np.abs(w) < 1e-12, 1e-12, w)
    du = Hx1[:, 0] / w - data[:, 2]
    dv = Hx1[:, 1] / w - data[:, 3]
    return du * du + dv * dv


# ------------------------------------------------------------------------------------------
# Estimators for the generic RANSAC loop (quadavoid.recon.ransac)
# ------------------------------------------------------------------------------------------


class EightPointEstimator:
    """Normalized eight-point F (or E when ``essential``) with Sampson residuals.

    With ``essential=True`` the data must be normalized image coordinates K⁻¹x; residuals are
    then in normalized units (multiply the pixel threshold by 1/f).
    """

    sample_size = 8

    def __init__(self, essential: bool = False) -> None:
        self.essential = essential

    def fit_batch(self, samples: np.ndarray) -> np.ndarray:
        """(B, n>=8, 4) -> (B, 3, 3)."""
        models = fundamental_eight_point(samples, essential=self.essential)
        return models[np.all(np.isfinite(models), axis=(-2, -1))]

    def residuals_batch(self, models: np.ndarray, data: np.ndarray) -> np.ndarray:
        """(M, 3, 3), (N, 4) -> (M, N) squared Sampson distances."""
        return sampson_error_sq(models, data)

    def fit(self, sample: np.ndarray) -> list[np.ndarray]:
        return list(self.fit_batch(np.asarray(sample)[None]))

    def residuals(self, model: np.ndarray, data: np.ndarray) -> np.ndarray:
        return self.residuals_batch(np.asarray(model)[None], data)[0]


class HomographyEstimator:
    """Normalized four-point DLT homography with squared transfer-error residuals."""

    sample_size = 4

    def fit_batch(self, samples: np.ndarray) -> np.ndarray:
        models = homography_four_point(samples)
        return models[np.all(np.isfinite(models), axis=(-2, -1))]

    def residuals_batch(self, models: np.ndarray, data: np.ndarray) -> np.ndarray:
        return homography_transfer_error_sq(models, data)

    def fit(self, sample: np.ndarray) -> list[np.ndarray]:
        return list(self.fit_batch(np.asarray(sample)[None]))

    def residuals(self, model: np.ndarray, data: np.ndarray) -> np.ndarray:
        return self.residuals_batch(np.asarray(model)[None], data)[0]
