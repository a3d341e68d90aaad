"""The pipeline on a scene from the project's own renderer (datasets.synthesize): real SIFT on
rendered textures, exact poses and exact per-pixel depth."""

from __future__ import annotations

import numpy as np
import pytest

from quadavoid.recon import reconstruct_sequence


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    datasets = pytest.importorskip("quadavoid.datasets")
    folder = tmp_path_factory.mktemp("render") / "demo"
    datasets.synthesize(datasets.load_world("demo"), folder)
    return datasets.load_scene(folder)


@pytest.mark.slow
def test_rendered_demo_scene_pose_and_depth(rendered):
    sc = rendered
    pairs = [(i, i + 1) for i in range(0, len(sc) - 1, 3)]  # 13 pairs along the path
    rep = reconstruct_sequence(sc.image, sc.names, sc.camera, pairs, T_world_from_cam=sc.poses)
    ok = [p for p in rep.pairs if p.result.ok]
    # one pair looks at a textureless obstacle face from close by: no matches, reported failed
    assert len(ok) >= len(pairs) - 1
    assert all(p.result.reason.startswith("too few") for p in rep.pairs if not p.result.ok)
    rot = [p.rot_err_deg for p in ok]
    trans = [p.trans_dir_err_deg for p in ok]
    assert np.median(rot) < 0.05  # measured 0.013°
    assert np.median(trans) < 0.5  # measured 0.16°
    assert max(trans) < 2.0  # measured 0.73°
    rel = []
    for p in ok:
        depth = sc.depth(p.i)
        kp = rep.features[p.i].keypoints[p.matches[p.result.point_match_index, 0]]
        z_true = depth[np.rint(kp[:, 1]).astype(int), np.rint(kp[:, 0]).astype(int)]
        near = z_true < 20 * p.scale_m  # within 20 baselines
        rel.append(np.median(np.abs(p.points_in_cam1[near, 2] - z_true[near]) / z_true[near]))
    assert np.median(rel) <= 0.02  # measured 1.15 % (nearest-pixel depth lookup included)
