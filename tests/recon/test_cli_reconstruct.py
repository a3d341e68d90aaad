"""`quadavoid reconstruct` end to end: JSON, outputs (PLY, COLMAP, rrd), failures, bad input."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from quadavoid.calib import camera_from_kitti_calib, write_camera_yaml
from quadavoid.cli import app

runner = CliRunner()
KITTI = "kitti_odometry_07_frames0000-0059"


def run(*args: str):
    return runner.invoke(app, ["reconstruct", *map(str, args)])


def assert_one_line_error(result, fragment: str, code: int = 2):
    assert result.exit_code == code, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error:") and fragment in lines[0], lines[0]


@pytest.fixture
def photo_folder(dataset, tmp_path) -> tuple[Path, Path]:
    """A user's plain folder of photos plus the camera.yaml 'quadavoid calibrate' would write."""
    src = dataset(KITTI)
    folder = tmp_path / "corridor"
    folder.mkdir()
    for k in (30, 31, 32):
        shutil.copy(src / "image_0" / f"{k:06d}.png", folder / f"img_{k}.png")
    cam = camera_from_kitti_calib(src / "calib.txt", (1226, 370))
    write_camera_yaml(tmp_path / "camera.yaml", cam)
    return folder, tmp_path / "camera.yaml"


@pytest.mark.slow
@pytest.mark.data
def test_kitti_pair_json_and_all_outputs(dataset, tmp_path):
    out, rrd = tmp_path / "rec", tmp_path / "rec" / "pair.rrd"
    result = run(
        dataset(KITTI),
        "--frames",
        "40:41",
        "--out",
        out,
        "--rerun",
        rrd,
        "--check",
        "pycolmap",
        "--attitude",
        "0,0,45",
        "--position",
        "1,2,1.5",
        "--json",
    )
    assert result.exit_code == 0, result.stderr
    doc = json.loads(result.stdout)
    (p,) = doc["pairs"]
    assert p["status"] == "ok" and p["image1"] == "000040.png" and p["image2"] == "000041.png"
    for key in (
        "num_matches",
        "num_inliers",
        "R_cam2_from_cam1",
        "t_cam2_from_cam1",
        "num_points",
        "reproj_rms_px",
        "time_s",
        "rot_err_deg",
        "trans_dir_err_deg",
        "pycolmap_rot_diff_deg",
        "pycolmap_trans_dir_diff_deg",
        "pycolmap_time_s",
        "pycolmap_pipeline_status",
        "pycolmap_pipeline_time_s",
    ):
        assert p[key] is not None, key
    assert p["rot_err_deg"] < 0.1 and p["trans_dir_err_deg"] < 2.0
    assert p["pycolmap_rot_diff_deg"] < 0.2
    assert p["scale_source"] == "ground truth"
    assert {"ransac", "refine", "match", "total"} <= set(p["time_s"])
    assert doc["summary"]["pairs_ok"] == 1

    import open3d as o3d
    import pycolmap

    folder = out / "pairs" / "0040_0041"
    cloud = o3d.io.read_point_cloud(str(folder / "points.ply"))
    assert len(cloud.points) == p["num_points"] and cloud.has_colors()
    base = np.asarray(o3d.io.read_point_cloud(str(folder / "points_base.ply")).points)
    cam1 = np.asarray(cloud.points)
    # Eq. 6 with yaw 45°: the optical axis (camera z) points along base +y, from (1, 2, 1.5)
    np.testing.assert_allclose(base[:, 1] - 2.0, cam1[:, 2], atol=1e-9)
    rec = pycolmap.Reconstruction(str(folder / "colmap"))
    assert rec.num_images() == 2 and rec.num_points3D() == p["num_points"]
    assert rec.compute_mean_reprojection_error() < 1.0
    assert rrd.stat().st_size > 10_000
    assert rrd.read_bytes()[:4] == b"RRF2"  # rerun's .rrd stream header
    saved = json.loads((out / "reconstruction.json").read_text())
    assert saved["pairs"][0]["R_cam2_from_cam1"] == p["R_cam2_from_cam1"]

    again = run(dataset(KITTI), "--frames", "40:41", "--out", out)
    assert_one_line_error(again, "already exists")
    assert run(dataset(KITTI), "--frames", "40:41", "--out", out, "--force").exit_code == 0


