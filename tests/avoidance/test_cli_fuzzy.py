"""`quadavoid fuzzy`: rules, one evaluation from each engine, figures and the surface grid."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from quadavoid.cli import app

runner = CliRunner()


def test_eval_json_gives_both_engines():
    result = runner.invoke(app, ["fuzzy", "--eval", "d=3.0,theta=20", "--turn", "right", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)["eval"]
    ours = report["compiled"]["heading_change_deg"]
    ref = report["skfuzzy"]["heading_change_deg"]
    # d = 3: near 0.4, zero 0.6; θ = 20°: Zero+ 5/9, RA 4/9 → GR 0.4, BR 5/9, R 4/9.
    assert ours == pytest.approx(-50.9453, abs=1e-3)
    assert abs(ours - ref) < 0.01 and report["abs_diff_deg"] < 0.01
    assert report["compiled"]["fired"] and report["skfuzzy"]["fired"]


def test_eval_left_turn_is_the_mirror():
    right = runner.invoke(app, ["fuzzy", "--eval", "d=3.0,theta=20", "--json"])
    left = runner.invoke(app, ["fuzzy", "--eval", "d=3.0,theta=-20", "--turn", "left", "--json"])
    r = json.loads(right.stdout)["eval"]["compiled"]["heading_change_deg"]
    le = json.loads(left.stdout)["eval"]["compiled"]["heading_change_deg"]
    assert le == pytest.approx(-r, abs=1e-9)


def test_rules_table_prints_if_then():
    result = runner.invoke(app, ["fuzzy", "--rules"])
    assert result.exit_code == 0
    assert "IF distance IS near AND theta_right IS LBA THEN heading IS GR" in result.stdout
    assert "IF distance IS far AND theta_left IS RA THEN heading IS LL" in result.stdout
    rules = json.loads(runner.invoke(app, ["fuzzy", "--rules", "--json"]).stdout)["rules"]
    assert len(rules["right"]) == len(rules["left"]) == 18


@pytest.mark.slow
def test_plot_and_surface_write_files_and_respect_force(tmp_path):
    out = tmp_path / "figs"
    csv = tmp_path / "surface.csv"
    result = runner.invoke(
        app, ["fuzzy", "--plot", "--out", str(out), "--surface", str(csv), "--json"]
    )
    assert result.exit_code == 0, result.output
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "fig5_distance.png",
        "fig6_theta_right.png",
        "fig7_theta_left.png",
        "fig8_heading.png",
        "surface_left.png",
        "surface_right.png",
    ]
    for p in out.iterdir():
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000
    grid = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert grid.shape == (361, 152)  # θ rows × (θ column + 151 distances)
    row0 = grid[grid[:, 0] == 0.0][0]
    assert row0[1] == pytest.approx(-75.0)  # θ = 0, d = 0 → GR's centroid
    again = runner.invoke(app, ["fuzzy", "--plot", "--out", str(out)])
    assert again.exit_code == 2 and "--force" in again.stderr
    assert runner.invoke(app, ["fuzzy", "--plot", "--out", str(out), "--force"]).exit_code == 0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--eval", "d=-1,theta=0"], "≥ 0"),
        (["--eval", "d=nan,theta=0"], "finite"),
        (["--eval", "d=3,phi=0"], "d=METRES,theta=DEGREES"),
        (["--eval", "d=3"], "both d and theta"),
        (["--eval", "d=x,theta=1"], "not a number"),
        (["--eval", "d=3,theta=1", "--turn", "up"], "'right' or 'left'"),
        ([], "nothing to do"),
    ],
)
def test_bad_arguments_are_one_red_line(args, message):
    result = runner.invoke(app, ["fuzzy", *args])
    assert result.exit_code == 2
    assert message in result.stderr
    assert "Traceback" not in result.output


def test_help_has_examples():
    result = runner.invoke(app, ["fuzzy", "--help"])
    assert result.exit_code == 0
    assert "quadavoid fuzzy --eval d=3.0,theta=20" in result.stdout
