"""The fly and campaign actions: options that name their fields, reports, outputs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from quadavoid.errors import OptionsError, OutputExistsError
from quadavoid.sim.actions import CampaignOptions, FlyOptions, campaign, fly


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"vision": "sonar"}, "vision"),
        ({"controller": "magic"}, "controller"),
        ({"cruise_speed": 0.0}, "cruise_speed"),
        ({"camera_rate_hz": math.nan}, "camera_rate_hz"),
        ({"timeout_s": -1.0}, "timeout_s"),
        ({"seed": 1.5}, "seed"),
        ({"wind": "gusts"}, "wind"),
        ({"frames": (2, 2)}, "frames"),
        ({"frames": ("0", "1")}, "frames"),
        ({"baseline_m": -1.0}, "baseline_m"),
        ({"goal_distance_m": math.inf}, "goal_distance_m"),
        ({"goal": (1.0, math.nan, 3.0)}, "goal"),
        ({"goal": (0.0, 0.0, 5.0)}, "goal"),  # straight above the start: nowhere to fly
        ({"plot": True}, "plot"),  # no output folder
        ({"scene": ""}, "scene"),
        ({"correspondences": "orb"}, "correspondences"),
    ],
)
def test_fly_options_name_the_field(kwargs, field):
    with pytest.raises(OptionsError) as info:
        FlyOptions(**kwargs)
    assert info.value.field == field and str(info.value).startswith(field)
    assert "--" not in str(info.value)  # fields, never flags


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"scenes": 0}, "scenes"),
        ({"workers": 0}, "workers"),
        ({"controllers": ()}, "controllers"),
        ({"controllers": ("fuzzy", "magic")}, "controllers"),
        ({"controllers": ("none", "none")}, "controllers"),
        ({"vision": "sonar"}, "vision"),
    ],
)
def test_campaign_options_name_the_field(kwargs, field):
    with pytest.raises(OptionsError) as info:
        CampaignOptions(**kwargs)
    assert info.value.field == field


def test_fly_writes_outputs_and_reports_flight_json(tmp_path):
    out = tmp_path / "run"
    calls = []
    options = FlyOptions(scene="empty", vision="oracle", out=out)
    assert options.vision_mode == "oracle" and not options.real_scene
    report = fly(options, progress=lambda *a: calls.append(a))
    d = report.to_dict()
    saved = json.loads((out / "flight.json").read_text())
    assert report.success and d["success"] and d["status"] == "reached"
    assert {k: v for k, v in d.items() if k != "outputs"} == {
        k: v for k, v in saved.items() if k != "outputs"
    }
    assert set(d["outputs"]) == {"trajectory", "flight"}
    assert Path(d["outputs"]["flight"]) == out / "flight.json"
    # The mission of the empty scene: 3 m up, then 20·√2 m along the diagonal.
    assert d["straight_line_m"] == pytest.approx(3.0 + 20.0 * math.sqrt(2.0))
    assert d["min_clearance_m"] is None  # nothing to hit
    json.dumps(d, allow_nan=False)
    # One progress call per camera frame, in simulated seconds out of the time limit.
    assert len(calls) == d["vision_frames"] and calls[-1][0] == "flying"
    assert all(total == 90 and 0 <= done <= total for _, done, total in calls)
    with pytest.raises(OutputExistsError):
        fly(options)


def test_fly_refuses_real_scene_options_on_a_synthetic_scene(tmp_path):
    with pytest.raises(OptionsError) as info:
        fly(FlyOptions(scene="empty", goal=(5.0, 5.0, 3.0), out=tmp_path / "x"))
    assert info.value.field == "goal" and not (tmp_path / "x").exists()


def test_fly_default_vision_is_render_for_synthetic_scenes(tmp_path):
    assert FlyOptions(scene="demo").vision_mode == "render"
    assert FlyOptions(scene=str(tmp_path)).vision_mode == "points"  # a folder: a real scene


def test_campaign_writes_outputs_and_reports_summary_json(tmp_path):
    out = tmp_path / "c"
    calls = []
    options = CampaignOptions(out=out, scenes=2, vision="oracle", controllers=("none",))
    report = campaign(options, progress=lambda *a: calls.append(a))
    d = report.to_dict()
    assert set(d["controllers"]) == {"none"} and d["scenes"] == 2
    assert set(d["outputs"]) == {"flights", "params", "plot", "summary"}
    saved = json.loads((out / "summary.json").read_text())
    assert saved["controllers"] == d["controllers"]
    # Counts of flights done, ending at every flight, each stage text naming the work.
    assert [(done, total) for _, done, total in calls][-1] == (2, 2)
    assert [done for _, done, _ in calls] == sorted(done for _, done, _ in calls)
    assert all(text.startswith("flying") for text, _, _ in calls)
    # Every scene blocks the straight line: the straight baseline collides in both.
    assert d["controllers"]["none"]["collision_rate"] == 1.0
