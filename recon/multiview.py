"""N-view linear triangulation: the paper's Eq. 3–4 stacked over every view that sees a point.

Eq. 3 ``z (u, v, 1)ᵀ = M (X, Y, Z, 1)ᵀ`` gives per view the two rows
``(u m3 − m1)·X = m14 − u m34`` and ``(v m3 − m2)·X = m24 − v m34`` (Eq. 4); with V views a point
has 2V such rows, solved in least squares. :func:`quadavoid.recon.pose.triangulate_linear` is the
two-view case; here the views of a batch of points are padded to a common V with a mask.
"""

from __future__ import annotations

import numpy as np


def triangulate_multiview(
    M: np.ndarray, pixels: np.ndarray, mask: np.ndarray | None = None
) -> np.ndarray:
    """Points (P, 3) from their projections in up to V views each (Eq. 3–4 stacked).

    Args:
        M: (P, V, 3, 4) projection matrices K[R|t] (world to pixels) of each point's views.
        pixels: (P, V, 2) undistorted pixels of the point in those views.
        mask: (P, V) bool, which views are real (padding rows are ignored); all if None.
    Returns:
        (P, 3) world points; NaN where fewer than two views or the rays are parallel.
    """
    M = np.asarray(M, dtype=np.float64)
    x = np.asarray(pixels, dtype=np.float64)
    if M.ndim != 4 or M.shape[-2:] != (3, 4) or x.shape != (*M.shape[:2], 2):
        raise ValueError(f"need M (P, V, 3, 4) and pixels (P, V, 2), got {M.shape}, {x.shape}")
    w = np.ones(M.shape[:2]) if mask is None else np.asarray(mask, dtype=np.float64)
    # (P, V, 2, 4) rows [u m3 − m1 ; v m3 − m2] (Eq. 4), zero for padded views
    A4 = (x[..., :, None] * M[..., 2:3, :] - M[..., :2, :]) * w[..., None, None]
    A = A4[..., :3].reshape(len(M), -1, 3)  # (P, 2V, 3)
    b = -A4[..., 3].reshape(len(M), -1)  # (P, 2V)
    AtA = np.swapaxes(A, -1, -2) @ A  # (P, 3, 3)
    Atb = np.einsum("pki,pk->pi", A, b)  # (P, 3)
    det = np.linalg.det(AtA)
    scale = np.einsum("...ii->...", AtA) ** 3
    ok = (np.abs(det) > 1e-14 * np.maximum(scale, 1e-300)) & (w.sum(1) >= 2)
    AtA = np.where(ok[:, None, None], AtA, np.eye(3))
    X = np.linalg.solve(AtA, Atb[..., None])[..., 0]
    return np.where(ok[:, None], X, np.nan)


def max_triangulation_angle(
    centres: np.ndarray, points: np.ndarray, mask: np.ndarray | None = None
) -> np.ndarray:
    """Largest angle (rad) at each point between the rays to any two of its cameras.

    Args:
        centres: (P, V, 3) camera centres of each point's views (world).
        points: (P, 3) world points.
        mask: (P, V) bool real views.
    Returns:
        (P,) angles; 0 where fewer than two views.
    """
    rays = centres - points[:, None, :]  # (P, V, 3)
    rays = rays / np.maximum(np.linalg.norm(rays, axis=-1, keepdims=True), 1e-300)
    cos = np.einsum("pvi,pwi->pvw", rays, rays)  # (P, V, V)
    if mask is not None:
        m = np.asarray(mask, bool)
        cos = np.where(m[:, :, None] & m[:, None, :], cos, 1.0)
    return np.arccos(np.clip(cos.min(axis=(1, 2)), -1.0, 1.0))
