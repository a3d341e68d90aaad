"""Pair selection, features reused along a sequence, scale and Eq. 6 in the sequence report."""

from __future__ import annotations

import numpy as np
import pytest

from quadavoid.calib import Camera
from quadavoid.recon import ReconstructionError
from quadavoid.recon.export import write_colmap_text
from quadavoid.recon.sequence import pairs_from_spec, reconstruct_sequence


def test_pairs_from_spec():
    assert pairs_from_spec("consecutive", 5) == [(0, 1), (1, 2), (2, 3), (3, 4)]
    assert pairs_from_spec("consecutive", 7, step=3) == [(0, 3), (3, 6)]
    assert pairs_from_spec("all", 3) == [(0, 1), (0, 2), (1, 2)]
    assert pairs_from_spec("2:0", 3) == [(2, 0)]
    for spec, n, step, msg in (
        ("1:1", 3, 1, "not two different"),
        ("0:3", 3, 1, "not two different"),
        ("every", 3, 1, "must be"),
        ("consecutive", 1, 1, "at least 2"),
        ("consecutive", 3, 5, "fewer than 2"),
        ("consecutive", 3, 0, ">= 1"),
    ):
        with pytest.raises(ReconstructionError, match=msg):
            pairs_from_spec(spec, n, step)


def _textured_world(seed=0):
    """Images of a random-dot plane pair rendered by homographies: cheap, exact, textured."""
    import cv2

    rng = np.random.default_rng(seed)
    base = cv2.GaussianBlur(
        cv2.resize(rng.integers(0, 255, (60, 80), np.uint8), (640, 480)), (0, 0), 1.2
    )
    return base


def test_features_computed_once_per_frame_and_scale(monkeypatch):
    import quadavoid.recon.sequence as seq_mod

    calls = []
    real = seq_mod.extract_features

    def counting(img, opts=None):
        calls.append(int(img[0, 0]))
        return real(img, opts)

    monkeypatch.setattr(seq_mod, "extract_features", counting)
    img = _textured_world()
    frames = [img, np.roll(img, 4, axis=1), np.roll(img, 8, axis=1)]
    for k, f in enumerate(frames):
        f[0, 0] = k  # a tag to count which frame was processed
    cam = Camera(np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]]), np.zeros(0), 640, 480)
    poses = np.tile(np.eye(4), (3, 1, 1))
    poses[:, 0, 3] = [0.0, 0.2, 0.4]
    rep = reconstruct_sequence(
        lambda i: frames[i],
        ["a", "b", "c"],
        cam,
        pairs_from_spec("consecutive", 3),
        T_world_from_cam=poses,
    )
    assert sorted(calls) == [0, 1, 2]  # frame 1 serves both pairs, extracted once
    assert [p.scale_m for p in rep.pairs] == [pytest.approx(0.2)] * 2
    assert all(p.scale_source == "ground truth" for p in rep.pairs)
    doc = rep.to_dict()
    assert doc["summary"]["pairs_ok"] + doc["summary"]["pairs_failed"] == 2


def test_eq6_on_reconstructed_points(scene_factory):
    from quadavoid.recon import estimate_two_view
    from quadavoid.frames import points_in_base_from_cam

    s = scene_factory(n=200, noise_px=0.2)
    r = estimate_two_view(s.pixels1, s.pixels2, s.camera)
    X = r.points_in_cam1 * np.linalg.norm(s.t)  # metric with the true baseline
    base = points_in_base_from_cam(X, np.radians([0, 0, 45]), np.array([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(base[:, 1] - 2.0, X[:, 2], atol=1e-9)  # yaw 45°: axis -> +y
    np.testing.assert_allclose(base[:, 2] - 3.0, -X[:, 1], atol=1e-9)  # image down -> −z


def test_sequence_rejects_bad_scale_and_half_a_pose(scene_factory):
    s = scene_factory(n=20)

    def no_images(i):
        raise AssertionError("must fail before reading images")

    with pytest.raises(ReconstructionError, match="--baseline"):
        reconstruct_sequence(no_images, [], s.camera, [(0, 1)], baseline_m=0.0)
    with pytest.raises(ReconstructionError, match="both"):
        reconstruct_sequence(no_images, [], s.camera, [(0, 1)], attitude=np.zeros(3))


def test_colmap_text_model_opens_in_pycolmap(scene_factory, tmp_path):
    pycolmap = pytest.importorskip("pycolmap")
    s = scene_factory(n=50)
    colors = np.full((50, 3), 128, np.uint8)
    write_colmap_text(
        tmp_path,
        s.camera,
        ("a.png", "b.png"),
        s.R,
        s.t,
        s.points_in_cam1,
        s.pixels1,
        s.pixels2,
        colors,
        force=False,
    )
    rec = pycolmap.Reconstruction(str(tmp_path))
    assert rec.num_images() == 2 and rec.num_points3D() == 50
    # exact geometry: COLMAP's own reprojection of our model is exact (pixel conventions agree)
    assert rec.compute_mean_reprojection_error() < 1e-6
    img2 = next(im for im in rec.images.values() if im.name == "b.png")
    np.testing.assert_allclose(img2.cam_from_world().rotation.matrix(), s.R, atol=1e-9)
