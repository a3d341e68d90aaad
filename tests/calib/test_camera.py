"""The camera model: validation, YAML round trip, lens model, dataset readers, pycolmap."""

from __future__ import annotations

import re

import cv2
import numpy as np
import pytest

from quadavoid.calib import (
    DEMO_CAMERA,
    CalibrationError,
    Camera,
    camera_from_kitti_calib,
    camera_from_middlebury_par,
    read_camera_yaml,
    read_euroc_sensor,
    save_camera,
)
from quadavoid.errors import OutputExistsError


def test_paper_eq2_camera_matrix_is_rejected():
    # Erratum 1: Eq. 2 prints K[2,2] = 0, which is not a camera matrix.
    K_paper = np.array([[3052.568, 0, 663.793], [0, 3277.952, 504.364], [0, 0, 0]])
    with pytest.raises(CalibrationError, match="K\\[2,2\\] = 1"):
        Camera(K_paper, np.zeros(5), 1280, 1024)
    fixed = K_paper.copy()
    fixed[2, 2] = 1.0
    assert Camera(fixed, np.zeros(5), 1280, 1024).fx == pytest.approx(3052.568)


@pytest.mark.parametrize(
    "K, dist, size",
    [
        (np.eye(3) * [[-1], [1], [1]], np.zeros(5), (640, 480)),  # negative focal length
        (np.full((3, 3), np.nan), np.zeros(5), (640, 480)),
        (np.eye(3), np.zeros(3), (640, 480)),  # three coefficients is no OpenCV model
        (np.eye(3), np.zeros(5), (0, 480)),
    ],
)
def test_invalid_cameras_raise(K, dist, size):
    with pytest.raises(CalibrationError):
        Camera(K, dist, *size)


def test_yaml_round_trip_is_readable_by_opencv(tmp_path):
    path = tmp_path / "camera.yaml"
    save_camera(path, DEMO_CAMERA, force=False)
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    assert fs.getNode("image_width").real() == 640
    assert fs.getNode("image_height").real() == 480
    np.testing.assert_array_equal(fs.getNode("camera_matrix").mat(), DEMO_CAMERA.K)
    np.testing.assert_array_equal(
        fs.getNode("distortion_coefficients").mat().ravel(), DEMO_CAMERA.dist
    )
    fs.release()
    assert read_camera_yaml(path) == DEMO_CAMERA
    with pytest.raises(OutputExistsError):
        save_camera(path, DEMO_CAMERA, force=False)
    save_camera(path, DEMO_CAMERA.with_size(320, 240), force=True)
    assert read_camera_yaml(path).image_size == (320, 240)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["camera.yaml"]  # no temp files left


def test_normalized_from_pixels_inverts_projection():
    rng = np.random.default_rng(1)
    # Rays that land inside the image, at every depth.
    pix = rng.uniform([0, 0], [639, 479], size=(2000, 2))
    rays = DEMO_CAMERA.normalized_from_pixels(pix)
    depth = rng.uniform(0.5, 30, size=(2000, 1))
    back = DEMO_CAMERA.project(np.column_stack([rays, np.ones(2000)]) * depth)
    assert np.abs(back - pix).max() < 1e-6


def _brown_conrady(xy, dist):
    """OpenCV's distortion model written from its documentation (Brown–Conrady: radial
    k1 k2 k3, tangential p1 p2) on normalized coordinates (N, 2)."""
    k1, k2, p1, p2, k3 = dist
    x, y = xy[:, 0], xy[:, 1]
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.column_stack([xd, yd])


def test_undistort_inverts_the_brown_conrady_formula():
    # Ideal normalized points over the demo lens's field of view, distorted by the formula
    # written above and projected with K: undistortion must return the ideal points.
    rng = np.random.default_rng(4)
    ideal = rng.uniform([-0.5, -0.38], [0.5, 0.38], size=(500, 2))
    K, dist = DEMO_CAMERA.K, DEMO_CAMERA.dist
    distorted = _brown_conrady(ideal, dist) @ K[:2, :2].T + K[:2, 2]
    np.testing.assert_allclose(DEMO_CAMERA.normalized_from_pixels(distorted), ideal, atol=1e-9)
    np.testing.assert_allclose(
        DEMO_CAMERA.undistort_pixels(distorted), ideal @ K[:2, :2].T + K[:2, 2], atol=1e-6
    )
    # and projection applies the same formula
    X = np.column_stack([ideal, np.ones(len(ideal))]) * rng.uniform(1, 20, (len(ideal), 1))
    np.testing.assert_allclose(DEMO_CAMERA.project(X), distorted, atol=1e-9)
    # the principal point stays put
    np.testing.assert_allclose(
        DEMO_CAMERA.undistort_pixels(np.array([[DEMO_CAMERA.cx, DEMO_CAMERA.cy]])),
        [[DEMO_CAMERA.cx, DEMO_CAMERA.cy]],
        atol=1e-9,
    )


@pytest.mark.parametrize(
    "dist, model",
    [
        (np.zeros(5), "PINHOLE"),
        (np.array([-0.2, 0.05, 0.001, -0.002]), "OPENCV"),
        (np.array([-0.28, 0.09, 0.0008, -0.0005, 0.02]), "FULL_OPENCV"),
    ],
)
def test_pycolmap_camera_projects_like_opencv(dist, model):
    cam = Camera(DEMO_CAMERA.K, dist, 640, 480)
    pc = cam.to_pycolmap()
    assert pc.model_name == model
    rng = np.random.default_rng(2)
    pts = np.column_stack([rng.uniform(-0.4, 0.4, (200, 2)), np.ones(200)]) * rng.uniform(
        1, 10, (200, 1)
    )
    np.testing.assert_allclose(pc.img_from_cam(pts), cam.project(pts), atol=1e-6)


