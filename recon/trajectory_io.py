"""Trajectories in the TUM RGB-D format (Sturm et al. 2012), which ``evo`` reads.

One line per pose: ``timestamp tx ty tz qx qy qz qw``, the pose camera-to-world
(``T_world_from_cam``: t is the camera centre in the world, q the rotation world_from_cam,
Hamilton, scalar last).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from quadavoid.fileio import write_text_atomic


def tum_text(timestamps: np.ndarray, T_world_from_cam: np.ndarray) -> str:
    """TUM lines of poses (N, 4, 4) at timestamps (N,) seconds."""
    ts = np.asarray(timestamps, dtype=np.float64)
    T = np.asarray(T_world_from_cam, dtype=np.float64)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or ts.shape != (len(T),):
        raise ValueError(f"need timestamps (N,) and poses (N, 4, 4), got {ts.shape}, {T.shape}")
    q = Rotation.from_matrix(T[:, :3, :3]).as_quat()  # (N, 4) x y z w
    lines = ["# timestamp tx ty tz qx qy qz qw (camera-to-world)"]
    for k in range(len(T)):
        vals = (*T[k, :3, 3], *q[k])
        lines.append(f"{ts[k]:.9f} " + " ".join(f"{v:.12g}" for v in vals))
    return "\n".join(lines) + "\n"


def write_tum(
    path: str | os.PathLike[str],
    timestamps: np.ndarray,
    T_world_from_cam: np.ndarray,
    *,
    force: bool,
) -> Path:
    """Write a TUM trajectory file atomically."""
    return write_text_atomic(path, tum_text(timestamps, T_world_from_cam), force=force)


def read_tum(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """(timestamps (N,), T_world_from_cam (N, 4, 4)) of a TUM file."""
    rows = np.loadtxt(path, comments="#", ndmin=2)
    if rows.shape[1] != 8:
        raise ValueError(f"{path}: TUM lines have 8 columns, found {rows.shape[1]}")
    T = np.tile(np.eye(4), (len(rows), 1, 1))
    T[:, :3, :3] = Rotation.from_quat(rows[:, 4:8]).as_matrix()
    T[:, :3, 3] = rows[:, 1:4]
    return rows[:, 0], T
