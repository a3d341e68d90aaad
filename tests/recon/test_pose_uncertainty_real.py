"""Calibration of the two-view sigmas and the status rule on real data with ground truth:
the true rotation errors of "ok" pairs against their reported sigmas, and no confident wrong
answer (benchmarks/calib_pose_uncertainty.py runs the full sets)."""

from __future__ import annotations

import numpy as np
import pytest

from quadavoid.datasets import load_scene
from quadavoid.recon import reconstruct_sequence

KITTI = "kitti_odometry_07_frames0000-0059"
TEMPLE = "middlebury_templeRing"


def _errors(folder, pairs):
    scene = load_scene(folder)
    rep = reconstruct_sequence(
        scene.image, scene.names, scene.camera, pairs, T_world_from_cam=scene.poses
    )
    out = []
    for p in rep.pairs:
        r = p.result
        if r.has_pose:  # an uncertain pose may have no covariance (rank-deficient Jacobian)
            sigma = None if r.assessment is None else r.assessment.rot_sigma_deg
            out.append((r.status, p.rot_err_deg, sigma))
    return out


@pytest.mark.slow
@pytest.mark.data
def test_sigmas_cover_the_true_rotation_errors_and_ok_is_never_far_off(dataset):
    kitti = [(i, i + g) for g in (1, 3) for i in range(0, 59 - g, 4)]  # 29 pairs
    temple = [(i, i + g) for g in (1, 3, 5) for i in range(0, 47 - g, 2)]  # 66 pairs
    rows = _errors(dataset(KITTI), kitti) + _errors(dataset(TEMPLE), temple)
    ok = [(e, s) for status, e, s in rows if status == "ok"]
    assert len(ok) >= 35  # measured 44: the KITTI pairs and templeRing's narrow ones
    err, sig = np.array(ok).T
    within1, within3 = np.mean(err <= sig), np.mean(err <= 3 * sig)
    # σ = √trace is the predicted RMS error angle: ~61–68 % within 1σ, ~100 % within 3σ
    assert 0.5 <= within1 <= 0.85, within1  # measured 0.77
    assert within3 >= 0.9, within3  # measured 1.0
    # the bar: nothing reported ok is more than 5° wrong (wide templeRing pairs are 10–50°
    # wrong when they go wrong; those must come out uncertain)
    assert err.max() < 5.0, err.max()  # measured 0.49°
    uncertain = [e for status, e, _ in rows if status == "uncertain"]
    assert max(uncertain) > 5.0  # the rule has something to catch here (measured 48°)


@pytest.mark.slow
@pytest.mark.data
def test_forward_motion_is_not_mistaken_for_a_plane(dataset):
    # KITTI's first frames: a slow car, a homography of the road and the far points explains
    # 70–85 % of the matches, yet every rotation is within 0.03° of the ground truth. Judged
    # by the H/F ratio and an absolute ray angle 7 of these 9 pairs came out uncertain; the
    # road plane's other branch, refined, fits the off-road matches far worse: all are ok.
    rows = _errors(dataset(KITTI), [(i, i + 1) for i in range(9)])
    assert [status for status, _, _ in rows] == ["ok"] * 9
    assert max(e for _, e, _ in rows) < 0.1
