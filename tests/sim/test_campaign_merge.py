"""benchmarks/merge_campaigns.py: controllers flown in separate campaigns on the same scenes
compare as if one campaign had flown them all."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from quadavoid.sim.campaign import run_campaign_folder

_SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "merge_campaigns.py"


@pytest.fixture(scope="module")
def merge_campaigns():
    spec = importlib.util.spec_from_file_location("merge_campaigns", _SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_merged_campaigns_summarise_as_one(tmp_path, merge_campaigns, capsys):
    both = run_campaign_folder(tmp_path / "both", 3, controllers=("potential", "none"))
    run_campaign_folder(tmp_path / "a", 3, controllers=("potential",))
    run_campaign_folder(tmp_path / "b", 3, controllers=("none",))
    merge_campaigns.main([str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "m")])
    merged = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert merged["controllers"] == both.summary["controllers"]
    assert merged["paired"] == both.summary["paired"]
    assert merged["straight_line_collision_rate"] == both.summary["straight_line_collision_rate"]
    rows = (tmp_path / "m" / "flights.csv").read_text().splitlines()
    assert len(rows) == 1 + 6


def test_campaigns_of_other_scenes_are_refused(tmp_path, merge_campaigns):
    run_campaign_folder(tmp_path / "a", 2, controllers=("none",))
    run_campaign_folder(tmp_path / "b", 2, seed=1, controllers=("potential",))
    run_campaign_folder(tmp_path / "c", 2, controllers=("none",))
    with pytest.raises(ValueError, match="seed"):
        merge_campaigns.merge([tmp_path / "a", tmp_path / "b"])
    with pytest.raises(ValueError, match="controller none"):
        merge_campaigns.merge([tmp_path / "a", tmp_path / "c"])
    d = tmp_path / "d"
    run_campaign_folder(d, 2, controllers=("potential",))
    lines = (d / "flights.csv").read_text().splitlines()
    header, first = lines[0].split(","), lines[1].split(",")
    first[header.index("gust_sigma")] = "0.123"  # as if the scene drawing had changed
    (d / "flights.csv").write_text("\n".join([lines[0], ",".join(first), *lines[2:]]) + "\n")
    with pytest.raises(ValueError, match="scene 0 differs"):
        merge_campaigns.merge([tmp_path / "a", d])
    with pytest.raises(SystemExit, match="merge_campaigns"):
        merge_campaigns.main([str(tmp_path / "a"), str(tmp_path / "nowhere"), "--out", "x"])
