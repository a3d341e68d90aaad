"""Render vision's options in campaigns: drop_uncertain validated, carried, recorded."""

from __future__ import annotations

import pytest

from quadavoid.errors import OptionsError
from quadavoid.sim.actions import CampaignOptions
from quadavoid.sim.campaign import campaign_params
from quadavoid.sim.journal import CampaignParams


def test_keeping_uncertain_poses_applies_to_render_vision_only():
    assert CampaignOptions(vision="render", drop_uncertain=False).drop_uncertain is False
    with pytest.raises(OptionsError) as exc:
        CampaignOptions(vision="points", drop_uncertain=False)
    assert exc.value.field == "drop_uncertain"
    with pytest.raises(OptionsError):
        CampaignOptions(vision="render", drop_uncertain="no")


def test_the_choice_is_a_campaign_parameter_and_old_files_meant_dropping():
    keep = campaign_params(2, 0, "render", ("fuzzy",), "default", drop_uncertain=False)
    drop = campaign_params(2, 0, "render", ("fuzzy",), "default")
    assert keep != drop  # a resumed campaign must not mix the two
    assert CampaignParams.from_dict(keep.to_dict()) == keep
    old = drop.to_dict()
    del old["drop_uncertain"]  # campaign.json written before the option existed
    assert CampaignParams.from_dict(old) == drop


@pytest.mark.parametrize("render", [None, "options"])
def test_fly_task_carries_render_vision_options(monkeypatch, render):
    from quadavoid.datasets.campaign import scene_drawer
    from quadavoid.sim import campaign
    from quadavoid.sim.vision import RenderVisionOptions

    seen = []

    def fake_fly_world(world, options, wind=None):
        seen.append(options.render)
        raise RuntimeError("flown")

    monkeypatch.setattr(campaign, "fly_world", fake_fly_world)
    given = RenderVisionOptions(min_baseline_m=0.6, drop_uncertain=False)
    with pytest.raises(RuntimeError, match="flown"):
        campaign.fly_task(
            scene_drawer(0, "default")(0), "none", "render", True, given if render else None
        )
    # all of the given options, or the defaults with drop_uncertain as asked
    assert seen == [given if render else RenderVisionOptions(drop_uncertain=True)]
