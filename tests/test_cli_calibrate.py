"""`quadavoid calibrate` end to end: JSON report, written YAML, and every bad input."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from quadavoid.calib import DEMO_CAMERA, read_camera_yaml, synthetic_views
from quadavoid.cli import app

runner = CliRunner()


@pytest.fixture(scope="module")
def board_images(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("boards")
    for view in synthetic_views(count=6).views:
        cv2.imwrite(str(folder / view.name), view.gray)
    return folder


def run(*args: str):
    return runner.invoke(app, list(args))


def assert_one_line_error(result, fragment: str):
    assert result.exit_code == 2, result.stdout + result.stderr
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error:") and fragment in lines[0], lines[0]


@pytest.mark.slow
def test_demo_json_report_and_yaml(tmp_path):
    out = tmp_path / "camera.yaml"
    result = run("calibrate", "--demo", "--out", str(out), "--json")
    assert result.exit_code == 0, result.stderr
    report = json.loads(result.stdout)  # stdout holds exactly one JSON object
    for key in (
        "rms_px",
        "camera_matrix",
        "dist_coeffs",
        "image_size",
        "views_used",
        "views_rejected",
    ):
        assert key in report
    assert report["image_size"] == [640, 480]
    assert report["views_used"] == 14 and report["views_rejected"] == []
    K = np.array(report["camera_matrix"])
    assert abs(K[0, 0] / DEMO_CAMERA.fx - 1) < 0.003
    cam = read_camera_yaml(out)
    np.testing.assert_allclose(cam.K, K)
    fs = cv2.FileStorage(str(out), cv2.FILE_STORAGE_READ)
    assert fs.getNode("avg_reprojection_error").real() == pytest.approx(report["rms_px"])
    assert fs.getNode("per_view_reprojection_errors").mat().shape == (14, 1)
    assert fs.getNode("board_width").real() == 9 and fs.getNode("board_height").real() == 6
    assert fs.getNode("square_size").real() == pytest.approx(0.025)
    assert fs.getNode("view_names").size() == 14
    fs.release()


def test_folder_input_with_rejection_prints_table(board_images, tmp_path):
    out = tmp_path / "camera.yaml"
    result = run("calibrate", str(board_images), "--out", str(out), "--max-view-error", "5")
    assert result.exit_code == 0, result.stderr
    assert "synthetic_00.png" in result.stdout and "RMS" in result.stdout
    assert out.is_file()


def test_existing_output_needs_force(board_images, tmp_path):
    out = tmp_path / "camera.yaml"
    out.write_text("keep me")
    result = run("calibrate", str(board_images), "--out", str(out))
    assert_one_line_error(result, "--force")
    assert out.read_text() == "keep me"
    result = run("calibrate", str(board_images), "--out", str(out), "--force", "--json")
    assert result.exit_code == 0
    assert read_camera_yaml(out).image_size == (640, 480)


def test_no_images_matched(tmp_path):
    out = tmp_path / "camera.yaml"
    assert_one_line_error(
        run("calibrate", str(tmp_path / "*.jpg"), "--out", str(out)), "no files match"
    )
    assert_one_line_error(run("calibrate", str(tmp_path), "--out", str(out)), "no images")
    assert_one_line_error(run("calibrate", "--out", str(out)), "no images given")
    assert not out.exists()


def test_unreadable_image_is_named(board_images, tmp_path):
    bad = tmp_path / "broken.jpg"
    bad.write_bytes(b"this is not a jpeg")
    out = tmp_path / "camera.yaml"
    result = run("calibrate", str(board_images), str(bad), "--out", str(out))
    assert_one_line_error(result, "broken.jpg")
    assert not out.exists()


def test_images_of_different_sizes(board_images, tmp_path):
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.zeros((240, 320), np.uint8))
    out = tmp_path / "camera.yaml"
    assert_one_line_error(
        run("calibrate", str(board_images), str(small), "--out", str(out)), "differ in size"
    )
    assert not out.exists()


def test_no_board_in_any_image(tmp_path):
    for i in range(3):
        cv2.imwrite(str(tmp_path / f"blank{i}.png"), np.full((480, 640), 128, np.uint8))
    out = tmp_path / "camera.yaml"
    assert_one_line_error(
        run("calibrate", str(tmp_path), "--out", str(out)), "no 9x6 chessboard found"
    )
    assert not out.exists()


def test_fewer_than_three_usable_views(board_images, tmp_path):
    files = sorted(board_images.iterdir())[:2]
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((480, 640), 128, np.uint8))
    out = tmp_path / "camera.yaml"
    result = run("calibrate", *map(str, files), str(blank), "--out", str(out))
    assert_one_line_error(result, "at least 3")
    assert not out.exists()


def test_bad_options(board_images, tmp_path):
    out = tmp_path / "camera.yaml"
    assert_one_line_error(
        run("calibrate", str(board_images), "--board", "9", "--out", str(out)), "9x6"
    )
    assert_one_line_error(
        run("calibrate", str(board_images), "--square", "-1", "--out", str(out)), "square"
    )
    assert_one_line_error(
        run("calibrate", str(board_images), "--max-view-error", "0", "--out", str(out)),
        "max-view-error",
    )
    assert_one_line_error(
        run("calibrate", str(board_images), "--demo", "--out", str(out)), "not both"
    )
    assert not out.exists()


@pytest.mark.data
def test_real_left_camera_json(dataset, tmp_path):
    folder = dataset("opencv_chessboard_left_right")
    out = tmp_path / "left.yaml"
    result = run(
        "calibrate",
        str(folder / "left*.jpg"),
        "--fix-aspect",
        "--out",
        str(out),
        "--json",
        "--max-view-error",
        "1.0",
    )
    assert result.exit_code == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["views_rejected"] == ["left02.jpg"]  # OpenCV's reference outlier, 1.18 px
    assert report["views_used"] == 12
    assert report["rms_px"] < 0.3
