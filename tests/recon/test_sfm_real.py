"""The sequence model on the real datasets (ground truth from the datasets themselves)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from quadavoid.recon.sfm import SequenceOptions, reconstruct_sequence_model
from quadavoid.recon.trajectory_io import write_tum

pytestmark = [pytest.mark.data, pytest.mark.slow]

KITTI = "kitti_odometry_07_frames0000-0059"


@pytest.fixture(scope="module")
def kitti_run(tmp_path_factory):
    env = os.environ.get("QUADAVOID_DATA")  # as tests/conftest.py's dataset fixture
    root = Path(env) if env else Path(__file__).resolve().parents[2].parent / "shared" / "datasets"
    if not (root / KITTI).is_dir():
        pytest.skip(f"dataset {KITTI!r} not found")
    from quadavoid.datasets import load_scene

    scene = load_scene(root / KITTI)
    out = tmp_path_factory.mktemp("kitti") / "out"
    opt = SequenceOptions(out_dir=out, check_pycolmap=True, num_threads=1)
    return scene, reconstruct_sequence_model(scene, options=opt), out


def test_kitti_chunk_is_one_model(kitti_run):
    _, rep, _ = kitti_run
    doc = rep.to_dict()
    assert doc["registered"] == 60 and len(doc["segments"]) == 1


def test_kitti_chunk_faster_than_pycolmap(kitti_run):
    """KITTI's 1226 px frames start SIFT at octave 0 (by their size), pycolmap's too; measured
    6.4 s against pycolmap's 20.9 s (0.31x) on one thread."""
    _, rep, _ = kitti_run
    doc = rep.to_dict()
    assert doc["settings"]["first_octave"] == 0
    assert doc["pycolmap"]["first_octave"] == 0
    assert doc["wall_s"] <= 0.5 * doc["pycolmap"]["wall_s"]


def test_kitti_chunk_accuracy_beats_pycolmap(kitti_run):
    """KITTI's rectified frames keep a little radial distortion. The calibration states none,
    so the default refines it while the map grows (focal length and principal point fixed):
    k1 ≈ +0.03, about 15 px at the corners. Measured: ATE 0.043 m against pycolmap's 0.294 m
    (its camera held, the reference protocol), scale drift 1.4 % against 28 %."""
    _, rep, _ = kitti_run
    doc = rep.to_dict()
    assert doc["settings"]["refine_distortion"] is True and doc["lens_refused"] is None
    assert 0.01 < doc["refined_distortion"][0] < 0.04
    assert 5 < doc["distortion_shift_px"] < 30
    assert doc["ate_rmse_m"] <= 0.15
    assert doc["ate_rmse_m"] <= 0.5 * doc["pycolmap"]["ate_rmse_m"]
    assert abs(doc["scale_drift_pct"]) <= 2.0
    assert doc["rot_err_deg"]["median"] <= 0.3


def test_kitti_with_the_lens_held_drifts_like_pycolmap(kitti_run):
    """Why the default refines a distortion-free camera's lens: held ideal, the best fit of
    these observations drifts through the turn as pycolmap's mapper does with the same camera
    (measured +28 % both)."""
    scene, rep, _ = kitti_run
    held = reconstruct_sequence_model(
        scene, options=SequenceOptions(num_threads=1, refine_distortion=False)
    ).to_dict()
    assert held["registered"] == 60 and held["refined_distortion"] is None
    assert held["scale_drift_pct"] > 15 and rep.to_dict()["pycolmap"]["scale_drift_pct"] > 15
    assert held["ate_rmse_m"] > 3 * rep.to_dict()["ate_rmse_m"]


def test_kitti_lens_refined_only_at_the_end_keeps_the_drift(kitti_run):
    """The same run with the lens refined only in the final global BA (lens_ba_growth=0):
    the mapper's drift made with the wrong lens stays (measured 4.1 % against 1.4 %)."""
    scene, _, _ = kitti_run
    opt = SequenceOptions(num_threads=1, lens_ba_growth=0)
    doc = reconstruct_sequence_model(scene, options=opt).to_dict()
    assert doc["registered"] == 60 and doc["settings"]["refine_distortion"] is True
    assert abs(doc["scale_drift_pct"]) > 3.0


def test_evo_ape_reproduces_our_ate(kitti_run, tmp_path):
    """evo_ape (Sim3 alignment, -as) on trajectory.tum against the truth in TUM form."""
    scene, rep, out = kitti_run
    evo_ape = Path(sys.executable).parent / "evo_ape"
    if not evo_ape.exists():
        pytest.skip("evo_ape is not installed")
    gt = tmp_path / "gt.tum"
    write_tum(gt, rep.timestamps, scene.poses, force=False)
    cmd = [str(evo_ape), "tum", str(gt), str(out / "trajectory.tum"), "-as"]
    cmd += ["--save_results", str(tmp_path / "ape.zip"), "--no_warnings"]
    subprocess.run(cmd, capture_output=True, check=True)
    with zipfile.ZipFile(tmp_path / "ape.zip") as z:
        rmse = json.loads(z.read("stats.json"))["rmse"]
    assert abs(rmse - rep.metrics["ate_rmse_m"]) < 1e-3


def test_temple_ring(dataset):
    from quadavoid.datasets import load_scene

    scene = load_scene(dataset("middlebury_templeRing"))
    rep = reconstruct_sequence_model(scene, options=SequenceOptions())
    doc, m = rep.to_dict(), rep.metrics
    # 640 × 480 frames: SIFT from the doubled image; the K-only camera's lens refined, which
    # here changes no pixel of the frame by more than a few (measured 47/47, 0.146°, 0.12 %)
    assert doc["settings"] == {"first_octave": -1, "refine_distortion": True, "overlap": 5}
    assert doc["distortion_shift_px"] < 5
    assert rep.registered >= 46
    assert m["rot_err_deg"]["median"] <= 0.3
    assert m["ate_pct_of_extent"] <= 1.0  # the extent is the ring's diameter: a half circle
    # the ring's diameter is the largest distance between two of its cameras
    assert m["ate_rmse_m"] <= 0.01 * m["trajectory_extent_m"]
    assert np.isfinite(m["ate_rmse_m_metric"])
