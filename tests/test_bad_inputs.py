"""Bad input never crashes and never leaves anything behind: a table of cases over every command.

Each case runs the real console entry (``python -m quadavoid.cli``) in a fresh working folder
and asserts the CLI's promise: exit code 2, exactly one non-empty line on stderr, no traceback,
and the working folder exactly as it was (an existing output folder and file are planted in it
so that "nothing replaced" is checked too). Inputs are made by the fixtures below; cases that
need the real datasets skip without them.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.conftest import data_root

pytestmark = pytest.mark.slow

EXISTING_DIR = "existing_out"
EXISTING_FILE = "existing.yaml"


def _camera_yaml(path: Path, width: int = 640, height: int = 480) -> None:
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", width)
    fs.write("image_height", height)
    fs.write("camera_matrix", np.array([[400.0, 0, 319.5], [0, 400.0, 239.5], [0, 0, 1]]))
    fs.write("distortion_coefficients", np.zeros((1, 5)))
    fs.release()


def _texture(rng: np.random.Generator, width: int, height: int) -> np.ndarray:
    small = rng.integers(0, 255, (height // 8, width // 8), dtype=np.uint8)
    return cv2.resize(small, (width, height), interpolation=cv2.INTER_CUBIC)


SCENE_HEAD = """
name = "bad"
description = "a bad scene"
seed = 1

[camera]
width = 640
height = 480
fx = {fx}
fy = 400.0
cx = 319.5
cy = 239.5
dist = [0.0, 0.0, 0.0, 0.0, 0.0]

[path]
start = {start}
goal = {goal}
frames = 10
yaw_deg = 0.0

