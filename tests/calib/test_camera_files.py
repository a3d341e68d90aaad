"""Camera files in OpenCV, COLMAP and ROS formats: each read back by the tool that owns it."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from quadavoid.calib import (
    CAMERA_FORMATS,
    DEMO_CAMERA,
    CalibrationError,
    Camera,
    read_camera,
    read_colmap_cameras,
    save_camera,
)
from quadavoid.calib.actions import CalibrateOptions, calibrate
from quadavoid.errors import OptionsError

# 3-D points in the camera frame spread over the image, to compare projections
POINTS = np.array(
    [[x, y, z] for x in (-0.4, 0.0, 0.35) for y in (-0.3, 0.05, 0.3) for z in (1.0, 2.5)]
)

CAMERAS = {
    "pinhole": Camera(np.array([[520.0, 0, 318.2], [0, 515.5, 241.7], [0, 0, 1]]), [], 640, 480),
    "opencv": Camera(
        np.array([[520.0, 0, 318.2], [0, 515.5, 241.7], [0, 0, 1]]),
        [-0.21, 0.07, 0.001, -0.0008],
        640,
        480,
    ),
    "five": DEMO_CAMERA,
    "rational": Camera(
        np.array([[700.0, 0, 630.1], [0, 701.0, 360.4], [0, 0, 1]]),
        [-0.3, 0.1, 0.0005, 0.0002, -0.01, 0.02, -0.005, 0.001],
        1280,
        720,
    ),
}


def _pycolmap():
    return pytest.importorskip("pycolmap")


def _read_with_pycolmap(folder):
    pycolmap = _pycolmap()
    (folder / "images.txt").write_text("")
    (folder / "points3D.txt").write_text("")
    rec = pycolmap.Reconstruction()
    rec.read_text(str(folder))
    assert len(rec.cameras) == 1
    return next(iter(rec.cameras.values()))


@pytest.mark.parametrize("name", sorted(CAMERAS))
def test_colmap_cameras_txt_is_read_by_pycolmap_with_the_same_projection(tmp_path, name):
    camera = CAMERAS[name]
    save_camera(tmp_path / "cameras.txt", camera, force=False, format="colmap")
    colmap_cam = _read_with_pycolmap(tmp_path)
    assert (colmap_cam.width, colmap_cam.height) == camera.image_size
    # COLMAP's pixel centres sit at +0.5 of OpenCV's
    colmap_px = np.asarray(colmap_cam.img_from_cam(POINTS)) - 0.5
    np.testing.assert_allclose(colmap_px, camera.project(POINTS), atol=1e-9)
    back = read_camera(tmp_path / "cameras.txt")
    np.testing.assert_array_equal(back.K, camera.K)
    np.testing.assert_allclose(back.project(POINTS), camera.project(POINTS), atol=1e-9)


@pytest.mark.parametrize(
    "model, params",
    [
        ("SIMPLE_PINHOLE", [600.0, 320.5, 240.5]),
        ("PINHOLE", [600.0, 610.0, 320.5, 240.5]),
        ("SIMPLE_RADIAL", [600.0, 320.5, 240.5, -0.12]),
        ("RADIAL", [600.0, 320.5, 240.5, -0.12, 0.03]),
        ("OPENCV", [600.0, 610.0, 320.5, 240.5, -0.12, 0.03, 0.001, -0.002]),
        (
            "FULL_OPENCV",
            [600.0, 610.0, 320.5, 240.5, -0.12, 0.03, 0.001, -0.002, 0.01, 0.02, -0.01, 0.003],
        ),
    ],
)
def test_cameras_txt_written_by_pycolmap_reads_as_the_same_camera(tmp_path, model, params):
    pycolmap = _pycolmap()
    cam = pycolmap.Camera(model=model, width=640, height=480, params=np.asarray(params))
    cam.camera_id = 7
    rec = pycolmap.Reconstruction()
    rec.add_camera(cam)
    rec.write_text(str(tmp_path))
    ours = read_camera(tmp_path / "cameras.txt")
    assert ours.image_size == (640, 480)
    expected = np.asarray(cam.img_from_cam(POINTS)) - 0.5
    np.testing.assert_allclose(ours.project(POINTS), expected, atol=1e-9)
    assert read_colmap_cameras(tmp_path / "cameras.txt", camera_id=7) == ours


@pytest.mark.parametrize("suffix", [".yaml", ".xml", ".json"])
def test_opencv_files_in_every_filestorage_format_round_trip(tmp_path, suffix):
    path = tmp_path / f"camera{suffix}"
    save_camera(path, DEMO_CAMERA, force=False, format="opencv")
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    np.testing.assert_array_equal(fs.getNode("camera_matrix").mat(), DEMO_CAMERA.K)
    np.testing.assert_array_equal(
        fs.getNode("distortion_coefficients").mat().ravel(), DEMO_CAMERA.dist
    )
    assert fs.getNode("image_width").real() == 640
    fs.release()
    if suffix == ".json":
        assert "camera_matrix" in json.loads(path.read_text())  # really JSON
    if suffix == ".xml":
        assert path.read_text().startswith("<?xml")
    assert read_camera(path) == DEMO_CAMERA


@pytest.mark.parametrize("name", sorted(CAMERAS))
def test_ros_camera_info_round_trips_through_opencv(tmp_path, name):
    camera = CAMERAS[name]
    path = tmp_path / "camera_info.yaml"
    save_camera(path, camera, force=False, format="ros")
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)  # ROS's YAML is plain YAML
    assert fs.getNode("image_width").real() == camera.width
    assert fs.getNode("image_height").real() == camera.height
    K = [fs.getNode("camera_matrix").getNode("data").at(i).real() for i in range(9)]
    np.testing.assert_array_equal(np.reshape(K, (3, 3)), camera.K)
    model = fs.getNode("distortion_model").string()
    assert model == ("rational_polynomial" if name == "rational" else "plumb_bob")
    dnode = fs.getNode("distortion_coefficients").getNode("data")
    D = np.array([dnode.at(i).real() for i in range(dnode.size())])
    assert D.size == (8 if name == "rational" else 5)  # ROS's fixed lengths
    np.testing.assert_array_equal(D[: camera.dist.size], camera.dist)
    P = [fs.getNode("projection_matrix").getNode("data").at(i).real() for i in range(12)]
    np.testing.assert_array_equal(np.reshape(P, (3, 4))[:, :3], camera.K)
    fs.release()
    back = read_camera(path)
    np.testing.assert_allclose(back.project(POINTS), camera.project(POINTS), atol=1e-12)


ROS_CALIBRATOR_FILE = """\
image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [430.215550, 0.000000, 306.691343, 0.000000, 430.531693, 227.224800, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.337586, 0.111052, -0.000335, -0.000346, 0.000000]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [295.5, 0, 285.5, 0, 0, 375.3, 222.6, 0, 0, 0, 1, 0]
"""

ROS_MESSAGE_DUMP = """\
height: 480
width: 640
distortion_model: "plumb_bob"
D: [-0.337586, 0.111052, -0.000335, -0.000346, 0.0]
K: [430.215550, 0.0, 306.691343, 0.0, 430.531693, 227.224800, 0.0, 0.0, 1.0]
R: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
P: [295.5, 0.0, 285.5, 0.0, 0.0, 375.3, 222.6, 0.0, 0.0, 0.0, 1.0, 0.0]
"""


@pytest.mark.parametrize("text", [ROS_CALIBRATOR_FILE, ROS_MESSAGE_DUMP])
def test_ros_files_as_ros_writes_them(tmp_path, text):
    path = tmp_path / "cam.yaml"
    path.write_text(text)
    cam = read_camera(path)
    assert cam.image_size == (640, 480)
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (430.215550, 430.531693, 306.691343, 227.224800)
    np.testing.assert_array_equal(cam.dist, [-0.337586, 0.111052, -0.000335, -0.000346, 0.0])


@pytest.mark.parametrize(
    "name, text, message",
    [
        ("cameras.txt", "1 OPENCV_FISHEYE 640 480 500 500 320 240 0 0 0 0\n", "s pinhole model"),
        ("cameras.txt", "1 PINHOLE 640 480 500 500 320\n", "takes 4 parameters, got 3"),
        ("cameras.txt", "# only comments\n", "lists no camera"),
        ("cameras.txt", "hello world\n", "CAMERA_ID MODEL"),
        ("cameras.txt", "1 PINHOLE 640 480 500 -500 320 240\n", "focal lengths"),
        ("cam.yaml", "image_width: 640\nimage_height: 480\ndistortion_model: equidistant\n"
         "camera_matrix: {rows: 3, cols: 3, data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}\n",
         "equidistant"),
        ("cam.yaml", ROS_CALIBRATOR_FILE.replace("image_width: 640\n", ""), "image_width"),
        ("cam.yaml", "{{{ not yaml", "not a camera file"),
        ("cam.yaml", "%YAML:1.0\nfoo: 1\n", "no camera_matrix"),
        ("cam.json", "[1, 2", "not a camera file"),
        ("cam.xml", "<opencv_storage><camera_matrix>", "not a camera file"),
        ("calib.txt", "P0: 1 0 0 0 0 1 0 0 0 0 1 0\n", "needs the image size"),
        ("cam.yaml", b"\x89PNG\r\n\x1a\n\0\0", "binary"),
    ],
)  # fmt: skip
def test_bad_camera_files_name_the_file_and_the_problem(tmp_path, name, text, message):
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    with pytest.raises(CalibrationError, match=message) as info:
        read_camera(path)
    assert str(path) in str(info.value)


def test_missing_camera_file(tmp_path):
    with pytest.raises(CalibrationError, match="not found"):
        read_camera(tmp_path / "nope.yaml")


def test_euroc_and_kitti_calibrations_read_as_before(tmp_path):
    (tmp_path / "calib.txt").write_text(
        "P0: 707.0912 0 601.8873 0 0 707.0912 183.1104 0 0 0 1 0\n"
        "P1: 707.0912 0 601.8873 -379.8145 0 707.0912 183.1104 0 0 0 1 0\n"
    )
    kitti = read_camera(tmp_path / "calib.txt", image_size=(1226, 370))
    assert (kitti.fx, kitti.cx, kitti.cy, kitti.width) == (707.0912, 601.8873, 183.1104, 1226)
    (tmp_path / "sensor.yaml").write_text(
        "%YAML:1.0\ncamera_model: pinhole\ndistortion_model: radial-tangential\n"
        "intrinsics: [458.654, 457.296, 367.215, 248.375]\n"
        "distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n"
        "resolution: [752, 480]\n"
        "T_BS:\n  cols: 4\n  rows: 4\n  data: [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]\n"
    )
    euroc = read_camera(tmp_path / "sensor.yaml")
    assert (euroc.fx, euroc.fy, euroc.image_size) == (458.654, 457.296, (752, 480))
    np.testing.assert_array_equal(euroc.dist, [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05])


@pytest.mark.slow
@pytest.mark.parametrize("format", [f for f in CAMERA_FORMATS if f != "opencv"])
def test_calibrate_writes_each_format(tmp_path, format):
    out = tmp_path / ("cameras.txt" if format == "colmap" else "camera.yaml")
    report = calibrate(CalibrateOptions(demo=True, out=out, format=format))
    back = read_camera(out)
    est = report.result.camera
    np.testing.assert_allclose(back.project(POINTS), est.project(POINTS), atol=1e-9)
    if format == "colmap":
        assert _read_with_pycolmap(tmp_path).model.name in ("OPENCV", "FULL_OPENCV")


def test_calibrate_refuses_an_unknown_format():
    with pytest.raises(OptionsError, match="format must be one of opencv, colmap, ros"):
        CalibrateOptions(demo=True, format="matlab")
