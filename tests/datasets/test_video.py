"""A video file as a scene: frames, selection, timestamps, bad files, and KITTI poses."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from quadavoid.calib import Camera, save_camera
from quadavoid.datasets import DatasetError, load_scene
from quadavoid.datasets.actions import ImportOptions, import_scene
from quadavoid.datasets.video import VideoFrames
from quadavoid.errors import OptionsError

W, H, FPS = 64, 48, 10.0
CAMERA = Camera(np.array([[60.0, 0, 31.5], [0, 60.0, 23.5], [0, 0, 1]]), [], W, H)


def write_video(path: Path, images: list[np.ndarray], fourcc: str, fps: float = FPS) -> None:
    h, w = images[0].shape[:2]
    writer = cv2.VideoWriter(
        str(path), cv2.CAP_FFMPEG, cv2.VideoWriter_fourcc(*fourcc), fps, (w, h)
    )
    if not writer.isOpened():
        pytest.skip(f"this OpenCV build cannot encode {fourcc}")
    for img in images:
        writer.write(img if img.ndim == 3 else cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
    writer.release()


@pytest.fixture
def frames12() -> list[np.ndarray]:
    rng = np.random.default_rng(3)
    return [rng.integers(0, 256, (H, W, 3), dtype=np.uint8) for _ in range(12)]


@pytest.fixture
def lossless(tmp_path, frames12) -> Path:
    path = tmp_path / "clip.mkv"
    write_video(path, frames12, "FFV1")
    return path


def test_a_lossless_video_reads_as_its_frames_with_timestamps(lossless, frames12):
    scene = load_scene(lossless, camera=CAMERA)
    assert scene.format == "video" and len(scene) == 12
    for i in range(12):
        np.testing.assert_array_equal(scene.image_bgr(i), frames12[i])
    np.testing.assert_allclose(scene.timestamps, np.arange(12) / FPS, atol=1e-6)


def test_start_end_every_choose_frames_by_their_number(lossless, frames12):
    scene = load_scene(lossless, camera=CAMERA, video=VideoFrames(start=2, end=11, every=3))
    assert scene.names == ["frame_000002.png", "frame_000005.png", "frame_000008.png"]
    for k, index in enumerate((2, 5, 8)):
        np.testing.assert_array_equal(scene.image_bgr(k), frames12[index])
    np.testing.assert_allclose(scene.timestamps, [0.2, 0.5, 0.8], atol=1e-6)


def test_dataset_import_writes_the_frames_and_their_timestamps(tmp_path, lossless, frames12):
    camera = tmp_path / "camera.yaml"
    save_camera(camera, CAMERA, force=False)
    out = tmp_path / "scene"
    report = import_scene(ImportOptions(lossless, out, camera=camera, video=VideoFrames(every=4)))
    assert report.frames == 3
    meta = json.loads((out / "scene.json").read_text())
    assert [f["timestamp"] for f in meta["frames"]] == pytest.approx([0.0, 0.4, 0.8], abs=1e-6)
    for f, index in zip(meta["frames"], (0, 4, 8), strict=True):
        np.testing.assert_array_equal(cv2.imread(str(out / f["image"])), frames12[index])


@pytest.mark.parametrize(
    "content, message",
    [
        (b"", "empty"),
        (b"this is not a video at all\n" * 20, "FFmpeg backend"),
    ],
)
def test_unreadable_videos_are_refused_clearly(tmp_path, content, message):
    path = tmp_path / "bad.mp4"
    path.write_bytes(content)
    with pytest.raises(DatasetError, match=message) as info:
        load_scene(path, camera=CAMERA)
    assert str(path) in str(info.value)


def test_a_truncated_video_is_refused_clearly(tmp_path, lossless):
    path = tmp_path / "cut.mkv"
    path.write_bytes(lossless.read_bytes()[:300])  # the header, no frame
    with pytest.raises(DatasetError, match=str(path)):
        load_scene(path, camera=CAMERA)


def test_a_video_needs_a_camera_of_its_size(tmp_path, lossless):
    with pytest.raises(DatasetError, match="give its camera"):
        load_scene(lossless)
    with pytest.raises(DatasetError, match="frames are 64x48 but the camera is 640x480"):
        load_scene(lossless, camera=CAMERA.with_size(640, 480))


def test_a_camera_file_without_an_image_size_takes_the_videos(tmp_path, lossless):
    path = tmp_path / "stereo_intrinsics.yml"  # OpenCV's stereo sample: M1/D1, no size
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("M1", CAMERA.K)
    fs.write("D1", np.zeros((1, 5)))
    fs.release()
    scene = load_scene(lossless, camera=path)
    assert scene.camera.image_size == (W, H) and len(scene) == 12
    np.testing.assert_array_equal(scene.camera.K, CAMERA.K)


def test_a_selection_past_the_end_chooses_nothing(lossless):
    with pytest.raises(DatasetError, match=r"has 12 frames.*chose none"):
        load_scene(lossless, camera=CAMERA, video=VideoFrames(start=50))


def test_frame_selection_is_validated_and_applies_to_folders_too(tmp_path):
    with pytest.raises(OptionsError, match="end must be > start"):
        VideoFrames(start=5, end=5)
    with pytest.raises(OptionsError, match="every"):
        VideoFrames(every=0)
    for k in range(7):
        (tmp_path / f"{k}.png").write_bytes(cv2.imencode(".png", np.zeros((H, W), np.uint8))[1])
    scene = load_scene(tmp_path, camera=CAMERA, video=VideoFrames(start=1, end=6, every=2))
    assert scene.names == ["1.png", "3.png", "5.png"]
    with pytest.raises(DatasetError, match="has 7 frames"):
        load_scene(tmp_path, camera=CAMERA, video=VideoFrames(start=7))


# ------------------------------------------------------------------------------------------
# KITTI frames as a video reconstruct to the frames' own poses
# ------------------------------------------------------------------------------------------


def _angle_deg(R: np.ndarray) -> float:
    return float(np.degrees(np.linalg.norm(cv2.Rodrigues(np.asarray(R))[0])))


def _pair_poses(scene: Path, camera: Path | None, pairs) -> list[tuple[np.ndarray, np.ndarray]]:
    from quadavoid.recon import FeatureOptions
    from quadavoid.recon.actions import ReconstructOptions, reconstruct

    report = reconstruct(
        ReconstructOptions(scene, camera, pairs, features=FeatureOptions(first_octave=0))
    )
    assert all(p["status"] == "ok" for p in report.pairs)
    return [
        (np.array(p["R_cam2_from_cam1"]), np.array(p["t_cam2_from_cam1"])) for p in report.pairs
    ]


@pytest.mark.data
@pytest.mark.slow
def test_kitti_frames_as_a_video_reconstruct_to_the_same_poses(tmp_path, dataset):
    root = dataset("kitti_odometry_07_frames0000-0059")
    kitti = load_scene(root)
    camera = tmp_path / "kitti.yaml"
    save_camera(camera, kitti.camera, force=False)
    images = [kitti.image(i) for i in range(5)]
    pairs = ((0, 2), (2, 4))
    reference = _pair_poses(root, None, pairs)
    # lossless (FFV1): identical frames, identical poses
    write_video(tmp_path / "kitti.mkv", images, "FFV1")
    # default compression of an .mp4 (MPEG-4 part 2 at OpenCV's default quality): measured
    # 0.008° rotation and 0.54° translation direction on four pairs of frames 0-8
    write_video(tmp_path / "kitti.mp4", images, "mp4v")
    for name, rot_deg, dir_deg in (("kitti.mkv", 0.01, 0.01), ("kitti.mp4", 0.05, 2.0)):
        poses = _pair_poses(tmp_path / name, camera, pairs)
        for (R0, t0), (R1, t1) in zip(reference, poses, strict=True):
            assert _angle_deg(R1 @ R0.T) <= rot_deg, name
            cos = np.clip(t0 @ t1 / np.linalg.norm(t0) / np.linalg.norm(t1), -1, 1)
            assert np.degrees(np.arccos(cos)) <= dir_deg, name


# ------------------------------------------------------------------------------------------
# the command line
# ------------------------------------------------------------------------------------------


def test_cli_imports_and_refuses_videos(tmp_path, lossless):
    from typer.testing import CliRunner

    from quadavoid.cli import app

    runner = CliRunner()
    camera = tmp_path / "camera.yaml"
    save_camera(camera, CAMERA, force=False)
    out = tmp_path / "scene"
    args = ["dataset", "import", str(lossless), "--camera", str(camera), "--out", str(out)]
    result = runner.invoke(app, [*args, "--start", "1", "--every", "5", "--json"])
    assert result.exit_code == 0, result.stderr
    doc = json.loads(result.stdout)
    assert doc["frames"] == 3 and doc["first"] == "frame_000001.png"
    bad = runner.invoke(app, [*args[:-1], str(tmp_path / "x"), "--end", "0"])
    assert bad.exit_code == 2 and "--end" in bad.stderr, bad.stderr
    empty = tmp_path / "empty.mp4"
    empty.write_bytes(b"")
    result = runner.invoke(app, ["reconstruct", str(empty), "--camera", str(camera), "--json"])
    assert result.exit_code == 2
    assert "empty" in json.loads(result.stdout)["error"]
    assert len(result.stderr.strip().splitlines()) == 1
