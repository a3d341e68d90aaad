"""Per-camera uncertainty of the sequence model (pycolmap's BA covariance) against the true
camera poses of a rendered corridor, and its place in the outputs."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from quadavoid.recon.sfm import SequenceOptions, reconstruct_sequence_model
from quadavoid.recon.sfm_covariance import centre_covariance
from quadavoid.recon.trajectory_io import read_tum


def test_centre_covariance_is_the_first_order_spread_of_the_centre():
    # c = −Rᵀt under R → Exp(δ_R) R, t → t + δ_t: the Jacobian by central differences
    rng = np.random.default_rng(0)
    R = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix()
    t = np.array([1.0, -2.0, 0.5])
    A = rng.normal(size=(6, 6))
    cov6 = A @ A.T * 1e-4

    def centre(p):
        Rp = Rotation.from_rotvec(p[:3]).as_matrix() @ R
        return -Rp.T @ (t + p[3:])

    J = np.empty((3, 6))
    for k in range(6):
        d = np.zeros(6)
        d[k] = 1e-7
        J[:, k] = (centre(d) - centre(-d)) / 2e-7
    np.testing.assert_allclose(centre_covariance(R, t, cov6), J @ cov6 @ J.T, rtol=1e-6)


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    datasets = pytest.importorskip("quadavoid.datasets")
    folder = tmp_path_factory.mktemp("render") / "empty"
    datasets.synthesize(datasets.load_world("empty"), folder, frames=10)
    scene = datasets.load_scene(folder)
    out = tmp_path_factory.mktemp("seq") / "out"
    return scene, reconstruct_sequence_model(scene, options=SequenceOptions(out_dir=out)), out


@pytest.mark.slow
def test_camera_sigmas_cover_the_true_errors(model):
    scene, rep, _ = model
    cov = rep.covariance
    assert cov is not None and cov.error == "" and len(cov.cameras) == rep.registered
    main = rep.main
    truth = np.linalg.inv(scene.poses[main.frames[0]]) @ scene.poses[main.frames]  # world = cam 0
    pos_ratio, rot_ratio = [], []
    for k, cam in enumerate(cov.cameras):
        assert cam.frame == main.frames[k]
        if k == 0:  # the gauge: held fixed
            assert cam.position_sigma_m == 0.0 and cam.rotation_sigma_deg == 0.0
            continue
        T = main.T_world_from_cam[k]
        pos_ratio.append(np.linalg.norm(T[:3, 3] - truth[k, :3, 3]) / cam.position_sigma_m)
        d = Rotation.from_matrix(T[:3, :3].T @ truth[k, :3, :3]).as_rotvec()
        rot_ratio.append(np.degrees(np.linalg.norm(d)) / cam.rotation_sigma_deg)
        # a camera further from the gauge is less sure of where it is
        if k > 1:
            assert cam.position_sigma_m > cov.cameras[1].position_sigma_m
    # measured: position error / σ 0.7–2.4, rotation 0.4–2.0 over frames 1–9
    assert np.mean(np.array(pos_ratio) <= 3.0) >= 0.8
    assert np.mean(np.array(rot_ratio) <= 3.0) >= 0.8
    assert 0.3 < np.median(pos_ratio) < 3.0  # neither 10× too small nor 10× too large
    assert 0.3 < np.median(rot_ratio) < 3.0


@pytest.mark.slow
def test_uncertainty_in_sequence_json_and_beside_the_trajectory(model):
    _, rep, out = model
    doc = json.loads((out / "sequence.json").read_text())
    cams = doc["camera_uncertainty"]["cameras"]
    assert len(cams) == rep.registered and doc["files"]["trajectory_cov"] == "trajectory_cov.txt"
    ts, _ = read_tum(out / "trajectory.tum")
    rows = np.loadtxt(out / "trajectory_cov.txt", comments="#", ndmin=2)
    assert rows.shape == (len(ts), 15)
    np.testing.assert_allclose(rows[:, 0], ts, atol=1e-9)  # one line per pose, same order
    np.testing.assert_allclose(rows[:, 1], [c["position_sigma_m"] for c in cams], rtol=1e-5)
    # σ = √trace of the written covariance (upper triangles: xx xy xz yy yz zz)
    np.testing.assert_allclose(
        rows[:, 1] ** 2, rows[:, 3] + rows[:, 6] + rows[:, 8], rtol=1e-4, atol=1e-12
    )
