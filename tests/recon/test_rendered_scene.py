"""The pipeline on a scene from the project's own renderer (datasets.synthesize): real SIFT on
rendered textures, exact poses and exact per-pixel depth."""

from __future__ import annotations

import numpy as np
import pytest

from quadavoid import datasets
from quadavoid.recon import reconstruct_sequence
from quadavoid.recon.metrics import rotation_error_deg, translation_direction_error_deg


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    folder = tmp_path_factory.mktemp("render") / "demo"
    datasets.synthesize(datasets.load_world("demo"), folder)
    return datasets.load_scene(folder)


def test_features_computed_once_per_frame_and_truth_scale(short_demo, monkeypatch):
    import quadavoid.recon.sequence as seq_mod

    sc = datasets.load_scene(short_demo)
    calls = []
    real = seq_mod.extract_features

    def counting(img, opts=None):
        calls.append(img)
        return real(img, opts)

    monkeypatch.setattr(seq_mod, "extract_features", counting)
    rep = reconstruct_sequence(
        sc.image, sc.names, sc.camera, [(0, 1), (1, 2)], T_world_from_cam=sc.poses
    )
    assert len(calls) == 3  # frame 1 serves both pairs, extracted once
    for p in rep.pairs:
        # the truth, from the renderer's poses: camera-centre distance and T_cam2_from_cam1
        Ti, Tj = sc.poses[p.i], sc.poses[p.j]
        assert p.scale_m == pytest.approx(np.linalg.norm(Tj[:3, 3] - Ti[:3, 3]), rel=1e-12)
        assert p.scale_source == "ground truth"
        T_rel = np.linalg.inv(Tj) @ Ti
        assert p.result.ok, p.result.reason
        assert rotation_error_deg(p.result.R_cam2_from_cam1, T_rel[:3, :3]) < 0.1
        assert translation_direction_error_deg(p.result.t_cam2_from_cam1, T_rel[:3, 3]) < 2.0


@pytest.mark.slow
def test_rendered_demo_scene_pose_and_depth(rendered):
    sc = rendered
    pairs = [(i, i + 1) for i in range(0, len(sc) - 1, 3)]  # 13 pairs along the path
    rep = reconstruct_sequence(sc.image, sc.names, sc.camera, pairs, T_world_from_cam=sc.poses)
    ok = [p for p in rep.pairs if p.result.has_pose]  # ok, or uncertain (a weaker geometry)
    # one pair looks at a textureless obstacle face from close by: no matches, reported failed
    assert len(ok) >= len(pairs) - 1
    assert all(p.result.reason.startswith("too few") for p in rep.pairs if not p.result.has_pose)
    assert sum(p.result.ok for p in rep.pairs) >= len(pairs) // 2  # most are certain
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
