"""Per-camera uncertainty of a finished sequence model, from its bundle adjustment.

pycolmap's ``estimate_ba_covariance`` inverts the Schur complement of the BA's Gauss–Newton
Hessian (JᵀJ, reprojection residuals in px, unit weights) for the camera poses. Here the
problem is rebuilt over every registered image with a plain (non-robust) loss and the gauge
fixed as COLMAP does for two cameras (``TWO_CAMS_FROM_WORLD``: the first camera's pose and the
second one's distance to it, i.e. the model's origin, orientation and scale), so each
covariance is relative to the first frame and in the model's metric units. JᵀJ assumes
1 px noise; it is scaled by σ² = SSR / (2·observations − parameters), the residual variance.

Frames and perturbations: pycolmap's pose tangent space is ``[δ_q, δ_t]`` of
``cam_from_world``, the rotation on Ceres' quaternion manifold (``q_true = [cos|δ_q|,
sin|δ_q| δ_q/|δ_q|] ⊗ q``, so δ_q is half the rotation vector: ``R_true = Exp(δ_R) · R`` with
δ_R = 2 δ_q on the camera's axes) and ``t_true = t + δ_t``. The camera centre c = −Rᵀt in
the world (the first camera's frame) moves by ``dc = −Rᵀ[t]× δ_R − Rᵀ δ_t``, which gives
the 3×3 position covariance in the world frame; the rotation covariance stays on the camera's
axes.

Not to be trusted: when the gauge cameras are nearly coincident (scale ill-defined), on
segments with very few points, or where BA converged to a wrong model — the covariance is
first-order around the solution it is given.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class CameraCovariance:
    """One registered frame's pose uncertainty (world = the model's first camera)."""

    frame: int
    position_cov_m2: np.ndarray  # (3, 3) camera centre, world axes, model units² (m² if metric)
    rotation_cov_deg2: np.ndarray  # (3, 3) δ_R of cam_from_world, camera axes, °²

    @property
    def position_sigma_m(self) -> float:
        """√trace: RMS distance of the true centre from the estimate."""
        return float(np.sqrt(max(np.trace(self.position_cov_m2), 0.0)))

    @property
    def rotation_sigma_deg(self) -> float:
        """√trace: RMS rotation-error angle."""
        return float(np.sqrt(max(np.trace(self.rotation_cov_deg2), 0.0)))

    def to_dict(self) -> dict[str, Any]:
        return {
            "frame": self.frame,
            "position_sigma_m": self.position_sigma_m,
            "rotation_sigma_deg": self.rotation_sigma_deg,
            "position_cov_m2": self.position_cov_m2.tolist(),
            "rotation_cov_deg2": self.rotation_cov_deg2.tolist(),
        }


@dataclass(frozen=True)
class ModelCovariance:
    cameras: list[CameraCovariance]
    residual_sigma_px: float  # σ of the reprojection residuals (from the BA's SSR)
    gauge: str  # what was held fixed
    error: str = ""  # why no covariance could be computed ("" if it could)

    def to_dict(self) -> dict[str, Any]:
        return {
            "residual_sigma_px": self.residual_sigma_px,
            "gauge": self.gauge,
            "error": self.error,
            "cameras": [c.to_dict() for c in self.cameras],
        }


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def centre_covariance(R: np.ndarray, t: np.ndarray, cov6: np.ndarray) -> np.ndarray:
    """(3, 3) covariance of c = −Rᵀt from the (6, 6) covariance of [δ_R, δ_t] (module doc)."""
    J = np.hstack([-R.T @ _skew(t), -R.T])  # (3, 6)
    return J @ cov6 @ J.T


def estimate_camera_covariances(
    reconstruction: Any, frame_of_image: dict[int, int], *, fixed_intrinsics: bool = True
) -> ModelCovariance:
    """Camera covariances of a finished ``pycolmap.Reconstruction``.

    ``frame_of_image`` maps pycolmap image ids to the frame indices reported. Never raises
    on a degenerate model: ``error`` says what went wrong and ``cameras`` is empty.
    """
    from quadavoid.deps import import_pycolmap

    pc = import_pycolmap()
    gauge = "first camera's pose and the first two cameras' distance"
    ids = sorted(i for i in reconstruction.reg_image_ids() if i in frame_of_image)
    if len(ids) < 3:
        return ModelCovariance([], 0.0, gauge, f"{len(ids)} registered images (need 3)")
    bo = pc.BundleAdjustmentOptions()
    bo.print_summary = False
    bo.refine_focal_length = not fixed_intrinsics
    bo.refine_extra_params = not fixed_intrinsics
    bo.refine_principal_point = False
    bo.ceres.loss_function_type = pc.LossFunctionType.TRIVIAL
    cfg = pc.BundleAdjustmentConfig()
    for i in ids:
        cfg.add_image(i)
    if fixed_intrinsics:
        for cid in {reconstruction.image(i).camera_id for i in ids}:
            cfg.set_constant_cam_intrinsics(cid)
    cfg.fix_gauge(pc.BundleAdjustmentGauge.TWO_CAMS_FROM_WORLD)
    adjuster = pc.create_default_ceres_bundle_adjuster(bo, cfg, reconstruction)
    # σ² from the residuals at the solution: SSR over the degrees of freedom.
    num_obs = 0
    ssr = 0.0
    for point in reconstruction.points3D.values():
        for el in point.track.elements:
            if el.image_id not in frame_of_image:
                continue
            img = reconstruction.image(el.image_id)
            cam = reconstruction.camera(img.camera_id)
            proj = cam.img_from_cam(img.cam_from_world() * point.xyz)
            if proj is None:
                continue
            d = np.asarray(proj) - np.asarray(img.points2D[el.point2D_idx].xy)
            ssr += float(d @ d)
            num_obs += 1
    dof = 2 * num_obs - 6 * len(ids) - 3 * len(reconstruction.points3D) + 7
    if dof <= 0:
        return ModelCovariance([], 0.0, gauge, f"no redundancy: {dof} degrees of freedom")
    sigma2 = ssr / dof
    co = pc.BACovarianceOptions()
    co.params = pc.BACovarianceOptionsParams.POSES
    try:
        cov = pc.estimate_ba_covariance(co, reconstruction, adjuster)
    except Exception as exc:  # pycolmap raises its own C++ exceptions on odd problems
        return ModelCovariance([], float(np.sqrt(sigma2)), gauge, f"pycolmap: {exc}")
    if cov is None:
        return ModelCovariance([], float(np.sqrt(sigma2)), gauge, "pycolmap found no covariance")
    deg2 = np.degrees(1.0) ** 2
    cams = []
    for i in ids:
        img = reconstruction.image(i)
        cw = img.cam_from_world()
        R = np.asarray(cw.rotation.matrix())
        t = np.asarray(cw.translation)
        c6 = cov.get_cam_cov_from_world(i)
        if c6 is None:  # the first camera: constant
            c6 = np.zeros((6, 6))
        c6 = np.asarray(c6, np.float64)
        if c6.shape == (5, 5):
            # The gauge's second camera: COLMAP holds its translation's largest component.
            held = 3 + int(np.argmax(np.abs(t)))
            free = [k for k in range(6) if k != held]
            full = np.zeros((6, 6))
            full[np.ix_(free, free)] = c6
            c6 = full
        elif c6.shape != (6, 6):
            return ModelCovariance([], float(np.sqrt(sigma2)), gauge, f"pose covariance {c6.shape}")
        half = np.diag([2.0, 2.0, 2.0, 1.0, 1.0, 1.0])  # δ_R = 2 δ_q (module doc)
        c6 = sigma2 * half @ (0.5 * (c6 + c6.T)) @ half
        cams.append(
            CameraCovariance(frame_of_image[i], centre_covariance(R, t, c6), c6[:3, :3] * deg2)
        )
    return ModelCovariance(cams, float(np.sqrt(sigma2)), gauge)