@pytest.mark.data
def test_plain_photo_folder_with_camera_yaml(photo_folder):
    folder, camera = photo_folder
    # three frames: one sequence model by default, its scale from --baseline
    result = run(folder, "--camera", camera, "--baseline", "0.6", "--json")
    assert result.exit_code == 0, result.stderr
    doc = json.loads(result.stdout)
    assert doc["registered"] == 3 and len(doc["segments"]) == 1
    assert doc["segments"][0]["scale_source"] == "baseline_m"
    assert doc["segments"][0]["scale_m"] == 0.6 and "ate_rmse_m" not in doc
    result = run(
        folder, "--camera", camera, "--mode", "pairs", "--baseline", "0.6", "--method", "paper",
        "--json",
    )  # fmt: skip
    assert result.exit_code == 0, result.stderr
    doc = json.loads(result.stdout)
    assert [p["status"] for p in doc["pairs"]] == ["ok", "ok"]
    for p in doc["pairs"]:
        assert p["scale_source"] == "baseline_m" and p["rot_err_deg"] is None
        assert np.linalg.norm(p["t_cam2_from_cam1_m"]) == pytest.approx(0.6)
    human = run(folder, "--camera", camera, "--frames", "all")
    assert human.exit_code == 0 and "3 pairs ok, 0 uncertain, 0 failed" in human.stdout


@pytest.mark.data
def test_identical_frames_fail_with_reason_and_exit_1(dataset, tmp_path):
    src = dataset(KITTI)
    folder = tmp_path / "static"
    folder.mkdir()
    for name in ("a.png", "b.png"):
        shutil.copy(src / "image_0" / "000010.png", folder / name)
    write_camera_yaml(
        tmp_path / "cam.yaml", camera_from_kitti_calib(src / "calib.txt", (1226, 370))
    )
    result = run(folder, "--camera", tmp_path / "cam.yaml", "--json")
    assert_one_line_error(result, "no parallax", code=1)
    doc = json.loads(result.stdout)
    assert doc["pairs"][0]["status"] == "failed"
    assert doc["pairs"][0]["reason"].startswith("no parallax")


def test_bad_input_is_one_red_line(tmp_path):
    assert_one_line_error(run(tmp_path / "missing"), "not found")
    folder = tmp_path / "imgs"
    folder.mkdir()
    rng = np.random.default_rng(0)
    import cv2

    for k in range(2):
        cv2.imwrite(str(folder / f"{k}.png"), rng.integers(0, 255, (60, 80), dtype=np.uint8))
    cam = tmp_path / "cam.yaml"
    write_camera_yaml(cam, camera_from_kitti_calib_like(80, 60))
    assert_one_line_error(run(folder, "--camera", cam, "--frames", "0:9"), "is not two frames")
    assert_one_line_error(
        run(folder, "--camera", cam, "--frames", "1:0"), "--frames expects I:J with 0 <= I < J"
    )
    assert_one_line_error(run(folder, "--camera", cam, "--frames", "x"), "--frames expects I:J")
    assert_one_line_error(run(folder, "--camera", cam, "--attitude", "1,2"), "--attitude")
    assert_one_line_error(run(folder, "--camera", cam, "--method", "colmap"), "--method")
    assert_one_line_error(run(folder, "--camera", cam, "--check", "opencv"), "--check")
    assert_one_line_error(run(folder, "--camera", cam, "--attitude", "0,0,0"), "go together")
    assert_one_line_error(run(folder, "--camera", cam, "--baseline", "-1"), "--baseline")
    assert_one_line_error(run(folder, "--camera", cam, "--baseline", "nan"), "--baseline")
    assert_one_line_error(run(folder, "--camera", cam, "--first-octave", "1"), "--first-octave")
    assert_one_line_error(run(folder, "--camera", cam, "--max-features", "-5"), "--max-features")
    assert_one_line_error(
        run(folder, "--camera", cam, "--contrast-threshold", "0"), "--contrast-threshold"
    )
    assert_one_line_error(run(folder, "--camera", cam, "--step", "0"), "--step")
    assert list(tmp_path.iterdir()) == [folder, cam] or sorted(tmp_path.iterdir()) == sorted(
        [folder, cam]
    )  # nothing written


