"""The project's coordinate frames, written once (see DESIGN.md, "Conventions").

* Earth/base frame E: x, y horizontal, z up. Body frame B: x, y along the arms, z up.
* Attitude ``R(φ, θ, ψ) = Rz(ψ)·Ry(θ)·Rx(φ)`` maps body to earth (φ roll, θ pitch, ψ yaw;
  the paper's text calls them "yaw, pitch, roll", erratum 3: we follow its Eq. 7 and Eq. 9).
* Camera frame C (OpenCV): x right, y down, z along the optical axis. The fixed mount of Eq. 6,
  ``R(−π/2, 0, −π/4)``, maps C to B: the optical axis points between two arms, 45° from each,
  level with the rotor plane; image "down" is body −z.

Every function takes a leading batch axis: angles of shape (..., ) give rotations (..., 3, 3).
"""

from __future__ import annotations

import math

import numpy as np


def rotation_from_euler(
    phi: np.ndarray | float, theta: np.ndarray | float, psi: np.ndarray | float
) -> np.ndarray:
    """``R(φ, θ, ψ) = Rz(ψ)·Ry(θ)·Rx(φ)``, body to earth. Broadcasts; returns (..., 3, 3)."""
    phi, theta, psi = np.broadcast_arrays(
        *(np.asarray(a, dtype=np.float64) for a in (phi, theta, psi))
    )
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    R = np.empty((*phi.shape, 3, 3))
    R[..., 0, 0] = cp * ct
    R[..., 0, 1] = cp * st * sf - sp * cf
    R[..., 0, 2] = cp * st * cf + sp * sf
    R[..., 1, 0] = sp * ct
    R[..., 1, 1] = sp * st * sf + cp * cf
    R[..., 1, 2] = sp * st * cf - cp * sf
    R[..., 2, 0] = -st
    R[..., 2, 1] = ct * sf
    R[..., 2, 2] = ct * cf
    return R


# Eq. 6's fixed mount R(−π/2, 0, −π/4) as (φ, θ, ψ): the only place the mount angles appear.
MOUNT_EULER_RAD = (-0.5 * math.pi, 0.0, -0.25 * math.pi)
# Camera (OpenCV) axes in the body frame.
R_BODY_FROM_CAM = rotation_from_euler(*MOUNT_EULER_RAD)
# Yaw of the optical axis in the body frame: the camera looks this far left of body x (+45°).
# A level vehicle with yaw ψ looks along the heading ψ + OPTICAL_AXIS_YAW_RAD. Derived from the
# mount, so the jitted kernels (which import it as a constant) cannot disagree with it.
OPTICAL_AXIS_YAW_RAD = math.atan2(R_BODY_FROM_CAM[1, 2], R_BODY_FROM_CAM[0, 2])


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles to [−π, π) (the short way round); broadcasts, returns a float for a float."""
    w = np.mod(np.asarray(a, dtype=np.float64) + np.pi, 2.0 * np.pi) - np.pi
    return float(w) if np.ndim(w) == 0 else w


def heading_from_yaw(psi: np.ndarray | float) -> np.ndarray | float:
    """Horizontal direction of the optical axis (rad, earth frame) of a level body with yaw ψ."""
    return wrap_angle(np.asarray(psi, dtype=np.float64) + OPTICAL_AXIS_YAW_RAD)


def yaw_from_heading(heading: np.ndarray | float) -> np.ndarray | float:
    """The body yaw ψ that points the optical axis along ``heading`` (inverse of
    :func:`heading_from_yaw`)."""
    return wrap_angle(np.asarray(heading, dtype=np.float64) - OPTICAL_AXIS_YAW_RAD)


def world_from_cam(T_world_from_body: np.ndarray) -> np.ndarray:
    """``T_world_from_cam`` (..., 4, 4) of the mounted camera given ``T_world_from_body``
    (..., 4, 4). The camera sits at the body origin (Eq. 6 adds only the body position)."""
    T = np.array(T_world_from_body, dtype=np.float64, copy=True)
    T[..., :3, :3] = T[..., :3, :3] @ R_BODY_FROM_CAM
    return T


def base_from_cam(attitude: np.ndarray) -> np.ndarray:
    """Eq. 6's rotation ``R_base_from_cam = R(φ, θ, ψ) · R(−π/2, 0, −π/4)``.

    Args:
        attitude: (..., 3) [φ roll, θ pitch, ψ yaw] of the body, radians.
    Returns:
        (..., 3, 3) rotations taking camera (OpenCV) vectors to the base (earth) frame.
    """
    att = np.asarray(attitude, dtype=np.float64)
    if att.shape[-1:] != (3,):
        raise ValueError(f"attitude must be (..., 3) [phi, theta, psi], got {att.shape}")
    return rotation_from_euler(att[..., 0], att[..., 1], att[..., 2]) @ R_BODY_FROM_CAM


def points_in_base_from_cam(
    points_in_cam: np.ndarray, attitude: np.ndarray, position: np.ndarray
) -> np.ndarray:
    """Eq. 6: [X, Y, Z]ᵀ = R(φ, θ, ψ) · R(−π/2, 0, −π/4) · [x_w, y_w, z_w]ᵀ + [x_b, y_b, z_b]ᵀ.

    Args:
        points_in_cam: (N, 3) points in camera 1's frame (the reconstruction's "world"), metres.
        attitude: (3,) [φ roll, θ pitch, ψ yaw] of the body at image 1, radians.
        position: (3,) body position in the base (earth) frame, metres.
    Returns:
        (N, 3) points in the base frame.
    """
    pts = np.asarray(points_in_cam, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points_in_cam must be (N, 3), got {pts.shape}")
    pos = np.asarray(position, dtype=np.float64)
    if pos.shape != (3,):
        raise ValueError(f"position must be (3,), got {pos.shape}")
    return pts @ base_from_cam(attitude).T + pos


def pose_matrix(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Stack rotations (..., 3, 3) and translations (..., 3) into homogeneous (..., 4, 4)."""
    R = np.asarray(R, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    T = np.zeros((*R.shape[:-2], 4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def invert_pose(T: np.ndarray) -> np.ndarray:
    """Inverse of rigid transforms (..., 4, 4) without a general matrix inverse."""
    R = T[..., :3, :3]
    t = T[..., :3, 3]
    Rt = np.swapaxes(R, -1, -2)
    return pose_matrix(Rt, -np.einsum("...ij,...j->...i", Rt, t))


def look_at(centre: np.ndarray, target: np.ndarray, up: np.ndarray = (0.0, 0.0, 1.0)) -> np.ndarray:
    """``T_world_from_cam`` (4, 4) of a camera at ``centre`` looking at ``target``.

    The camera frame is the optical one (x right, y down, z forward); ``up`` (world) is the
    direction that appears up in the image. Raises ValueError when the view is along ``up``.
    """
    c = np.asarray(centre, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - c
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    nx = np.linalg.norm(x)
    if nx < 1e-9:
        raise ValueError("look_at: the viewing direction is parallel to up")
    x /= nx
    y = np.cross(z, x)
    return pose_matrix(np.column_stack([x, y, z]), c)
