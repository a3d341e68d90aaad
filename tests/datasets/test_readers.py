"""Each reader converts its source's convention to T_world_from_cam, proven on the real files."""

from __future__ import annotations

import shutil

import cv2
import numpy as np
import pytest

from quadavoid.datasets import DatasetError, decompose_projection, load_scene
from quadavoid.frames import invert_pose


def _raw_rows(path, n):
    return np.array(
        [line.split() for line in path.read_text().splitlines() if line.strip()], float
    ).reshape(-1, n)


@pytest.mark.data
def test_kitti_relative_poses_match_poses_txt(dataset):
    root = dataset("kitti_odometry_07_frames0000-0059")
    scene = load_scene(root)
    assert scene.format == "kitti" and len(scene) == 60
    assert scene.camera.image_size == (1226, 370)
    raw = _raw_rows(root / "poses.txt", 12).reshape(-1, 3, 4)  # camera-to-world, as KITTI says
    poses = scene.poses
    for i in range(59):
        T1, T2 = np.eye(4), np.eye(4)
        T1[:3], T2[:3] = raw[i], raw[i + 1]
        expected = np.linalg.inv(T2) @ T1  # T_cam2_from_cam1
        # poses.txt has 7 significant digits, so its rotations are orthonormal to ~1e-7 only,
        # and the rigid inverse (transpose) differs from the general inverse by that much.
        np.testing.assert_allclose(invert_pose(poses[i + 1]) @ poses[i], expected, atol=1e-6)
    ts = scene.timestamps
    assert ts[0] == 0 and np.all(np.diff(ts) > 0)
    assert scene.image(0).shape == (370, 1226)


@pytest.mark.data
def test_middlebury_relative_poses_match_par_file(dataset):
    root = dataset("middlebury_templeRing")
    scene = load_scene(root)
    assert scene.format == "middlebury" and len(scene) == 47
    lines = (root / "templeR_par.txt").read_text().split("\n")[1:48]
    raw = {ln.split()[0]: np.array(ln.split()[1:], float) for ln in lines}
    for a, b in zip(scene.frames[:-1], scene.frames[1:], strict=True):
        R1, t1 = raw[a.name][9:18].reshape(3, 3), raw[a.name][18:21]
        R2, t2 = raw[b.name][9:18].reshape(3, 3), raw[b.name][18:21]
        R21 = R2 @ R1.T
        t21 = t2 - R21 @ t1
        T21 = invert_pose(b.T_world_from_cam) @ a.T_world_from_cam
        np.testing.assert_allclose(T21[:3, :3], R21, atol=1e-9)
        np.testing.assert_allclose(T21[:3, 3], t21, atol=1e-9)
    np.testing.assert_allclose(scene.camera.K, raw["templeR0001.png"][:9].reshape(3, 3))


@pytest.mark.data
def test_vgg_points_reproject_onto_their_corners(dataset):
    root = dataset("vgg_merton_college_1")
    scene = load_scene(root)
    assert scene.format == "vgg" and not scene.metric
    X = scene.points_in_world
    assert X.shape == (717, 3)
    rows = [
        ln.split() for ln in (root / "2D" / "nview-corners").read_text().splitlines() if ln.strip()
    ]
    for view, frame in enumerate(scene.frames):
        corners = _raw_rows(root / "2D" / f"{frame.name[:3]}.corners", 2)
        seen = [(i, int(r[view])) for i, r in enumerate(rows) if r[view] != "*"]
        idx, cidx = np.array(seen).T
        T = invert_pose(frame.T_world_from_cam)
        cam = scene.camera_of(view)
        assert cam.K[2, 2] == 1 and cam.fx > 0 and cam.fy > 0
        pc = X[idx] @ T[:3, :3].T + T[:3, 3]
        assert np.all(pc[:, 2] > 0)  # in front of the camera: det(R) = +1 was chosen right
        uv = cam.project(pc)
        err = np.linalg.norm(uv - corners[cidx], axis=1)
        assert err.mean() < 0.5, (frame.name, err.mean())
        assert abs(np.linalg.det(T[:3, :3]) - 1) < 1e-9


def test_decompose_projection_round_trip():
    K = np.array([[800.0, 0, 320], [0, 780, 240], [0, 0, 1]])
    rvec = np.array([0.1, -0.3, 0.2])
    R = cv2.Rodrigues(rvec)[0]
    t = np.array([0.5, -1.0, 4.0])
    P = -3.7 * K @ np.column_stack([R, t])  # any scale and sign
    K2, R2, t2 = decompose_projection(P)
    np.testing.assert_allclose(K2, K, atol=1e-9)
    np.testing.assert_allclose(R2, R, atol=1e-12)
    np.testing.assert_allclose(t2, t, atol=1e-9)