@pytest.mark.data
def test_feature_options_reach_sift_and_the_report(photo_folder):
    folder, cam = photo_folder
    docs = {}
    for octave in ("-1", "0"):
        result = run(folder, "--camera", cam, "--frames", "0:1", "--first-octave", octave, "--json")
        assert result.exit_code == 0, result.stderr
        docs[octave] = json.loads(result.stdout)
    assert docs["0"]["options"]["first_octave"] == 0
    assert docs["-1"]["options"]["first_octave"] == -1
    fine, coarse = docs["-1"]["pairs"][0], docs["0"]["pairs"][0]
    assert coarse["status"] == fine["status"] == "ok"
    assert coarse["num_matches"] < 0.6 * fine["num_matches"]  # octave -1's keypoints are gone
    capped = run(folder, "--camera", cam, "--frames", "0:1", "--max-features", "300", "--json")
    doc = json.loads(capped.stdout)
    assert doc["options"]["max_features"] == 300
    assert doc["pairs"][0]["num_matches"] <= 300


def camera_from_kitti_calib_like(w: int, h: int):
    from quadavoid.calib import Camera

    return Camera(np.array([[100.0, 0, w / 2], [0, 100.0, h / 2], [0, 0, 1]]), np.zeros(0), w, h)


def test_help_has_examples():
    result = runner.invoke(app, ["reconstruct", "--help"])
    assert result.exit_code == 0
    assert "Examples" in result.stdout and "quadavoid reconstruct" in result.stdout
    assert "COLMAP text model" in " ".join(result.stdout.split())


def _gray_frames(tmp_path: Path, n: int) -> tuple[Path, Path]:
    """A folder of ``n`` uniform gray 160 × 120 frames (no keypoints) and a camera.yaml."""
    import cv2

    folder = tmp_path / "gray"
    folder.mkdir()
    for i in range(n):
        cv2.imwrite(str(folder / f"{i}.png"), np.full((120, 160), 128, np.uint8))
    cam = tmp_path / "cam.yaml"
    write_camera_yaml(cam, camera_from_kitti_calib_like(160, 120))
    return folder, cam


def test_sequence_with_no_registered_frame_says_why_and_exits_1(tmp_path):
    """Featureless frames: the report is written, the summary has no ATE to print, and the
    command fails with the first frame's reason, in text and in --json alike."""
    folder, cam = _gray_frames(tmp_path, 4)
    out = tmp_path / "out"
    result = run(folder, "--camera", cam, "--mode", "sequence", "--out", out)
    assert_one_line_error(result, "no frame could be registered; frame 0.png: no initial pair", 1)
    assert "0/4 frames registered" in result.stdout and "ATE" not in result.stdout
    assert json.loads((out / "sequence.json").read_text())["registered"] == 0
    result = run(folder, "--camera", cam, "--mode", "sequence", "--out", out, "--force", "--json")
    assert_one_line_error(result, "no frame could be registered", 1)
    assert json.loads(result.stdout)["registered"] == 0


def test_refine_distortion_is_for_the_sequence_mode(tmp_path):
    folder, cam = _gray_frames(tmp_path, 2)
    for pairs in (["--mode", "pairs"], ["--frames", "0:1"], ["--step", "2"]):
        result = run(
            folder, "--camera", cam, *pairs, "--refine-distortion", "--out", tmp_path / "p"
        )
        assert_one_line_error(result, "--refine-distortion applies to the sequence mode only")
    # asked for without a mode, it chooses the sequence mode even for two frames
    result = run(folder, "--camera", cam, "--refine-distortion", "--out", tmp_path / "o")
    assert_one_line_error(result, "no frame could be registered", 1)
    assert json.loads((tmp_path / "o" / "sequence.json").read_text())["frames"] == 2


