"""Real captured scenes: reconstruct a real pair, fly through its cloud."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from quadavoid.cli import app
from quadavoid.datasets import DatasetError, real_world
from quadavoid.errors import OptionsError
from quadavoid.sim.loop import LoopOptions, fly_world

pytestmark = pytest.mark.data


@pytest.mark.slow
def test_middlebury_temple_is_avoided(dataset):
    # templeRing's cameras are 3 cm apart around a 15 cm temple: --baseline 2 m scales the
    # cloud up to a 10 m obstacle, which the straight line to the goal runs into.
    # (0, 2), 15° apart, is 1.2° wrong with a calibrated σ of 0.9°: flown, but flagged
    wide = real_world(dataset("middlebury_templeRing"), (0, 2), baseline_m=2.0)
    assert wide.info["pose_status"] == "uncertain" and wide.info["pose_confidence"] < 0.5
    world = real_world(dataset("middlebury_templeRing"), (0, 1), baseline_m=2.0)
    assert world.info["points"] > 100 and world.info["pose_status"] == "ok"
    straight = fly_world(world, LoopOptions(vision="oracle", controller="none")).summary()
    assert straight["collision"]
    s = fly_world(world, LoopOptions(vision="points")).summary()
    assert s["success"] and not s["collision"] and s["min_clearance_m"] > 0.3
    assert "reconstructed cloud" in s["collision_model"]


@pytest.mark.slow
def test_kitti_pair_is_flown_without_collision(dataset):
    world = real_world(dataset("kitti_odometry_07_frames0000-0059"), (30, 32))
    # Metric scale from KITTI's poses: 0.66 m between the two frames.
    assert world.info["baseline_m"] == pytest.approx(0.6637, abs=1e-3)
    s = fly_world(world, LoopOptions(vision="points")).summary()
    assert s["success"] and not s["collision"]
    # The cloud is metric and in front of the start: its median depth along the axis is metres.
    axis = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    depth = (world.cloud - world.path.start) @ axis
    assert 3.0 < np.median(depth) < 60.0


def test_real_world_errors(dataset, tmp_path):
    with pytest.raises(DatasetError, match=r"frames 0\.\.59"):
        real_world(dataset("kitti_odometry_07_frames0000-0059"), (58, 60))
    with pytest.raises(DatasetError, match="baseline_m"):
        real_world(dataset("euroc_V1_01_easy_static_sample"), (0, 5))  # no ground-truth poses
    for kwargs, field in (
        ({"frames": (3, 3)}, "frames"),
        ({"frames": (-1, 2)}, "frames"),
        ({"goal_distance_m": float("nan")}, "goal_distance_m"),
        ({"baseline_m": 0.0}, "baseline_m"),
        ({"goal": (1.0, 2.0)}, "goal"),
    ):
        with pytest.raises(OptionsError) as info:  # refused before the scene is read
            real_world(tmp_path / "missing", **kwargs)
        assert info.value.field == field


def test_fly_cli_refuses_a_malformed_pair(dataset, tmp_path):
    out = tmp_path / "x"
    result = CliRunner().invoke(
        app,
        [
            "fly",
            "--scene",
            str(dataset("kitti_odometry_07_frames0000-0059")),
            "--frames",
            "1",
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 2 and "I:J" in result.stderr and not out.exists()


@pytest.mark.slow
def test_fly_cli_on_a_real_scene(dataset, tmp_path):
    result = CliRunner().invoke(
        app,
        [
            "fly",
            "--scene",
            str(dataset("middlebury_templeRing")),
            "--frames",
            "0:1",
            "--baseline",
            "2",
            "--out",
            str(tmp_path),
            "--plot",
            "--json",
        ],
    )
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["vision"] == "points" and not report["collision"]
    assert (tmp_path / "trajectory.png").stat().st_size > 20_000
