"""The calibrate action: options errors naming fields, the report, the written file, and bad
views named or skipped with a warning each."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from quadavoid.calib import DEMO_CAMERA, CalibrationError, read_camera_yaml, synthetic_views
from quadavoid.calib.actions import CalibrateOptions, calibrate
from quadavoid.errors import OptionsError, OutputExistsError


@pytest.fixture(scope="module")
def board_images(tmp_path_factory) -> Path:
    """Six synthetic chessboard views as PNG files."""
    folder = tmp_path_factory.mktemp("boards")
    assert all(cv2.imwrite(str(folder / v.name), v.gray) for v in synthetic_views(count=6).views)
    return folder


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"square_m": -1.0}, "square_m"),
        ({"square_m": float("nan")}, "square_m"),
        ({"board": (9, 9)}, "board"),
        ({"board": (1, 6)}, "board"),
        ({"board": (9,)}, "board"),
        ({"max_view_error_px": 0.0}, "max_view_error_px"),
        ({"max_view_error_px": float("inf")}, "max_view_error_px"),
        ({"demo": True, "images": (Path("a.png"),)}, "images"),
        ({"images": ["a.png"]}, "images"),
        ({"out": "camera.yaml"}, "out"),
        ({"skip_bad": 1}, "skip_bad"),
    ],
)
def test_options_errors_name_the_field(kwargs, field):
    with pytest.raises(OptionsError) as info:
        CalibrateOptions(**kwargs)
    assert info.value.field == field
    assert str(info.value).startswith(f"{field} ")


def test_demo_report_and_file(tmp_path):
    out = tmp_path / "camera.yaml"
    stages = []
    report = calibrate(
        CalibrateOptions(demo=True, out=out), lambda s, d, t: stages.append((s, d, t))
    )
    assert stages[-1] == ("finding corners", 14, 14)
    doc = report.to_dict()
    assert doc["out"] == str(out) and doc["warnings"] == []
    np.testing.assert_allclose(doc["ground_truth"]["camera_matrix"], DEMO_CAMERA.K)
    assert abs(doc["camera_matrix"][0][0] / DEMO_CAMERA.fx - 1) < 0.003
    np.testing.assert_allclose(read_camera_yaml(out).K, doc["camera_matrix"])
    with pytest.raises(OutputExistsError):
        calibrate(CalibrateOptions(demo=True, out=out))


def test_truncated_view_is_an_error_or_a_warning(board_images, tmp_path):
    bad = tmp_path / "half.jpg"
    good = cv2.imread(str(next(board_images.iterdir())), cv2.IMREAD_GRAYSCALE)
    cv2.imwrite(str(bad), good)
    bad.write_bytes(bad.read_bytes()[:5000])
    out = tmp_path / "camera.yaml"
    options = {"images": (board_images, bad), "out": out}
    with pytest.raises(CalibrationError, match=r"half\.jpg is truncated"):
        calibrate(CalibrateOptions(**options))
    assert not out.exists()
    report = calibrate(CalibrateOptions(**options, skip_bad=True))
    assert report.warnings == (f"skipped {bad}: {bad} is truncated (no JPEG end-of-image marker)",)
    assert report.to_dict()["warnings"] == list(report.warnings)
    assert report.result.views_used == 6 and out.is_file()