def test_three_frames_or_more_make_one_model_unless_pairs_are_asked_for(tmp_path):
    """The default mode: a rendered corridor of 6 frames is one sequence model (its recording
    may go anywhere); --frames (even "consecutive") or --step choose the two-view pairs."""
    datasets = pytest.importorskip("quadavoid.datasets")
    folder = tmp_path / "corridor"
    datasets.synthesize(datasets.load_world("empty"), folder, frames=6)
    out, rrd = tmp_path / "model", tmp_path / "elsewhere" / "growing.rrd"
    result = run(folder, "--out", out, "--rerun", rrd, "--json")
    assert result.exit_code == 0, result.stderr
    doc = json.loads(result.stdout)
    assert doc["registered"] == 6 and len(doc["segments"]) == 1
    assert doc["ate_rmse_m"] < 1e-3 * doc["path_length_m"]  # measured 18 mm over 28 m
    assert doc["files"]["rerun"] == str(rrd) and rrd.read_bytes()[:4] == b"RRF2"
    assert json.loads((out / "sequence.json").read_text())["files"]["rerun"] == str(rrd)
    assert not (out / "reconstruction.json").exists()
    for pairs, count in ((["--frames", "consecutive"], 5), (["--step", "2"], 2)):
        result = run(folder, *pairs, "--json")
        assert result.exit_code == 0, result.stderr
        assert len(json.loads(result.stdout)["pairs"]) == count
    # a recording inside the output folder is published with it
    result = run(folder, "--out", out, "--rerun", out / "rec.rrd", "--force")
    assert result.exit_code == 0, result.stderr
    assert (out / "rec.rrd").stat().st_size > 10_000 and (out / "sequence.json").exists()
    # an existing recording elsewhere is kept, before any work
    assert_one_line_error(run(folder, "--out", tmp_path / "m2", "--rerun", rrd), "already exists")
    assert not (tmp_path / "m2").exists()


def test_sequence_choices_reach_the_report(tmp_path):
    """sequence.json's settings: by default SIFT from octave -1 on the corridor's 640 px frames
    and its camera's lens kept (the rendered camera's file gives k1 = -0.05, k2 = 0.01, a
    measured distortion); --first-octave and --refine-distortion override each. The pairs
    mode's default octave stays -1."""
    datasets = pytest.importorskip("quadavoid.datasets")
    folder = tmp_path / "corridor"
    datasets.synthesize(datasets.load_world("empty"), folder, frames=6)
    docs = {}
    runs = {"auto": [], "octave": ["--first-octave", "0"], "lens": ["--refine-distortion"]}
    for name, flags in runs.items():
        result = run(folder, *flags, "--out", tmp_path / name, "--json")
        assert result.exit_code == 0, result.stderr
        docs[name] = json.loads(result.stdout)
        on_disk = json.loads((tmp_path / name / "sequence.json").read_text())
        assert on_disk["settings"] == docs[name]["settings"]
        assert docs[name]["registered"] == 6
    settings = {k: (d["settings"]["first_octave"], d["settings"]["refine_distortion"])
                for k, d in docs.items()}  # fmt: skip
    assert settings == {"auto": (-1, False), "octave": (0, False), "lens": (-1, True)}
    assert docs["auto"]["refined_distortion"] is None
    k1 = docs["lens"]["refined_distortion"][0]  # refined from the file's lens (measured -0.060)
    assert abs(k1 + 0.05) < 0.02 and docs["lens"]["distortion_shift_px"] < 10
    pairs = run(folder, "--frames", "0:1", "--json")
    assert pairs.exit_code == 0, pairs.stderr
    assert json.loads(pairs.stdout)["options"]["first_octave"] == -1
