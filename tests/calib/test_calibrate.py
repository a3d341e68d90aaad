"""Calibration against exact synthetic ground truth and against OpenCV's own reference."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from quadavoid.calib import (
    DEMO_CAMERA,
    Board,
    CalibrationError,
    CalibrationOptions,
    Camera,
    View,
    calibrate_camera,
    expand_image_paths,
    read_views,
    render_view,
    synthetic_views,
)
from quadavoid.errors import OptionsError

BOARD = Board(9, 6, 0.025)


@pytest.fixture(scope="module")
def demo_set():
    return synthetic_views(BOARD)


def test_recovers_synthetic_ground_truth(demo_set):
    result = calibrate_camera(demo_set.views, CalibrationOptions(BOARD))
    cam, truth = result.camera, demo_set.camera
    assert result.views_used == len(demo_set.views)
    assert abs(cam.fx / truth.fx - 1) < 0.003
    assert abs(cam.fy / truth.fy - 1) < 0.003
    assert abs(cam.cx - truth.cx) < 1.0
    assert abs(cam.cy - truth.cy) < 1.0
    assert abs(cam.dist[0] - truth.dist[0]) < 0.01  # k1
    assert result.rms_px < 0.1  # noise 2 grey levels and 0.6 px blur: corners to ~0.03 px


def test_recovered_board_poses_match_truth(demo_set):
    result = calibrate_camera(demo_set.views, CalibrationOptions(BOARD))
    # The detector may number the corners from either end of the board (it is symmetric under
    # a half turn but for colour), so compare the board centre in the camera frame: metres,
    # since the square size sets the unit.
    centre = BOARD.object_points().mean(axis=0)

    def centre_in_cam(rvec, tvec):
        return cv2.Rodrigues(np.asarray(rvec, float))[0] @ centre + np.asarray(tvec).ravel()

    est = np.array([centre_in_cam(r, t) for r, t in zip(result.rvecs, result.tvecs, strict=True)])
    true = np.array([centre_in_cam(r, t) for r, t in demo_set.board_from_cam])
    assert np.abs(est - true).max() < 2e-3


def test_view_over_error_bound_is_dropped_and_calibration_redone(demo_set):
    # A view taken through a different lens cannot fit the others' model.
    other = Camera(DEMO_CAMERA.K * [[1.08], [1.08], [1]], [0.1, 0, 0, 0, 0], 640, 480)
    rvec, tvec = demo_set.board_from_cam[0]
    odd = View("odd_lens.png", render_view(other, BOARD, rvec, tvec))
    views = [*demo_set.views[:8], odd]
    loose = calibrate_camera(views, CalibrationOptions(BOARD))
    assert loose.views_rejected == []
    strict = calibrate_camera(views, CalibrationOptions(BOARD, max_view_error_px=0.5))
    assert strict.views_rejected == ["odd_lens.png"]
    dropped = strict.views[-1]
    assert not dropped.used and dropped.rms_px > 0.5 and "dropped" in dropped.note
    assert strict.rms_px < 0.1 < loose.rms_px
    assert abs(strict.camera.fx / DEMO_CAMERA.fx - 1) < 0.003


def test_too_few_views_after_dropping(demo_set):
    with pytest.raises(CalibrationError, match="at least 3"):
        calibrate_camera(demo_set.views[:2], CalibrationOptions(BOARD))


def test_no_board_found_names_the_pattern(demo_set):
    with pytest.raises(CalibrationError, match="no 11x8 chessboard found"):
        calibrate_camera(demo_set.views[:3], CalibrationOptions(Board(11, 8, 0.025)))


def test_mixed_sizes_rejected():
    views = [
        View("a.png", np.zeros((480, 640), np.uint8)),
        View("b.png", np.zeros((240, 320), np.uint8)),
    ]
    with pytest.raises(CalibrationError, match="differ in size"):
        calibrate_camera(views, CalibrationOptions(BOARD))


@pytest.mark.parametrize(
    "args, field, fragment",
    [
        ((9, 9, 0.025), "rows", "symmetric"),
        ((1, 6, 0.025), "cols", ">= 2"),
        ((9, 1, 0.025), "rows", ">= 2"),
        ((9.0, 6, 0.025), "cols", "integer"),
        ((9, 6, 0.0), "square", "positive"),
        ((9, 6, float("nan")), "square", "positive"),
        ((9, 6, "big"), "square", "number"),
    ],
)
def test_bad_boards_name_the_field(args, field, fragment):
    with pytest.raises(OptionsError, match=fragment) as info:
        Board(*args)
    assert info.value.field == field


def test_calibration_options_are_validated():
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(OptionsError, match="max_view_error_px") as info:
            CalibrationOptions(BOARD, max_view_error_px=bad)
        assert info.value.field == "max_view_error_px"


def _jpeg(path, gray):
    cv2.imwrite(str(path), gray)
    return path


def test_truncated_jpeg_is_named_or_skipped_with_a_warning(demo_set, tmp_path):
    paths = [_jpeg(tmp_path / f"v{i}.jpg", v.gray) for i, v in enumerate(demo_set.views[:4])]
    data = paths[2].read_bytes()
    paths[2].write_bytes(data[: len(data) // 2])  # OpenCV still decodes it, half grey
    assert cv2.imread(str(paths[2]), cv2.IMREAD_GRAYSCALE) is not None
    with pytest.raises(CalibrationError, match=r"v2\.jpg is truncated"):
        read_views(paths)
    warnings = []
    views = read_views(paths, skip_bad=True, warnings=warnings)
    assert [v.name for v in views] == ["v0.jpg", "v1.jpg", "v3.jpg"]
    assert len(warnings) == 1 and "v2.jpg" in warnings[0] and "truncated" in warnings[0]
    corrupt = tmp_path / "corrupt.png"
    cv2.imwrite(str(corrupt), demo_set.views[0].gray)
    raw = bytearray(corrupt.read_bytes())
    raw[len(raw) // 2] ^= 0xFF  # a wrong CRC: libpng refuses the image
    corrupt.write_bytes(bytes(raw))
    with pytest.raises(CalibrationError, match=r"corrupt\.png does not decode"):
        read_views([paths[0], corrupt])


# -- real cameras --------------------------------------------------------------------------


@pytest.mark.data
def test_opencv_left_camera_matches_opencv_reference(dataset):
    # Reference: OpenCV's own calibration of these 13 views, left_intrinsics.yml
    # (fx = fy = 535.916, cx 342.283, cy 235.571, RMS 0.393, flags = CALIB_FIX_ASPECT_RATIO).
    paths = expand_image_paths([str(dataset("opencv_chessboard_left_right") / "left*.jpg")])
    result = calibrate_camera(read_views(paths), CalibrationOptions(BOARD, fix_aspect=True))
    cam = result.camera
    assert result.views_used == 13
    assert cam.fx == cam.fy
    assert abs(cam.fx / 535.916 - 1) < 0.005
    assert abs(cam.cx - 342.283) < 2 and abs(cam.cy - 235.571) < 2
    assert result.rms_px <= 0.45
    # OpenCV's reference names left02 as the outlier view (1.18 px); so do we.
    errors = {v.name: v.rms_px for v in result.views}
    assert max(errors, key=errors.get) == "left02.jpg"
    assert errors["left02.jpg"] == pytest.approx(1.18, abs=0.1)


@pytest.mark.data
@pytest.mark.parametrize(
    "folder, pattern, fix_aspect",
    [
        ("opencv_chessboard_left_right", "right*.jpg", True),
        ("ximea_stereo_chessboard", "left*.jpg", False),
        ("ximea_stereo_chessboard", "right*.jpg", False),
    ],
)
def test_other_real_cameras_calibrate(dataset, folder, pattern, fix_aspect):
    paths = expand_image_paths([str(dataset(folder) / pattern)])
    result = calibrate_camera(read_views(paths), CalibrationOptions(BOARD, fix_aspect=fix_aspect))
    assert result.rms_px < 1.0
    assert result.views_used == len(paths)
    if folder == "ximea_stereo_chessboard":
        # The author's stereo_calib run (rational model, fx = fy forced): 518.05 px. A loose check.
        assert abs(result.camera.fx / 518.05 - 1) < 0.03
