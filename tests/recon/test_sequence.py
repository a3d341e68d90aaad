"""Pair selection, features reused along a sequence, scale and Eq. 6 in the sequence report."""

from __future__ import annotations

import numpy as np
import pytest

from quadavoid.recon import ReconstructionError
from quadavoid.recon.export import write_colmap_text
from quadavoid.recon.sequence import frame_pairs, reconstruct_sequence


def test_frame_pairs():
    assert frame_pairs(5) == [(0, 1), (1, 2), (2, 3), (3, 4)]
    assert frame_pairs(7, step=3) == [(0, 3), (3, 6)]
    assert frame_pairs(3, all_pairs=True) == [(0, 1), (0, 2), (1, 2)]
    assert frame_pairs(3, pairs=((0, 2),)) == [(0, 2)]
    for kwargs, msg in (
        ({"num_frames": 3, "pairs": ((0, 3),)}, r"pairs: \(0, 3\) is not two frames of 0..2"),
        ({"num_frames": 1}, "at least 2 frames"),
        ({"num_frames": 3, "step": 5}, "step 5 leaves fewer than 2 of 3 frames"),
        ({"num_frames": 3, "step": 0}, "step must be >= 1"),
    ):
        with pytest.raises(ReconstructionError, match=msg):
            frame_pairs(**kwargs)


def test_eq6_on_reconstructed_points(scene_factory):
    from quadavoid.frames import points_in_base_from_cam
    from quadavoid.recon import estimate_two_view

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

    with pytest.raises(ReconstructionError, match="baseline_m must be a positive"):
        reconstruct_sequence(no_images, [], s.camera, [(0, 1)], baseline_m=0.0)
    with pytest.raises(ReconstructionError, match="give both"):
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