@pytest.mark.data
def test_euroc_frames_imu_and_mount(dataset):
    scene = load_scene(dataset("euroc_V1_01_easy_static_sample"))
    assert scene.format == "euroc" and len(scene) == 10 and not scene.has_poses
    np.testing.assert_allclose(np.diff(scene.timestamps), 0.5, atol=1e-6)
    assert len(scene.imu) == 941
    # Standing still: the accelerometer reads gravity only.
    assert np.linalg.norm(scene.imu.accel, axis=1).mean() == pytest.approx(9.80, abs=0.05)
    np.testing.assert_allclose(
        scene.T_body_from_cam[:3, 3], [-0.0216401454975, -0.064676986768, 0.00981073058949]
    )
    assert scene.camera.fx == pytest.approx(458.654)


@pytest.mark.data
def test_plain_folder_needs_a_camera(dataset, tmp_path):
    src = dataset("opencv_chessboard_left_right")
    for name in ("left01.jpg", "left02.jpg"):
        shutil.copy(src / name, tmp_path / name)
    with pytest.raises(DatasetError, match=r"without camera\.yaml: give a camera"):
        load_scene(tmp_path)
    scene = load_scene(tmp_path, camera=src / "left_intrinsics.yml")
    assert scene.format == "folder" and scene.names == ["left01.jpg", "left02.jpg"]


@pytest.mark.data
def test_a_camera_file_without_an_image_size_takes_the_first_frames(dataset, tmp_path):
    # OpenCV's stereo sample and KITTI's calib.txt record no image size; given for a scene,
    # they take its first image's (here 640x480 and 1226x370), and the frames are held to it.
    src = dataset("opencv_chessboard_left_right")
    for name in ("left01.jpg", "left02.jpg"):
        shutil.copy(src / name, tmp_path / name)
    scene = load_scene(tmp_path, camera=src / "intrinsics.yml")
    assert scene.camera.image_size == (640, 480)
    assert scene.camera.fx == pytest.approx(534.80326845)
    kitti = dataset("kitti_odometry_07_frames0000-0059")
    frames = tmp_path / "kitti"
    (frames / "image_0").mkdir(parents=True)  # a layout whose images sit in a sub-folder
    shutil.copy(kitti / "image_0" / "000000.png", frames / "image_0" / "000000.png")
    shutil.copy(kitti / "image_0" / "000001.png", frames / "image_0" / "000001.png")
    scene = load_scene(frames, format="kitti", camera=kitti / "calib.txt")
    assert scene.camera.image_size == (1226, 370) and len(scene) == 2
    assert scene.camera.fx == pytest.approx(707.0912)
    # a folder with no image to take the size from says so
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "notes.txt").write_text("no image here\n")
    with pytest.raises(
        DatasetError, match=r"no image_width/image_height.*no readable image to take it"
    ):
        load_scene(tmp_path / "empty", camera=src / "intrinsics.yml")


# -- bad input ------------------------------------------------------------------------------


@pytest.fixture
def kitti_copy(dataset, tmp_path):
    src = dataset("kitti_odometry_07_frames0000-0059")
    dst = tmp_path / "kitti"
    (dst / "image_0").mkdir(parents=True)
    for name in ("calib.txt", "times.txt"):
        shutil.copy(src / name, dst / name)
    for i in range(3):
        shutil.copy(src / "image_0" / f"{i:06d}.png", dst / "image_0" / f"{i:06d}.png")
    lines = (src / "poses.txt").read_text().splitlines()[:3]
    (dst / "poses.txt").write_text("\n".join(lines) + "\n")
    (dst / "times.txt").write_text("0\n0.1\n0.2\n")
    return dst


@pytest.mark.data
def test_pose_file_with_wrong_line_count(kitti_copy):
    lines = (kitti_copy / "poses.txt").read_text().splitlines()
    (kitti_copy / "poses.txt").write_text("\n".join(lines[:2]) + "\n")
    with pytest.raises(DatasetError, match="2 poses for 3 images"):
        load_scene(kitti_copy)


@pytest.mark.data
def test_pose_file_with_non_finite_values(kitti_copy):
    lines = (kitti_copy / "poses.txt").read_text().splitlines()
    lines[1] = " ".join(["nan", *lines[1].split()[1:]])
    (kitti_copy / "poses.txt").write_text("\n".join(lines) + "\n")
    with pytest.raises(DatasetError, match="non-finite value on line 2"):
        load_scene(kitti_copy)


@pytest.mark.data
def test_undecodable_frame_is_named(kitti_copy):
    (kitti_copy / "image_0" / "000001.png").write_bytes(b"garbage")
    scene = load_scene(kitti_copy)  # images are read lazily
    with pytest.raises(DatasetError, match=r"000001\.png does not decode"):
        scene.image(1)


def test_missing_empty_and_unknown(tmp_path):
    with pytest.raises(DatasetError, match="not found"):
        load_scene(tmp_path / "nope")
    with pytest.raises(DatasetError, match="is empty"):
        load_scene(tmp_path)
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(DatasetError, match="no known dataset layout"):
        load_scene(tmp_path)
    with pytest.raises(DatasetError, match="unknown format 'colmap'; known formats: quadavoid"):
        load_scene(tmp_path, format="colmap")
