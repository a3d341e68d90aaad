"""Trajectory metrics and TUM files against evo (an independent implementation)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from quadavoid.recon.sequence_metrics import relative_pose_error, trajectory_metrics, umeyama
from quadavoid.recon.trajectory_io import read_tum, tum_text, write_tum


def _trajectory(n=40, seed=0):
    rng = np.random.default_rng(seed)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.from_rotvec(np.cumsum(rng.normal(0, 0.05, (n, 3)), 0)).as_matrix()
    T[:, :3, 3] = np.cumsum(rng.normal([0.5, 0, 0], 0.1, (n, 3)), 0)
    return T


def test_umeyama_recovers_a_similarity_exactly():
    rng = np.random.default_rng(1)
    src = rng.normal(size=(30, 3))
    R = Rotation.from_rotvec([0.3, -0.2, 1.1]).as_matrix()
    dst = 2.5 * src @ R.T + [1.0, -2.0, 0.5]
    sim = umeyama(src, dst)
    assert np.isclose(sim.scale, 2.5) and np.allclose(sim.R, R) and np.allclose(sim.t, [1, -2, 0.5])


def test_umeyama_agrees_with_evo():
    geometry = pytest.importorskip("evo.core.geometry")
    rng = np.random.default_rng(2)
    src = rng.normal(size=(50, 3))
    dst = 0.7 * src @ Rotation.from_rotvec([0.1, 0.2, 0.3]).as_matrix().T + rng.normal(
        0, 0.05, (50, 3)
    )
    for with_scale in (True, False):
        R, t, s = geometry.umeyama_alignment(src.T, dst.T, with_scale)
        ours = umeyama(src, dst, with_scale)
        assert np.allclose(ours.R, R) and np.allclose(ours.t, t) and np.isclose(ours.scale, s)


def test_ate_and_rpe_agree_with_evo():
    pytest.importorskip("evo")
    from evo.core import metrics
    from evo.core.trajectory import PoseTrajectory3D

    gt = _trajectory()
    noise = _trajectory(seed=5)
    est = gt.copy()
    est[:, :3, 3] = 1.3 * (gt[:, :3, 3] + 0.02 * noise[:, :3, 3])  # scaled and perturbed
    est[:, :3, :3] = noise[:, :3, :3] @ gt[:, :3, :3] * 0 + est[:, :3, :3]
    m = trajectory_metrics(est, gt, rpe_delta=5)
    ts = np.arange(len(gt), dtype=float)
    ref = PoseTrajectory3D(poses_se3=list(gt), timestamps=ts)
    traj = PoseTrajectory3D(poses_se3=list(est), timestamps=ts)
    traj.align(ref, correct_scale=True)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref, traj))
    assert np.isclose(m["ate_rmse_m"], ape.get_statistic(metrics.StatisticsType.rmse))
    # RPE translation: evo's per-pair errors, our sum over the distance travelled
    ref2 = PoseTrajectory3D(poses_se3=list(gt), timestamps=ts)
    est2 = PoseTrajectory3D(poses_se3=list(est), timestamps=ts)
    rpe = metrics.RPE(metrics.PoseRelation.translation_part, delta=5, all_pairs=True)
    rpe.process_data((ref2, est2))
    dist = [np.linalg.norm((np.linalg.inv(gt[k]) @ gt[k + 5])[:3, 3]) for k in range(len(gt) - 5)]
    ours = relative_pose_error(est, gt, 5)
    assert np.isclose(ours["rpe_trans_pct"], 100 * rpe.error.sum() / np.sum(dist))


def test_scale_drift_of_a_growing_scale():
    gt = _trajectory(n=40)
    est = gt.copy()
    c = gt[:, :3, 3]
    steps = np.diff(c, axis=0) * np.linspace(1.0, 1.2, len(c) - 1)[:, None]
    est[:, :3, 3] = np.vstack([c[:1], c[:1] + np.cumsum(steps, axis=0)])
    m = trajectory_metrics(est, gt)
    assert 14.0 < m["scale_drift_pct"] < 20.0  # local scale 1.0 → 1.2 from end to end
    assert trajectory_metrics(gt, gt)["scale_drift_pct"] == pytest.approx(0.0, abs=1e-9)


def test_tum_round_trip_and_evo_reads_it(tmp_path):
    T = _trajectory(n=10)
    ts = np.linspace(0, 1, 10)
    p = write_tum(tmp_path / "t.tum", ts, T, force=False)
    ts2, T2 = read_tum(p)
    assert np.allclose(ts2, ts) and np.allclose(T2, T, atol=1e-9)
    file_interface = pytest.importorskip("evo.tools.file_interface")
    traj = file_interface.read_tum_trajectory_file(str(p))
    assert np.allclose(traj.positions_xyz, T[:, :3, 3])
    assert np.allclose(np.stack(traj.poses_se3), T, atol=1e-9)
    assert tum_text(ts, T).splitlines()[0].startswith("#")
