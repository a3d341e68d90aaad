"""The normalized layout: synth and import write it atomically; verify catches damage."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quadavoid.datasets import (
    DatasetError,
    import_scene,
    load_scene,
    load_world,
    path_poses,
    synthesize,
    verify_scene,
)
from quadavoid.errors import OutputExistsError


@pytest.fixture(scope="module")
def synth_scene(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth") / "demo"
    synthesize(load_world("demo"), out, frames=5)
    return out


def test_synth_writes_exact_ground_truth(synth_scene):
    scene = load_scene(synth_scene)
    world = load_world("demo")
    assert scene.format == "quadavoid" and len(scene) == 5
    # The truth from first principles: the demo flies A (0,0,3) -> D (20,20,3) level at yaw 0,
    # so the camera centres are evenly spaced on that segment and the mount (optical axis 45°
    # off the body x axis, level) makes the camera look along (1, 1, 0)/√2 with image-down
    # along −z and image-right along (1, −1, 0)/√2 (x = y × z, OpenCV's axes).
    a = 1 / np.sqrt(2)
    R_expected = np.column_stack([[a, -a, 0.0], [0.0, 0.0, -1.0], [a, a, 0.0]])
    for k, T in enumerate(scene.poses):
        np.testing.assert_allclose(T[:3, 3], [5.0 * k, 5.0 * k, 3.0], atol=1e-12)
        np.testing.assert_allclose(T[:3, :3], R_expected, atol=1e-12)
        np.testing.assert_array_equal(T[3], [0, 0, 0, 1])
    np.testing.assert_array_equal(scene.poses, path_poses(world, 5))  # what synth wrote
    # timestamps as flown at SYNTH_SPEED_M_S = 1.5 m/s: 7.07 m between frames
    np.testing.assert_allclose(np.diff(scene.timestamps), np.hypot(5.0, 5.0) / 1.5)
    assert scene.camera == world.camera
    assert [o.name for o in scene.obstacles] == ["box"]
    np.testing.assert_array_equal(scene.obstacles[0].footprint, world.obstacles[0].footprint)
    depth = scene.depth(2)
    assert depth.shape == (480, 640) and np.isfinite(depth).all()
    assert scene.image(0).shape == (480, 640)
    assert verify_scene(synth_scene)["ok"]


def test_existing_output_is_kept_without_force(synth_scene):
    before = (synth_scene / "scene.json").read_text()
    with pytest.raises(OutputExistsError):
        synthesize(load_world("demo"), synth_scene, frames=3)
    assert (synth_scene / "scene.json").read_text() == before


def test_failure_midway_leaves_nothing(tmp_path):
    out = tmp_path / "scene"

    def boom(name):
        if name == "frame_0002":
            raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        synthesize(load_world("demo"), out, frames=4, on_frame=boom)
    assert list(tmp_path.iterdir()) == []


def test_verify_detects_damage(synth_scene, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(synth_scene, copy)
    (copy / "images" / "frame_0003.png").write_bytes(
        (copy / "images" / "frame_0001.png").read_bytes()
    )
    report = verify_scene(copy)
    assert not report["ok"] and report["checksums_checked"] == 5
    assert report["problems"] == [
        "frame_0003.png: checksum differs from the one recorded in scene.json"
    ]


def test_bad_pose_in_scene_json(synth_scene, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(synth_scene, copy)
    meta = json.loads((copy / "scene.json").read_text())
    meta["frames"][1]["T_world_from_cam"][0][0] = 1e400  # not finite once parsed
    (copy / "scene.json").write_text(json.dumps(meta).replace("Infinity", "1e400"))
    with pytest.raises(DatasetError, match="frame 1 has a bad pose"):
        load_scene(copy)


@pytest.mark.data
def test_import_round_trip_keeps_everything(dataset, tmp_path):
    src = load_scene(dataset("middlebury_templeRing"))
    out = import_scene(src, tmp_path / "temple", force=False)
    back = load_scene(out)
    assert back.names == src.names
    np.testing.assert_array_equal(back.poses, src.poses)
    assert back.camera == src.camera
    np.testing.assert_array_equal(back.image(5), src.image(5))  # bytes copied, not re-encoded
    assert verify_scene(out)["checksums_checked"] == 47


@pytest.mark.data
def test_import_keeps_per_view_cameras_points_and_imu(dataset, tmp_path):
    vgg = load_scene(dataset("vgg_merton_college_1"))
    back = load_scene(import_scene(vgg, tmp_path / "vgg", force=False))
    assert not back.metric
    for i in range(3):
        np.testing.assert_allclose(back.camera_of(i).K, vgg.camera_of(i).K)
    np.testing.assert_array_equal(back.points_in_world, vgg.points_in_world)
    euroc = load_scene(dataset("euroc_V1_01_easy_static_sample"))
    back = load_scene(import_scene(euroc, tmp_path / "euroc", force=False))
    np.testing.assert_array_equal(back.imu.accel, euroc.imu.accel)
    np.testing.assert_array_equal(back.T_body_from_cam, euroc.T_body_from_cam)
    np.testing.assert_allclose(back.timestamps, euroc.timestamps)


def test_import_rejects_mixed_sizes(tmp_path):
    import cv2

    src = tmp_path / "src"
    src.mkdir()
    cv2.imwrite(str(src / "a.png"), np.zeros((480, 640), np.uint8))
    cv2.imwrite(str(src / "b.png"), np.zeros((240, 320), np.uint8))
    from quadavoid.calib import DEMO_CAMERA

    scene = load_scene(src, camera=DEMO_CAMERA)
    with pytest.raises(DatasetError, match=r"b\.png is 320x240, camera is 640x480"):
        import_scene(scene, tmp_path / "out", force=False)
    assert not (tmp_path / "out").exists()