# -- the calibrations that ship with the real datasets ------------------------------------


@pytest.mark.data
def test_reads_opencv_sample_calibration(dataset):
    cam = read_camera_yaml(dataset("opencv_chessboard_left_right") / "left_intrinsics.yml")
    assert cam.image_size == (640, 480)
    np.testing.assert_allclose(
        [cam.fx, cam.fy, cam.cx, cam.cy], [535.91573, 535.91573, 342.28315, 235.57083], atol=1e-4
    )
    np.testing.assert_allclose(
        cam.dist, [-0.26637, -0.038589, 0.0017832, -0.00028122, 0.23839], rtol=1e-4
    )


@pytest.mark.data
def test_reads_opencv_stereo_intrinsics_with_given_size(dataset):
    path = dataset("ximea_stereo_chessboard") / "intrinsics.yml"
    with pytest.raises(CalibrationError, match="image size"):
        read_camera_yaml(path)
    cam = read_camera_yaml(path, image_size=(640, 512))
    assert cam.dist.size == 14  # the rational model of the author's stereo_calib run
    np.testing.assert_allclose([cam.fx, cam.cx, cam.cy], [518.0516, 313.8813, 249.3885], atol=1e-4)


@pytest.mark.data
def test_reads_kitti_calib(dataset):
    cam = camera_from_kitti_calib(
        dataset("kitti_odometry_07_frames0000-0059") / "calib.txt", (1226, 370)
    )
    np.testing.assert_allclose(
        [cam.fx, cam.fy, cam.cx, cam.cy], [707.0912, 707.0912, 601.8873, 183.1104]
    )
    assert not cam.has_distortion
    with pytest.raises(CalibrationError, match="has no P9"):
        camera_from_kitti_calib(
            dataset("kitti_odometry_07_frames0000-0059") / "calib.txt", (1226, 370), "P9"
        )


@pytest.mark.data
def test_reads_middlebury_par(dataset):
    cam = camera_from_middlebury_par(
        dataset("middlebury_templeRing") / "templeR_par.txt", "templeR0001.png", (640, 480)
    )
    np.testing.assert_allclose([cam.fx, cam.fy, cam.cx, cam.cy], [1520.4, 1525.9, 302.32, 246.87])


@pytest.mark.data
def test_reads_euroc_sensor(dataset):
    cam, T_BS = read_euroc_sensor(
        dataset("euroc_V1_01_easy_static_sample") / "mav0" / "cam0" / "sensor.yaml"
    )
    assert cam.image_size == (752, 480)
    np.testing.assert_allclose(
        [cam.fx, cam.fy, cam.cx, cam.cy], [458.654, 457.296, 367.215, 248.375]
    )
    np.testing.assert_allclose(cam.dist, [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05])
    R = T_BS[:3, :3]
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-6)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(T_BS[:3, 3], [-0.0216401454975, -0.064676986768, 0.00981073058949])


# -- camera files that are not what they claim ---------------------------------------------


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("hello world\n", "is not an OpenCV YAML/XML camera file"),
        ("\x00\x01garbage\xff", "is not an OpenCV YAML/XML camera file"),
        ("camera_matrix: [1, 2, 3]\n", "camera_matrix is not an OpenCV matrix"),
        ("%YAML:1.0\ncamera_matrix: fourhundred\n", "camera_matrix is not an OpenCV matrix"),
        (
            "%YAML:1.0\ncamera_matrix: !!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n"
            "  data: [1, 0]\n",
            "camera_matrix is not a valid OpenCV matrix",
        ),
        (
            "%YAML:1.0\ncamera_matrix: !!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n"
            "  data: [400, 0, 320, 0, 400, 240, 0, 0, 1]\nimage_width: abc\nimage_height: 480\n",
            "image_width must be a number, got 'abc'",
        ),
        (
            "%YAML:1.0\ncamera_matrix: !!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n"
            "  data: [400, 0, 320, 0, 400, 240, 0, 0, 1]\nimage_width: 640.5\n"
            "image_height: 480\n",
            "image_width must be an integer",
        ),
    ],
)
def test_camera_file_that_is_not_opencv_yaml_names_file_and_key(tmp_path, text, fragment):
    path = tmp_path / "camera.yaml"
    path.write_text(text, encoding="latin-1")
    with pytest.raises(CalibrationError, match=re.escape(fragment)) as info:
        read_camera_yaml(path)
    assert str(path) in str(info.value)
    with pytest.raises(CalibrationError, match=re.escape(str(path))):
        read_euroc_sensor(path)


def test_camera_of_non_numbers_is_a_calibration_error():
    with pytest.raises(CalibrationError, match="must be numbers"):
        Camera(np.array([["fourhundred", 0, 320], [0, 400, 240], [0, 0, 1]]), [], 640, 480)
    with pytest.raises(CalibrationError, match="image width must be a positive integer"):
        Camera(DEMO_CAMERA.K, [], 640.5, 480)


def test_camera_without_distortion_round_trips(tmp_path):
    cam = Camera(DEMO_CAMERA.K, np.zeros(0), 640, 480)
    save_camera(tmp_path / "c.yaml", cam, force=False)  # an empty 0x1 distortion matrix
    back = read_camera_yaml(tmp_path / "c.yaml")
    assert back == cam and back.dist.size == 0
