"""The campaign's drop_uncertain option: validated, carried to render vision, recorded."""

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
