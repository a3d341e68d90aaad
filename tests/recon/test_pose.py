"""Pose from E (four candidates, det +1), Eq. 3–4 triangulation, nonlinear refinement."""

from __future__ import annotations

import cv2
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from quadavoid.recon.epipolar import essential_from_pose, skew
from quadavoid.recon.metrics import rotation_error_deg, translation_direction_error_deg
from quadavoid.recon.pose import (
    motions_from_essential,
    pose_from_essential,
    projection_from_KRt,
    ray_angles,
    refine_relative_pose,
    triangulate_linear,
)

# The paper's Eq. 5 "rotation" and translation.
R_EQ5 = np.array([[0.9804, -0.0036, 0.1470], [0.0011, 0.9999, 0.0131], [0.1471, 0.0126, -0.9803]])
T_EQ5 = np.array([-0.1067, -0.0080, 0.9943])


def test_paper_eq5_is_a_reflection_and_ours_never_is():
    # Erratum 2: det(R) ≈ −0.98, so Eq. 5 is not a rotation.
    assert np.linalg.det(R_EQ5) < -0.98 + 0.01
    # The essential matrix built from it still decomposes into four proper rotations.
    R4, t4 = motions_from_essential(skew(T_EQ5) @ R_EQ5)
    np.testing.assert_allclose(np.linalg.det(R4), 1.0, atol=1e-12)
    np.testing.assert_allclose(
        R4 @ R4.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R4.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.norm(t4, axis=1), 1.0, atol=1e-12)


def test_four_candidates_contain_the_truth_and_cheirality_picks_it(scene_factory):
    s = scene_factory(n=100)
    t_unit = s.t / np.linalg.norm(s.t)
    E = essential_from_pose(s.R, t_unit)
    for sign in (1.0, -1.0):  # E is defined up to sign; both must work
        R4, t4 = motions_from_essential(sign * E)
        err = [
            rotation_error_deg(R, s.R) + translation_direction_error_deg(t, t_unit)
            for R, t in zip(R4, t4, strict=False)
        ]
        assert min(err) < 1e-6
        choice = pose_from_essential(sign * E, s.camera.K, s.pixels1, s.pixels2)
        np.testing.assert_allclose(choice.R, s.R, atol=1e-12)
        np.testing.assert_allclose(choice.t, t_unit, atol=1e-12)
        assert choice.in_front.all()
        assert sorted(choice.candidate_counts)[-2] < 100  # the others are clearly worse


def test_triangulation_noise_free_round_trip(scene_factory):
    s = scene_factory(n=200)
    K = s.camera.K
    M1 = projection_from_KRt(K, np.eye(3), np.zeros(3))
    M2 = projection_from_KRt(K, s.R, s.t)
    X = triangulate_linear(M1, M2, s.pixels1, s.pixels2)
    np.testing.assert_allclose(X, s.points_in_cam1, rtol=1e-9, atol=1e-9)


def test_triangulation_agrees_with_opencv(scene_factory):
    s = scene_factory(n=300, noise_px=0.5, seed=3)
    K = s.camera.K
    M1 = projection_from_KRt(K, np.eye(3), np.zeros(3))
    M2 = projection_from_KRt(K, s.R, s.t)
    X = triangulate_linear(M1, M2, s.pixels1, s.pixels2)
    Xh = cv2.triangulatePoints(M1, M2, s.pixels1.T, s.pixels2.T)  # homogeneous DLT (H&Z §12.2)
    X_cv = (Xh[:3] / Xh[3]).T
    # Eq. 4 (inhomogeneous) and OpenCV's homogeneous DLT minimise slightly different algebraic
    # errors; with 0.5 px noise they agree to a small fraction of the depth, except for the
    # few points seen under a tiny ray angle, where any linear method is ill-conditioned.
    rel = np.linalg.norm(X - X_cv, axis=1) / np.linalg.norm(X_cv, axis=1)
    assert np.median(rel) < 1e-3
    assert np.percentile(rel, 90) < 3e-2

    def reproj_rms(P):
        e = [
            cv2.projectPoints(P @ R.T + t, np.zeros(3), np.zeros(3), K, None)[0].reshape(-1, 2) - x
            for R, t, x in ((np.eye(3), np.zeros(3), s.pixels1), (s.R, s.t, s.pixels2))
        ]
        return np.sqrt(np.mean(np.concatenate(e) ** 2))

    assert reproj_rms(X) < 1.05 * reproj_rms(X_cv)  # as good a fit as OpenCV's


