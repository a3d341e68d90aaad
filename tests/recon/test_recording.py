"""Recordings: JPEG images, points coloured from the images, a default layout, small files."""

from __future__ import annotations

import subprocess
import sys

import cv2
import numpy as np
import pytest

from quadavoid.recording import jpeg_image


def test_jpeg_images_decode_to_the_frame():
    rr = pytest.importorskip("rerun")
    rng = np.random.default_rng(1)
    gray = cv2.GaussianBlur(rng.integers(0, 256, (120, 160), dtype=np.uint8), (0, 0), 2)
    for img in (gray, cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)):
        encoded = jpeg_image(rr, img)
        assert isinstance(encoded, rr.EncodedImage)
        blob = encoded.blob.as_arrow_array()[0].values.to_numpy().tobytes()
        assert blob[:3] == b"\xff\xd8\xff"  # a JPEG stream
        back = cv2.imdecode(np.frombuffer(blob, np.uint8), cv2.IMREAD_UNCHANGED)
        assert back.shape == img.shape
        assert np.abs(back.astype(int) - img.astype(int)).mean() < 2.0
    with pytest.raises(ValueError, match="8-bit"):
        jpeg_image(rr, gray.astype(np.float32))


@pytest.mark.data
@pytest.mark.slow
def test_ten_kitti_frames_record_in_at_most_3_mb(tmp_path, dataset):
    pytest.importorskip("rerun")
    from quadavoid.datasets.video import VideoFrames
    from quadavoid.recon.actions import ReconstructOptions, reconstruct

    rrd = tmp_path / "kitti.rrd"
    root = dataset("kitti_odometry_07_frames0000-0059")
    report = reconstruct(
        ReconstructOptions(root, rerun_path=rrd, video=VideoFrames(end=10), mode="pairs")
    )
    # every pair has a pose; KITTI's first ones are 'uncertain' (a homography explains the road)
    assert report.pairs_ok + report.summary["pairs_uncertain"] == 9
    assert rrd.stat().st_size <= 3_000_000  # raw frames made 12.5 MB
    printed = subprocess.run(
        [sys.executable, "-m", "rerun", "rrd", "print", str(rrd)],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    ).stdout
    assert "EncodedImage:blob" in printed and "Image:buffer" not in printed
    assert "Points3D:colors" in printed
    assert "Blueprint" in printed  # the default layout travels with the recording