[[corridor]]
start = [-4.0, -4.0]
end = [24.0, 24.0]
width = 12.0
height = 7.0
"""

BOX_AT = """
[[box]]
name = "box"
center = {center}
size = [2.0, 2.0, 4.0]
yaw_deg = 0.0
"""


def _scene(fx="400.0", start="[0.0, 0.0, 3.0]", goal="[20.0, 20.0, 3.0]", box=None, extra=""):
    text = SCENE_HEAD.format(fx=fx, start=start, goal=goal)
    if box is not None:
        text += BOX_AT.format(center=box)
    return text + extra


def _distribution(**changes: str) -> str:
    """The default distribution file with some lines replaced (key = value)."""
    from quadavoid.datasets.campaign import distribution_file

    lines = distribution_file("default").read_text().splitlines()
    out = []
    for line in lines:
        key = line.split("=")[0].strip()
        out.append(f"{key} = {changes.pop(key)}" if key in changes else line)
    out.extend(f"{k} = {v}" for k, v in changes.items())  # keys the file lacks
    return "\n".join(out) + "\n"


@pytest.fixture(scope="module")
def fx(tmp_path_factory) -> Path:
    """A folder of inputs, good and bad, that the cases refer to as {fx}/NAME."""
    root = tmp_path_factory.mktemp("inputs")
    rng = np.random.default_rng(0)
    (root / "images").mkdir()
    for i in range(3):
        cv2.imwrite(str(root / "images" / f"{i:04d}.png"), _texture(rng, 640, 480))
    (root / "one_image").mkdir()
    cv2.imwrite(str(root / "one_image" / "0000.png"), _texture(rng, 640, 480))
    (root / "mixed").mkdir()
    cv2.imwrite(str(root / "mixed" / "0000.png"), _texture(rng, 640, 480))
    cv2.imwrite(str(root / "mixed" / "0001.png"), _texture(rng, 320, 240))
    (root / "textpngs").mkdir()
    for i in range(3):
        (root / "textpngs" / f"{i:04d}.png").write_text("not an image\n")
    (root / "empty_dir").mkdir()
    _camera_yaml(root / "camera.yaml")
    (root / "notyaml.yaml").write_text("camera: [unclosed\n  - x: {\n")
    (root / "binary.yaml").write_bytes(bytes(range(256)) * 4)
    (root / "text.png").write_text("hello\n")
    good = cv2.imencode(".jpg", _texture(rng, 640, 480))[1].tobytes()
    (root / "truncated.jpg").write_bytes(good[: len(good) // 3])
    (root / "fake.rrd").write_text("this is not a recording\n")
    (root / "plain_file").write_text("a file, not a folder\n")
    (root / "weird[/x]name").mkdir(parents=True)
    # Scene files.
    (root / "bad_fx.toml").write_text(_scene(fx='"fourhundred"'))
    (root / "nan_fx.toml").write_text(_scene(fx="nan"))
    (root / "start_in_box.toml").write_text(_scene(box="[0.0, 0.0, 2.0]"))
    (root / "goal_in_box.toml").write_text(_scene(box="[20.0, 20.0, 2.0]"))
    (root / "start_is_goal.toml").write_text(_scene(goal="[0.0, 0.0, 3.0]"))
    (root / "unknown_key.toml").write_text(_scene(extra="\n[path2]\nx = 1\n"))
    (root / "broken.toml").write_text("name = \n[camera\n")
    (root / "short_vector.toml").write_text(_scene(start="[0.0, 3.0]"))
    (root / "dup_key.toml").write_text(_scene() + 'name = "again"\n')
    # Campaign distributions.
    (root / "dist_nan.toml").write_text(_distribution(pole_fraction="nan"))
    (root / "dist_prob.toml").write_text(_distribution(pole_fraction="1.5"))
    (root / "dist_range.toml").write_text(_distribution(obstacles="[3, 1]"))
    (root / "dist_unknown.toml").write_text(_distribution(colour='"red"'))
    (root / "dist_base.toml").write_text(_distribution(base='"no_such_scene"'))
    text = _distribution()
    (root / "dist_dropout.toml").write_text(
        text.replace("dropout = [0.1, 0.4]", "dropout = [0.5, 1.5]")
    )
    (root / "dist_negwidth.toml").write_text(text.replace("width = [1.0, 3.0]", "width = [-1, 3]"))
    # Chessboard views with one truncated among them (real photos when available).
    shared = data_root()
    chess = root / "chess"
    chess.mkdir()
    if shared is not None and (shared / "opencv_chessboard_left_right").is_dir():
        for p in sorted((shared / "opencv_chessboard_left_right").glob("left0*.jpg"))[:5]:
            shutil.copy(p, chess / p.name)
        data = (chess / "left01.jpg").read_bytes()
        (chess / "left01.jpg").write_bytes(data[: len(data) // 2])
    # EuRoC layout with a timestamp that is not a number.
    if shared is not None and (shared / "euroc_V1_01_easy_static_sample").is_dir():
        euroc = root / "euroc_bad"
        shutil.copytree(shared / "euroc_V1_01_easy_static_sample", euroc)
        csv = euroc / "mav0" / "cam0" / "data.csv"
        lines = csv.read_text().splitlines()
        row = next(i for i, line in enumerate(lines) if line and not line.startswith("#"))
        lines[row] = "notanumber," + lines[row].split(",", 1)[1]
        csv.write_text("\n".join(lines) + "\n")
    return root


def _kitti() -> str | None:
    root = data_root()
    path = None if root is None else root / "kitti_odometry_07_frames0000-0059"
    return str(path) if path is not None and path.is_dir() else None


# (id, argv). {fx} is the inputs folder, {kitti} the KITTI chunk, {out} a new output path,
# {dir} the planted existing output folder, {file} the planted existing file.
CASES: list[tuple[str, list[str]]] = [
    # --- global -------------------------------------------------------------------------
    ("unknown-command", ["flyy"]),
    ("unknown-option", ["fly", "--bogus", "--out", "{out}"]),
    ("option-missing-value", ["fly", "--out"]),
    ("int-option-not-int", ["campaign", "--scenes", "many", "--out", "{out}"]),
    ("float-option-not-float", ["fly", "--cruise-speed", "fast", "--out", "{out}"]),
    # --- calibrate ----------------------------------------------------------------------
    ("calib-nothing", ["calibrate", "--out", "{out}.yaml"]),
    ("calib-missing-image", ["calibrate", "{fx}/nope.jpg", "--out", "{out}.yaml"]),
    ("calib-empty-folder", ["calibrate", "{fx}/empty_dir", "--out", "{out}.yaml"]),
    ("calib-text-as-image", ["calibrate", "{fx}/text.png", "--out", "{out}.yaml"]),
    ("calib-truncated-jpeg", ["calibrate", "{fx}/truncated.jpg", "--out", "{out}.yaml"]),
    ("calib-truncated-among-views", ["calibrate", "{fx}/chess", "--out", "{out}.yaml"]),
    ("calib-board-one-number", ["calibrate", "--demo", "--board", "9", "--out", "{out}.yaml"]),
    ("calib-board-zero", ["calibrate", "--demo", "--board", "0x6", "--out", "{out}.yaml"]),
    ("calib-board-letters", ["calibrate", "--demo", "--board", "axb", "--out", "{out}.yaml"]),
    ("calib-board-negative", ["calibrate", "--demo", "--board", "-9x6", "--out", "{out}.yaml"]),
    ("calib-square-zero", ["calibrate", "--demo", "--square", "0", "--out", "{out}.yaml"]),
    ("calib-square-negative", ["calibrate", "--demo", "--square", "-1", "--out", "{out}.yaml"]),
    ("calib-square-nan", ["calibrate", "--demo", "--square", "nan", "--out", "{out}.yaml"]),
    ("calib-square-inf", ["calibrate", "--demo", "--square", "inf", "--out", "{out}.yaml"]),
    (
        "calib-max-view-error-neg",
        ["calibrate", "--demo", "--max-view-error", "-1", "--out", "{out}.yaml"],
    ),
    (
        "calib-max-view-error-nan",
        ["calibrate", "--demo", "--max-view-error", "nan", "--out", "{out}.yaml"],
    ),
    ("calib-demo-and-images", ["calibrate", "--demo", "{fx}/images", "--out", "{out}.yaml"]),
    ("calib-out-exists", ["calibrate", "--demo", "--out", "{file}"]),
    ("calib-out-in-proc", ["calibrate", "--demo", "--out", "/proc/quadavoid/camera.yaml"]),
    ("calib-out-under-file", ["calibrate", "--demo", "--out", "{fx}/plain_file/camera.yaml"]),
    ("calib-out-is-dir-force", ["calibrate", "--demo", "--out", "{dir}", "--force"]),
    ("calib-out-markup-path", ["calibrate", "{fx}/weird[/x]name", "--out", "{out}.yaml"]),
    ("calib-json-nothing", ["calibrate", "--json", "--out", "{out}.yaml"]),
    # --- dataset list / info / verify -----------------------------------------------------
    ("list-extra-arg", ["dataset", "list", "extra"]),
    ("info-missing", ["dataset", "info", "{fx}/nope"]),
    ("info-file", ["dataset", "info", "{fx}/plain_file"]),
    ("info-empty", ["dataset", "info", "{fx}/empty_dir"]),
    ("info-bad-format", ["dataset", "info", "{fx}/images", "--format", "bogus"]),
    ("info-text-images", ["dataset", "info", "{fx}/textpngs", "--camera", "{fx}/camera.yaml"]),
    ("info-camera-missing", ["dataset", "info", "{fx}/images", "--camera", "{fx}/nope.yaml"]),
    ("info-camera-not-yaml", ["dataset", "info", "{fx}/images", "--camera", "{fx}/notyaml.yaml"]),
    ("info-camera-binary", ["dataset", "info", "{fx}/images", "--camera", "{fx}/binary.yaml"]),
    ("info-camera-is-image", ["dataset", "info", "{fx}/images", "--camera", "{fx}/text.png"]),
    ("info-euroc-bad-timestamp", ["dataset", "info", "{fx}/euroc_bad"]),
    ("verify-missing", ["dataset", "verify", "{fx}/nope"]),
    ("verify-empty", ["dataset", "verify", "{fx}/empty_dir"]),
    ("verify-text-images", ["dataset", "verify", "{fx}/textpngs", "--camera", "{fx}/camera.yaml"]),
    ("verify-markup-path", ["dataset", "verify", "{fx}/weird[/x]name"]),
    # --- dataset fetch --------------------------------------------------------------------
    ("fetch-unknown", ["dataset", "fetch", "no-such-dataset", "--data-dir", "{out}"]),
    ("fetch-data-dir-file", ["dataset", "fetch", "middlebury-templering", "--data-dir", "{file}"]),
    (
        "fetch-bad-mirror-protocol",
        [
            "dataset",
            "fetch",
            "middlebury-templering",
            "--data-dir",
            "{out}",
            "--mirror",
            "gopher://127.0.0.1/x",
            "--allow-unverified",
        ],
    ),
    (
        "fetch-mirror-refused",
        [
            "dataset",
            "fetch",
            "middlebury-templering",
            "--data-dir",
            "{out}",
            "--mirror",
            "http://127.0.0.1:9/",
            "--allow-unverified",
        ],
    ),
    (
        "fetch-unverified",
        ["dataset", "fetch", "middlebury-templering", "--data-dir", "{out}"],
    ),
    # --- dataset import -------------------------------------------------------------------
    ("import-missing", ["dataset", "import", "{fx}/nope", "--out", "{out}"]),
    ("import-file", ["dataset", "import", "{fx}/plain_file", "--out", "{out}"]),
    ("import-empty", ["dataset", "import", "{fx}/empty_dir", "--out", "{out}"]),
    ("import-no-camera", ["dataset", "import", "{fx}/images", "--out", "{out}"]),
    ("import-format", ["dataset", "import", "{fx}/images", "--format", "zip", "--out", "{out}"]),
    (
        "import-camera-not-yaml",
        ["dataset", "import", "{fx}/images", "--camera", "{fx}/notyaml.yaml", "--out", "{out}"],
    ),
    (
        "import-out-exists",
        ["dataset", "import", "{fx}/images", "--camera", "{fx}/camera.yaml", "--out", "{dir}"],
    ),
    (
        "import-out-file",
        ["dataset", "import", "{fx}/images", "--camera", "{fx}/camera.yaml", "--out", "{file}"],
    ),
    (
        "import-out-in-proc",
        [
            "dataset",
            "import",
            "{fx}/images",
            "--camera",
            "{fx}/camera.yaml",
            "--out",
            "/proc/quadavoid/scene",
        ],
    ),
    (
        "import-text-images",
        ["dataset", "import", "{fx}/textpngs", "--camera", "{fx}/camera.yaml", "--out", "{out}"],
    ),
    ("import-euroc-bad", ["dataset", "import", "{fx}/euroc_bad", "--out", "{out}"]),
    # --- dataset synth --------------------------------------------------------------------
    ("synth-noise-negative", ["dataset", "synth", "--noise", "-1", "--out", "{out}"]),
    ("synth-noise-nan", ["dataset", "synth", "--noise", "nan", "--out", "{out}"]),
    ("synth-noise-inf", ["dataset", "synth", "--noise", "inf", "--out", "{out}"]),
    ("synth-blur-negative", ["dataset", "synth", "--blur", "-1", "--out", "{out}"]),
    ("synth-blur-nan", ["dataset", "synth", "--blur", "nan", "--out", "{out}"]),
    ("synth-frames-one", ["dataset", "synth", "--frames", "1", "--out", "{out}"]),
    ("synth-frames-zero", ["dataset", "synth", "--frames", "0", "--out", "{out}"]),
    ("synth-frames-negative", ["dataset", "synth", "--frames", "-3", "--out", "{out}"]),
    ("synth-seed-negative", ["dataset", "synth", "--seed", "-1", "--out", "{out}"]),
    ("synth-scene-unknown", ["dataset", "synth", "--scene", "forest9", "--out", "{out}"]),
    (
        "synth-scene-missing-file",
        ["dataset", "synth", "--scene", "{fx}/nope.toml", "--out", "{out}"],
    ),
    ("synth-scene-broken", ["dataset", "synth", "--scene", "{fx}/broken.toml", "--out", "{out}"]),
    ("synth-scene-bad-fx", ["dataset", "synth", "--scene", "{fx}/bad_fx.toml", "--out", "{out}"]),
    ("synth-scene-nan-fx", ["dataset", "synth", "--scene", "{fx}/nan_fx.toml", "--out", "{out}"]),
    (
        "synth-scene-start-in-box",
        ["dataset", "synth", "--scene", "{fx}/start_in_box.toml", "--out", "{out}"],
    ),
    (
        "synth-scene-goal-in-box",
        ["dataset", "synth", "--scene", "{fx}/goal_in_box.toml", "--out", "{out}"],
    ),
    (
        "synth-scene-start-is-goal",
        ["dataset", "synth", "--scene", "{fx}/start_is_goal.toml", "--out", "{out}"],
    ),
    (
        "synth-scene-unknown-key",
        ["dataset", "synth", "--scene", "{fx}/unknown_key.toml", "--out", "{out}"],
    ),
    (
        "synth-scene-short-vector",
        ["dataset", "synth", "--scene", "{fx}/short_vector.toml", "--out", "{out}"],
    ),
    ("synth-scene-dup-key", ["dataset", "synth", "--scene", "{fx}/dup_key.toml", "--out", "{out}"]),
    ("synth-scene-is-dir", ["dataset", "synth", "--scene", "{fx}/empty_dir", "--out", "{out}"]),
    ("synth-out-exists", ["dataset", "synth", "--out", "{dir}"]),
    ("synth-out-file", ["dataset", "synth", "--out", "{file}"]),
    ("synth-out-in-proc", ["dataset", "synth", "--out", "/proc/quadavoid/scene"]),
    ("synth-out-under-file", ["dataset", "synth", "--out", "{fx}/plain_file/scene"]),
    # --- fly --------------------------------------------------------------------------------
    ("fly-scene-unknown", ["fly", "--scene", "forest9", "--out", "{out}"]),
    ("fly-scene-missing-toml", ["fly", "--scene", "{fx}/nope.toml", "--out", "{out}"]),
    ("fly-scene-broken", ["fly", "--scene", "{fx}/broken.toml", "--out", "{out}"]),
    ("fly-scene-bad-fx", ["fly", "--scene", "{fx}/bad_fx.toml", "--out", "{out}"]),
    ("fly-start-in-box", ["fly", "--scene", "{fx}/start_in_box.toml", "--out", "{out}"]),
    ("fly-goal-in-box", ["fly", "--scene", "{fx}/goal_in_box.toml", "--out", "{out}"]),
    ("fly-start-is-goal", ["fly", "--scene", "{fx}/start_is_goal.toml", "--out", "{out}"]),
    ("fly-vision-unknown", ["fly", "--vision", "sonar", "--out", "{out}"]),
    ("fly-controller-unknown", ["fly", "--controller", "magic", "--out", "{out}"]),
    ("fly-controller-empty", ["fly", "--controller", "", "--out", "{out}"]),
    ("fly-wind-unknown", ["fly", "--wind", "hurricane", "--out", "{out}"]),
    ("fly-wind-speed-negative", ["fly", "--wind", "gusts", "--wind-speed", "-1", "--out", "{out}"]),
    ("fly-wind-speed-nan", ["fly", "--wind", "constant", "--wind-speed", "nan", "--out", "{out}"]),
    ("fly-cruise-zero", ["fly", "--cruise-speed", "0", "--out", "{out}"]),
    ("fly-cruise-negative", ["fly", "--cruise-speed", "-1.5", "--out", "{out}"]),
    ("fly-cruise-nan", ["fly", "--cruise-speed", "nan", "--out", "{out}"]),
    ("fly-camera-rate-zero", ["fly", "--camera-rate", "0", "--out", "{out}"]),
    ("fly-camera-rate-inf", ["fly", "--camera-rate", "inf", "--out", "{out}"]),
    ("fly-timeout-zero", ["fly", "--timeout", "0", "--out", "{out}"]),
    ("fly-timeout-nan", ["fly", "--timeout", "nan", "--out", "{out}"]),
    ("fly-seed-negative", ["fly", "--seed", "-1", "--out", "{out}"]),
    ("fly-out-exists", ["fly", "--scene", "empty", "--out", "{dir}"]),
    ("fly-out-file", ["fly", "--scene", "empty", "--out", "{file}"]),
    ("fly-out-in-proc", ["fly", "--scene", "empty", "--out", "/proc/quadavoid/flight"]),
    ("fly-out-under-file", ["fly", "--scene", "empty", "--out", "{fx}/plain_file/flight"]),
    (
        "fly-rerun-in-proc",
        ["fly", "--scene", "empty", "--out", "{out}", "--rerun", "/proc/quadavoid/f.rrd"],
    ),
    ("fly-rerun-under-file", ["fly", "--out", "{out}", "--rerun", "{fx}/plain_file/f.rrd"]),
    ("fly-rerun-exists", ["fly", "--out", "{out}", "--rerun", "{file}"]),
    (
        "fly-real-frames-reversed",
        ["fly", "--scene", "{kitti}", "--frames", "4:2", "--out", "{out}"],
    ),
    ("fly-real-frames-equal", ["fly", "--scene", "{kitti}", "--frames", "3:3", "--out", "{out}"]),
    ("fly-real-frames-letters", ["fly", "--scene", "{kitti}", "--frames", "a:b", "--out", "{out}"]),
    ("fly-real-frames-range", ["fly", "--scene", "{kitti}", "--frames", "0:999", "--out", "{out}"]),
    (
        "fly-real-goal-distance-neg",
        ["fly", "--scene", "{kitti}", "--goal-distance", "-5", "--out", "{out}"],
    ),
    (
        "fly-real-goal-distance-nan",
        ["fly", "--scene", "{kitti}", "--goal-distance", "nan", "--out", "{out}"],
    ),
    ("fly-real-goal-short", ["fly", "--scene", "{kitti}", "--goal", "1,2", "--out", "{out}"]),
    ("fly-real-goal-letters", ["fly", "--scene", "{kitti}", "--goal", "a,b,c", "--out", "{out}"]),
    ("fly-real-goal-nan", ["fly", "--scene", "{kitti}", "--goal", "nan,0,3", "--out", "{out}"]),
    ("fly-real-baseline-neg", ["fly", "--scene", "{kitti}", "--baseline", "-1", "--out", "{out}"]),
    ("fly-real-baseline-zero", ["fly", "--scene", "{kitti}", "--baseline", "0", "--out", "{out}"]),
    ("fly-real-empty-folder", ["fly", "--scene", "{fx}/empty_dir", "--out", "{out}"]),
    ("fly-real-one-image", ["fly", "--scene", "{fx}/one_image", "--out", "{out}"]),
    ("fly-real-no-camera", ["fly", "--scene", "{fx}/images", "--out", "{out}"]),
    # --- campaign -------------------------------------------------------------------------
    ("campaign-scenes-zero", ["campaign", "--scenes", "0", "--out", "{out}"]),
    ("campaign-scenes-negative", ["campaign", "--scenes", "-3", "--out", "{out}"]),
    ("campaign-controllers-empty", ["campaign", "--controllers", "", "--out", "{out}"]),
    ("campaign-controllers-commas", ["campaign", "--controllers", ",,", "--out", "{out}"]),
    (
        "campaign-controllers-unknown",
        ["campaign", "--controllers", "fuzzy,magic", "--out", "{out}"],
    ),
    ("campaign-controllers-dup", ["campaign", "--controllers", "fuzzy,fuzzy", "--out", "{out}"]),
    ("campaign-vision-unknown", ["campaign", "--vision", "sonar", "--out", "{out}"]),
    ("campaign-workers-zero", ["campaign", "--workers", "0", "--out", "{out}"]),
    ("campaign-workers-negative", ["campaign", "--workers", "-2", "--out", "{out}"]),
    ("campaign-seed-negative", ["campaign", "--seed", "-1", "--out", "{out}"]),
    ("campaign-dist-unknown", ["campaign", "--distribution", "nosuch", "--out", "{out}"]),
    ("campaign-dist-missing", ["campaign", "--distribution", "{fx}/nope.toml", "--out", "{out}"]),
    ("campaign-dist-broken", ["campaign", "--distribution", "{fx}/broken.toml", "--out", "{out}"]),
    ("campaign-dist-nan", ["campaign", "--distribution", "{fx}/dist_nan.toml", "--out", "{out}"]),
    ("campaign-dist-prob", ["campaign", "--distribution", "{fx}/dist_prob.toml", "--out", "{out}"]),
    (
        "campaign-dist-range",
        ["campaign", "--distribution", "{fx}/dist_range.toml", "--out", "{out}"],
    ),
    (
        "campaign-dist-dropout",
        ["campaign", "--distribution", "{fx}/dist_dropout.toml", "--out", "{out}"],
    ),
    (
        "campaign-dist-unknown-key",
        ["campaign", "--distribution", "{fx}/dist_unknown.toml", "--out", "{out}"],
    ),
    (
        "campaign-dist-base",
        ["campaign", "--distribution", "{fx}/dist_base.toml", "--out", "{out}"],
    ),
    (
        "campaign-dist-negwidth",
        ["campaign", "--distribution", "{fx}/dist_negwidth.toml", "--out", "{out}"],
    ),
    ("campaign-out-exists", ["campaign", "--scenes", "1", "--out", "{dir}"]),
    ("campaign-out-file", ["campaign", "--scenes", "1", "--out", "{file}"]),
    ("campaign-out-in-proc", ["campaign", "--scenes", "1", "--out", "/proc/quadavoid/c"]),
    # --- fuzzy ----------------------------------------------------------------------------
    ("fuzzy-nothing", ["fuzzy"]),
    ("fuzzy-eval-dup", ["fuzzy", "--eval", "d=3,d=4,theta=10"]),
    ("fuzzy-eval-missing-theta", ["fuzzy", "--eval", "d=3"]),
    ("fuzzy-eval-unknown-key", ["fuzzy", "--eval", "d=3,phi=1"]),
    ("fuzzy-eval-not-number", ["fuzzy", "--eval", "d=three,theta=1"]),
    ("fuzzy-eval-no-equals", ["fuzzy", "--eval", "3,20"]),
    ("fuzzy-eval-nan", ["fuzzy", "--eval", "d=nan,theta=1"]),
    ("fuzzy-eval-inf", ["fuzzy", "--eval", "d=3,theta=inf"]),
    ("fuzzy-turn-unknown", ["fuzzy", "--eval", "d=3,theta=10", "--turn", "up"]),
    ("fuzzy-plot-is-file", ["fuzzy", "--plot", "--out", "{file}"]),
    ("fuzzy-plot-in-proc", ["fuzzy", "--plot", "--out", "/proc/quadavoid/figs"]),
    ("fuzzy-surface-in-proc", ["fuzzy", "--surface", "/proc/quadavoid/s.csv"]),
    ("fuzzy-surface-exists", ["fuzzy", "--surface", "{file}"]),
    # --- reconstruct ----------------------------------------------------------------------
    ("recon-missing", ["reconstruct", "{fx}/nope", "--out", "{out}"]),
    ("recon-file", ["reconstruct", "{fx}/plain_file", "--out", "{out}"]),
    ("recon-empty", ["reconstruct", "{fx}/empty_dir", "--out", "{out}"]),
    ("recon-no-camera", ["reconstruct", "{fx}/images", "--out", "{out}"]),
    (
        "recon-one-image",
        ["reconstruct", "{fx}/one_image", "--camera", "{fx}/camera.yaml", "--out", "{out}"],
    ),
    (
        "recon-mixed-sizes",
        ["reconstruct", "{fx}/mixed", "--camera", "{fx}/camera.yaml", "--out", "{out}"],
    ),
    (
        "recon-text-images",
        ["reconstruct", "{fx}/textpngs", "--camera", "{fx}/camera.yaml", "--out", "{out}"],
    ),
    ("recon-camera-missing", ["reconstruct", "{fx}/images", "--camera", "{fx}/nope.yaml"]),
    ("recon-camera-not-yaml", ["reconstruct", "{fx}/images", "--camera", "{fx}/notyaml.yaml"]),
    ("recon-camera-binary", ["reconstruct", "{fx}/images", "--camera", "{fx}/binary.yaml"]),
    ("recon-pairs-reversed", ["reconstruct", "{kitti}", "--frames", "3:1", "--out", "{out}"]),
    ("recon-pairs-equal", ["reconstruct", "{kitti}", "--frames", "2:2", "--out", "{out}"]),
    ("recon-pairs-range", ["reconstruct", "{kitti}", "--frames", "0:999", "--out", "{out}"]),
    ("recon-pairs-word", ["reconstruct", "{kitti}", "--frames", "some", "--out", "{out}"]),
    ("recon-step-zero", ["reconstruct", "{kitti}", "--step", "0", "--out", "{out}"]),
    ("recon-step-negative", ["reconstruct", "{kitti}", "--step", "-1", "--out", "{out}"]),
    ("recon-method-unknown", ["reconstruct", "{kitti}", "--method", "magic", "--out", "{out}"]),
    ("recon-max-error-zero", ["reconstruct", "{kitti}", "--max-error", "0", "--out", "{out}"]),
    ("recon-max-error-nan", ["reconstruct", "{kitti}", "--max-error", "nan", "--out", "{out}"]),
    ("recon-baseline-negative", ["reconstruct", "{kitti}", "--baseline", "-1", "--out", "{out}"]),
    ("recon-baseline-nan", ["reconstruct", "{kitti}", "--baseline", "nan", "--out", "{out}"]),
    ("recon-attitude-short", ["reconstruct", "{kitti}", "--attitude", "1,2", "--out", "{out}"]),
    ("recon-attitude-nan", ["reconstruct", "{kitti}", "--attitude", "nan,0,0", "--out", "{out}"]),
    ("recon-position-letters", ["reconstruct", "{kitti}", "--position", "a,b,c", "--out", "{out}"]),
    ("recon-check-unknown", ["reconstruct", "{kitti}", "--check", "colmap", "--out", "{out}"]),
    (
        "recon-max-features-neg",
        ["reconstruct", "{kitti}", "--max-features", "-1", "--out", "{out}"],
    ),
    (
        "recon-contrast-negative",
        ["reconstruct", "{kitti}", "--contrast-threshold", "-1", "--out", "{out}"],
    ),
    (
        "recon-contrast-nan",
        ["reconstruct", "{kitti}", "--contrast-threshold", "nan", "--out", "{out}"],
    ),
    ("recon-first-octave", ["reconstruct", "{kitti}", "--first-octave", "5", "--out", "{out}"]),
    ("recon-seed-negative", ["reconstruct", "{kitti}", "--seed", "-1", "--out", "{out}"]),
    ("recon-out-exists", ["reconstruct", "{kitti}", "--frames", "0:1", "--out", "{dir}"]),
    ("recon-out-file", ["reconstruct", "{kitti}", "--frames", "0:1", "--out", "{file}"]),
    (
        "recon-out-in-proc",
        ["reconstruct", "{kitti}", "--frames", "0:1", "--out", "/proc/quadavoid/rec"],
    ),
    (
        "recon-rerun-in-proc",
        ["reconstruct", "{kitti}", "--frames", "0:1", "--rerun", "/proc/quadavoid/r.rrd"],
    ),
    ("recon-rerun-exists", ["reconstruct", "{kitti}", "--frames", "0:1", "--rerun", "{file}"]),
    # --- view -----------------------------------------------------------------------------
    ("view-missing", ["view", "{fx}/nope.rrd"]),
    ("view-not-rrd", ["view", "{fx}/fake.rrd", "--web"]),
    ("view-dir", ["view", "{fx}/empty_dir", "--web"]),
    ("view-no-display", ["view", "{fx}/fake.rrd"]),
]


def _fill(argv: list[str], fx: Path, cwd: Path) -> list[str] | None:
    kitti = _kitti()
    out = []
    for a in argv:
        if "{kitti}" in a:
            if kitti is None:
                return None
            a = a.replace("{kitti}", kitti)
        a = a.replace("{fx}", str(fx)).replace("{out}", str(cwd / "new_out"))
        a = a.replace("{dir}", str(cwd / EXISTING_DIR)).replace("{file}", str(cwd / EXISTING_FILE))
        out.append(a)
    return out


def _snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    """Every path below ``folder`` (hidden ones too) with its size and modification time."""
    snap = {}
    for dirpath, dirnames, filenames in os.walk(folder):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            st = p.lstat()
            snap[str(p.relative_to(folder))] = (st.st_size, st.st_mtime_ns)
    return snap


def test_the_table_is_large_and_unique():
    ids = [c[0] for c in CASES]
    assert len(ids) == len(set(ids))
    assert len(ids) >= 150


@pytest.mark.parametrize("argv", [c[1] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_exit_2_and_nothing_written(argv, fx, tmp_path):
    cwd = tmp_path / "work"
    (cwd / EXISTING_DIR).mkdir(parents=True)
    (cwd / EXISTING_DIR / "keep.txt").write_text("precious\n")
    (cwd / EXISTING_FILE).write_text("precious: true\n")
    args = _fill(argv, fx, cwd)
    if args is None:
        pytest.skip("needs the KITTI chunk of the real datasets (set QUADAVOID_DATA)")
    if "euroc_bad" in " ".join(args) and not (fx / "euroc_bad").is_dir():
        pytest.skip("needs the EuRoC sample of the real datasets")
    if "{fx}/chess" in " ".join(argv) and not any((fx / "chess").iterdir()):
        pytest.skip("needs the OpenCV chessboard photos of the real datasets")
    before = _snapshot(cwd)
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.update(HOME=str(tmp_path / "home"), QUADAVOID_DEBUG="0", COLUMNS="200")
    proc = subprocess.run(
        [sys.executable, "-m", "quadavoid.cli", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        stdin=subprocess.DEVNULL,
    )
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode == 2, (proc.returncode, proc.stderr, proc.stdout[-500:])
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("error: "), lines[0]
    assert _snapshot(cwd) == before, "the working folder changed"
    if "--json" in args:
        assert '"error"' in proc.stdout
    else:
        assert proc.stdout == "", proc.stdout