def test_ray_angles_are_the_parallax_at_the_true_point(scene_factory):
    # Noise-free rays meet at the point: their angle is the angle the two camera centres
    # subtend there, computed here from the points and centres alone.
    s = scene_factory(n=100, seed=5)
    X = s.points_in_cam1
    c2 = -s.R.T @ s.t
    a, b = X, X - c2
    cos = (a * b).sum(1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    np.testing.assert_allclose(
        ray_angles(s.camera.K, s.R, s.pixels1, s.pixels2), np.arccos(cos), atol=1e-9
    )
    # Camera 2 only turned: its rays are camera 1's, turned, and show no parallax.
    Kx = np.c_[s.pixels1, np.ones(100)] @ np.linalg.inv(s.camera.K).T @ s.R.T @ s.camera.K.T
    turned = Kx[:, :2] / Kx[:, 2:]
    np.testing.assert_allclose(ray_angles(s.camera.K, s.R, s.pixels1, turned), 0.0, atol=1e-6)


def test_triangulation_batches_over_candidates(scene_factory):
    s = scene_factory(n=50)
    K = s.camera.K
    R4, t4 = motions_from_essential(essential_from_pose(s.R, s.t))
    M1 = np.broadcast_to(projection_from_KRt(K, np.eye(3), np.zeros(3)), (4, 3, 4))
    X = triangulate_linear(M1, projection_from_KRt(K, R4, t4), s.pixels1, s.pixels2)
    assert X.shape == (4, 50, 3)
    one = triangulate_linear(M1[2], projection_from_KRt(K, R4[2], t4[2]), s.pixels1, s.pixels2)
    np.testing.assert_allclose(X[2], one, atol=1e-12)


def test_refinement_reduces_error(scene_factory):
    s = scene_factory(n=400, noise_px=1.0, seed=6)
    cam = s.camera
    n1, n2 = cam.normalized_from_pixels(s.pixels1), cam.normalized_from_pixels(s.pixels2)
    t_unit = s.t / np.linalg.norm(s.t)
    # start from a perturbed pose: 0.5° rotation, 3° translation-direction error
    R0 = cv2.Rodrigues(np.array([0.006, -0.004, 0.003]))[0] @ s.R
    t0 = t_unit + np.array([0.05, 0.0, -0.01])
    R, t, rms = refine_relative_pose(R0, t0, n1, n2, cam.fx)
    assert rotation_error_deg(R, s.R) < 0.02
    assert translation_direction_error_deg(t, t_unit) < 0.5
    assert abs(np.linalg.det(R) - 1) < 1e-12 and abs(np.linalg.norm(t) - 1) < 1e-12
    assert 0.5 < rms < 1.0  # Sampson RMS ~ σ = 1 px per coordinate, shared by two images


@settings(max_examples=60, deadline=None)
@given(
    w=st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
    t=st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).filter(
        lambda v: np.linalg.norm(v) > 1e-3
    ),
    sign=st.sampled_from([1.0, -1.0]),
)
def test_decomposition_property_det_plus_one_and_truth_among_candidates(w, t, sign):
    from quadavoid.recon.pose import rotation_from_vector

    R = rotation_from_vector(np.asarray(w))
    t_unit = np.asarray(t) / np.linalg.norm(t)
    R4, t4 = motions_from_essential(sign * essential_from_pose(R, t_unit))
    np.testing.assert_allclose(np.linalg.det(R4), 1.0, atol=1e-9)
    best = min(
        np.abs(Rc - R).max() + np.abs(tc - t_unit).max() for Rc, tc in zip(R4, t4, strict=True)
    )
    assert best < 1e-8
