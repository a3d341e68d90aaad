"""The sequence model on the real datasets (ground truth from the datasets themselves)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quadavoid.recon.sfm import SequenceOptions, reconstruct_sequence_model
from quadavoid.recon.trajectory_io import write_tum

pytestmark = [pytest.mark.data, pytest.mark.slow]


def _load(dataset, name):
    from quadavoid.datasets import load_scene

    return load_scene(dataset(name))


def test_kitti_chunk_one_metric_model_better_and_faster_than_pycolmap(dataset, tmp_path):
    scene = _load(dataset, "kitti_odometry_07_frames0000-0059")
    opt = SequenceOptions(out_dir=tmp_path / "out", check_pycolmap=True, num_threads=1)
    rep = reconstruct_sequence_model(scene, options=opt)
    doc = rep.to_dict()
    pc = doc["pycolmap"]
    assert doc["registered"] == 60 and len(doc["segments"]) == 1
    assert doc["ate_rmse_m"] <= 0.15
    assert doc["ate_rmse_m"] <= 0.5 * pc["ate_rmse_m"]
    assert abs(doc["scale_drift_pct"]) <= 2.0
    assert doc["wall_s"] <= 0.5 * pc["wall_s"]
    # evo_ape on the written trajectory against the truth in TUM form
    gt = tmp_path / "gt.tum"
    write_tum(gt, rep.timestamps, scene.poses, force=False)
    evo_ape = Path(sys.executable).parent / "evo_ape"
    if not evo_ape.exists():
        pytest.skip("evo_ape is not installed")
    subprocess.run(
        [
            str(evo_ape),
            "tum",
            str(gt),
            str(tmp_path / "out" / "trajectory.tum"),
            "-as",
            "--save_results",
            str(tmp_path / "ape.zip"),
            "--no_warnings",
        ],
        capture_output=True,
        check=True,
    )
    import zipfile

    with zipfile.ZipFile(tmp_path / "ape.zip") as z:
        rmse = json.loads(z.read("stats.json"))["rmse"]
    assert abs(rmse - doc["ate_rmse_m"]) < 1e-3


def test_temple_ring(dataset):
    scene = _load(dataset, "middlebury_templeRing")
    rep = reconstruct_sequence_model(scene, options=SequenceOptions())
    m = rep.metrics
    assert rep.registered >= 46
    assert m["rot_err_deg"]["median"] <= 0.3
    # the ring's diameter is the largest distance between two of its cameras
    assert m["ate_rmse_m"] <= 0.01 * m["trajectory_extent_m"]
    assert np.isfinite(m["ate_rmse_m_metric"])
