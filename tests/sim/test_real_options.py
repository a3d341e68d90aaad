"""The options of flights and campaigns on real sequence models refuse bad values by field."""

from __future__ import annotations

from pathlib import Path

import pytest

from quadavoid.datasets.sequence_world import MissionOptions
from quadavoid.errors import InputError, OptionsError
from quadavoid.sim.actions import CampaignOptions, FlyOptions
from quadavoid.terminal import parse_goal


@pytest.mark.parametrize(
    "kwargs, field",
    [({"start_frame": -1}, "start_frame"), ({"goal_frame": True}, "goal_frame"),
     ({"goal_frame": 3, "goal": (1.0, 2.0, 3.0)}, "goal_frame")],
)  # fmt: skip
def test_fly_options_name_the_field(kwargs, field):
    with pytest.raises(OptionsError) as info:
        FlyOptions(**kwargs)
    assert info.value.field == field


@pytest.mark.parametrize("field", ["start_frame", "goal_frame", "baseline_m"])
def test_real_scene_options_on_a_synthetic_scene_are_refused(field):
    # A synthetic scene's start and goal are in its file: a frame index means nothing there.
    from quadavoid.sim.actions import fly_world_of

    with pytest.raises(OptionsError, match="real scene folder only") as info:
        fly_world_of(FlyOptions(scene="demo", **{field: 3}))
    assert info.value.field == field


@pytest.mark.parametrize(
    "kwargs, field",
    [({"real": Path("rec"), "flights": 0}, "flights"),
     ({"real": Path("rec"), "resume": True, "out": Path("x")}, "resume"),
     ({"real": Path("rec"), "vision": "render"}, "vision")],
)  # fmt: skip
def test_campaign_options_name_the_field(kwargs, field):
    with pytest.raises(OptionsError) as info:
        CampaignOptions(**kwargs)
    assert info.value.field == field


def test_mission_options_name_the_field():
    with pytest.raises(OptionsError) as info:
        MissionOptions(min_length_m=10.0, max_length_m=5.0)
    assert info.value.field == "max_length_m"
    with pytest.raises(OptionsError) as info:
        MissionOptions(max_detour=1.0)
    assert info.value.field == "max_detour"


def test_goal_notation():
    assert parse_goal("frame:12", "--goal") == (12, None)
    assert parse_goal("1,2,3.5", "--goal") == (None, (1.0, 2.0, 3.5))
    assert parse_goal(None, "--goal") == (None, None)
    for bad in ("frame:", "frame:-2", "frame:a", "1,2"):
        with pytest.raises(InputError, match="--goal"):
            parse_goal(bad, "--goal")
