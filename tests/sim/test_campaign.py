"""Campaigns: the scene distribution, determinism across workers, the bars at small scale."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from quadavoid.cli import app
from quadavoid.datasets import DatasetError
from quadavoid.datasets.campaign import draw_scenes, load_distribution
from quadavoid.sim.campaign import run_campaign


def test_every_scene_blocks_the_straight_line():
    for scene in draw_scenes(40, seed=5):
        world = scene.world()
        a, d = world.path.start, world.path.goal
        line = a + np.linspace(0, 1, 400)[:, None] * (d - a)
        assert world.clearance(line).min() < 0.3
        assert world.clearance(np.array([a, d])).min() > 4.0  # clear_ends_m
        assert 1 <= len(world.obstacles) <= 3


def test_scenes_depend_only_on_seed_and_index():
    a = draw_scenes(6, seed=2)
    b = draw_scenes(3, seed=2)
    assert [s.spec for s in a[:3]] == [s.spec for s in b]
    assert a[0].spec != draw_scenes(1, seed=3)[0].spec


def test_distribution_errors_name_the_field(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('base = "empty"\n[box]\nwidht = [1.0, 2.0]\n')
    with pytest.raises(DatasetError, match=r"\[box\]: unknown key\(s\) widht"):
        load_distribution(bad)
    bad.write_text('base = "empty"\n[box]\nwidth = [3.0, 1.0]\n')
    with pytest.raises(DatasetError, match=r"\[box\] width: expected \[low, high\]"):
        load_distribution(bad)
    assert load_distribution("default")["obstacles"] == [1, 3]


@pytest.fixture(scope="module")
def small():
    return run_campaign(12, seed=1, vision="points", workers=2)


@pytest.mark.slow
def test_results_do_not_depend_on_the_worker_count(small):
    serial = run_campaign(3, seed=1, vision="points", workers=1)
    strip = [{k: v for k, v in r.items() if k != "wall_s"} for r in serial.rows]
    assert strip == [{k: v for k, v in r.items() if k != "wall_s"} for r in small.rows[:9]]


@pytest.mark.slow
def test_small_campaign_meets_the_scaled_bars(small):
    c = small.summary["controllers"]
    # The 200-scene bars (benchmarks/bench_fly.py) are ≥ 97 % success, ≤ 1 % collisions; on 12
    # scenes one failure is 8 %: allow none for collisions beyond one, and beat both baselines.
    assert c["fuzzy"]["success_rate"] >= 11 / 12
    assert c["fuzzy"]["collision_rate"] <= 1 / 12
    assert c["none"]["collision_rate"] >= 0.9  # the scenes really block the straight line
    assert c["fuzzy"]["success_rate"] > c["none"]["success_rate"]
    # Against the potential field the difference at scale (1.6 % against 2.6 % collisions over
    # 1 000 default scenes, README) is a fraction of one scene of these 12: fuzzy may trail it
    # by one scene, no more (seed 1: fuzzy hits scene 4; the potential field hit scene 10 until
    # points vision stopped giving it ghost points).
    assert c["fuzzy"]["success_rate"] >= c["potential"]["success_rate"] - 1 / 12


@pytest.mark.slow
def test_render_campaign_of_30_scenes_meets_the_success_bar():
    # Issue 18's bar: the paper's fuzzy with rendered vision (the real image pipeline) reaches
    # the goal in >= 96 % of the 30 seed-0 scenes, i.e. 29. Measured 29/30 (scene 25 collides);
    # with render vision's keyframe 0.6 m back instead of 1 m it was 26/30 (21, 25, 26, 28).
    camp = run_campaign(30, seed=0, vision="render", workers=2, controllers=("fuzzy",))
    fuzzy = camp.summary["controllers"]["fuzzy"]
    assert fuzzy["success_rate"] >= 0.96, fuzzy["failed_scenes"]
    assert fuzzy["collision_rate"] <= 1 / 30


def test_campaign_cli_writes_csv_summary_and_plot(tmp_path):
    result = CliRunner().invoke(
        app,
        [
            "campaign",
            "--scenes",
            "2",
            "--out",
            str(tmp_path),
            "--json",
            "--controllers",
            "fuzzy,none",
        ],
    )
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert set(summary["controllers"]) == {"fuzzy", "none"}
    lines = (tmp_path / "flights.csv").read_text().splitlines()
    assert len(lines) == 1 + 4 and lines[0].startswith("scene,controller,vision")
    assert (tmp_path / "campaign.png").read_bytes()[:4] == b"\x89PNG"
    again = CliRunner().invoke(app, ["campaign", "--scenes", "2", "--out", str(tmp_path)])
    assert again.exit_code == 2 and "--force" in again.stderr
    bad = CliRunner().invoke(app, ["campaign", "--vision", "sonar", "--out", str(tmp_path / "b")])
    assert bad.exit_code == 2 and "unknown vision" in bad.stderr
    # The table's title names the vision flown, the default included.
    table = CliRunner().invoke(
        app, ["campaign", "--scenes", "1", "--controllers", "none", "--out", str(tmp_path / "t")]
    )
    assert table.exit_code == 0, table.output
    assert "1 scenes, points vision" in table.stdout and "None" not in table.stdout
