"""Pose errors against ground truth (or a reference library), and their summary statistics."""

from __future__ import annotations

import numpy as np


def rotation_error_deg(R_est: np.ndarray, R_gt: np.ndarray) -> float:
    """Geodesic angle of R_estᵀ R_gt in degrees: the length of its rotation vector.

    Not ``arccos((trace − 1) / 2)``: a matrix orthonormal only to a file's printed digits
    (KITTI's poses) has a trace above 3 for small angles, which the arccos clamps to 0°.
    SciPy projects the product onto the nearest rotation first.
    """
    from scipy.spatial.transform import Rotation

    M = np.asarray(R_est, dtype=np.float64).T @ np.asarray(R_gt, dtype=np.float64)
    return float(np.degrees(Rotation.from_matrix(M).magnitude()))


def translation_direction_error_deg(t_est: np.ndarray, t_gt: np.ndarray) -> float:
    """Angle between the directions of two translations in degrees (scale-free)."""
    a = np.asarray(t_est, dtype=np.float64)
    b = np.asarray(t_gt, dtype=np.float64)
    # atan2 of |a × b| and a · b: exact at small angles, where an arccos loses its digits
    return float(np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b)))


def summarize(values: list[float] | np.ndarray) -> dict[str, float | None]:
    """Median, 90th percentile and maximum of finite values (None when there are none)."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=np.float64)
    if v.size == 0:
        return {"median": None, "p90": None, "max": None}
    return {
        "median": float(np.median(v)),
        "p90": float(np.percentile(v, 90)),
        "max": float(v.max()),
    }
