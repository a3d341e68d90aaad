"""The ground-truth loader against closed forms: the same camera rig written as a KITTI
``poses.txt`` (camera-to-world) and as a Middlebury ``*_par.txt`` (world-to-camera) must give
relative poses that map every world point's coordinates in camera i to those in camera j."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from quadavoid.datasets import DatasetError, load_scene

K = np.array([[500.0, 0.0, 32.0], [0.0, 510.0, 24.0], [0.0, 0.0, 1.0]])


def _rot(axis, deg):
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    t = np.radians(deg)
    return np.eye(3) + np.sin(t) * Kx + (1 - np.cos(t)) * Kx @ Kx


# Three cameras: orientation (camera axes in the world) and centre, in the world frame.
RIG = [
    (np.eye(3), np.zeros(3)),
    (np.eye(3), np.array([0.0, 0.0, 1.0])),  # 1 m forward along the optical axis, no rotation
    (_rot((0.2, 1.0, -0.1), 25.0), np.array([1.5, -0.3, 2.0])),
]


def _tiny_images(folder, names):
    folder.mkdir(parents=True, exist_ok=True)
    for n in names:
        cv2.imwrite(str(folder / n), np.zeros((48, 64), np.uint8))


def _kitti(tmp_path):
    root = tmp_path / "kitti"
    _tiny_images(root / "image_0", [f"{k:06d}.png" for k in range(len(RIG))])
    P0 = np.hstack([K, np.zeros((3, 1))])
    (root / "calib.txt").write_text("P0: " + " ".join(f"{v:.12e}" for v in P0.ravel()) + "\n")
    rows = [np.hstack([R, C[:, None]]).ravel() for R, C in RIG]  # camera-to-world [R | C]
    (root / "poses.txt").write_text("\n".join(" ".join(f"{v:.17g}" for v in r) for r in rows))
    return root


def _middlebury(tmp_path):
    root = tmp_path / "mb"
    names = [f"v{k:04d}.png" for k in range(len(RIG))]
    _tiny_images(root, names)
    lines = [str(len(RIG))]
    for name, (R_wc, C) in zip(names, RIG, strict=True):
        R = R_wc.T  # world-to-camera: x_cam = R x_world + t
        t = -R @ C
        nums = np.concatenate([K.ravel(), R.ravel(), t])
        lines.append(name + " " + " ".join(f"{v:.17g}" for v in nums))
    (root / "rig_par.txt").write_text("\n".join(lines) + "\n")
    return root


@pytest.mark.parametrize("make", [_kitti, _middlebury], ids=["kitti", "middlebury"])
def test_relative_pose_maps_world_points_between_cameras(make, tmp_path):
    scene = load_scene(make(tmp_path))
    assert len(scene) == 3 and scene.has_poses
    np.testing.assert_allclose(scene.camera.K, K)
    X = np.random.default_rng(0).uniform(-5, 5, (50, 3))  # world points
    for i in range(3):
        for j in range(3):
            R, t = scene.relative_pose(i, j)
            xi = (X - RIG[i][1]) @ RIG[i][0]  # R_wcᵀ (X − C): coordinates in camera i
            xj = (X - RIG[j][1]) @ RIG[j][0]
            np.testing.assert_allclose(xi @ R.T + t, xj, atol=1e-12)
    # camera 1 is camera 0 moved 1 m along its optical axis: a point ahead comes 1 m closer
    R, t = scene.relative_pose(0, 1)
    np.testing.assert_allclose(R, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(t, [0.0, 0.0, -1.0], atol=1e-15)
    # T_world_from_cam holds the camera centre and axes
    for (R_wc, C), T in zip(RIG, scene.poses, strict=True):
        np.testing.assert_allclose(T[:3, 3], C, atol=1e-12)
        np.testing.assert_allclose(T[:3, :3], R_wc, atol=1e-12)


def test_kitti_and_middlebury_readers_agree_on_the_same_rig(tmp_path):
    a, b = load_scene(_kitti(tmp_path)), load_scene(_middlebury(tmp_path))
    for i, j in ((0, 2), (2, 1)):
        for x, y in zip(a.relative_pose(i, j), b.relative_pose(i, j), strict=True):
            np.testing.assert_allclose(x, y, atol=1e-12)


def test_relative_pose_without_poses_is_an_error(tmp_path):
    root = tmp_path / "kitti"
    _kitti(tmp_path)
    (root / "poses.txt").unlink()
    scene = load_scene(root)
    with pytest.raises(DatasetError, match="no ground-truth pose"):
        scene.relative_pose(0, 1)
