"""Figures: one colour per controller on every panel, labelled axes, integer counts, intervals
on rates, the paper's symbols, O and A apart with a visible zone legend, vector formats."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.colors import to_hex

from quadavoid.palette import CONTROLLER_COLOURS, FIGURE_FORMATS, save_figure

NAMES = ["fuzzy", "none", "potential"]


def fake_campaign() -> SimpleNamespace:
    rng = np.random.default_rng(0)
    rows = []
    for _ in range(40):
        for n in NAMES:
            ok = bool(rng.random() < {"fuzzy": 0.9, "none": 0.2, "potential": 0.7}[n])
            rows.append(
                {
                    "controller": n,
                    "min_clearance_m": float(rng.uniform(0, 4)),
                    "path_ratio": float(rng.uniform(1.0, 1.4)),
                    "success": ok,
                }
            )
    ctrl = {
        n: {
            "success_rate": 0.5,
            "success_rate_ci95": [0.35, 0.65],
            "collision_rate": 0.25,
            "collision_rate_ci95": [0.14, 0.40],
        }
        for n in NAMES
    }
    return SimpleNamespace(
        rows=rows, summary={"controllers": ctrl, "scenes": 40, "vision": "points", "seed": 0}
    )


def test_campaign_panels_share_one_colour_per_controller():
    from quadavoid.sim.campaign import campaign_figure

    fig = campaign_figure(fake_campaign())
    outcome, clearance, detour = fig.axes[:3]
    # outcome: each controller's bars (success filled, collision hatched) edged in its colour
    bars = [p for c in outcome.containers if hasattr(c, "patches") for p in c.patches]
    assert len(bars) == 2 * len(NAMES)
    for k, n in enumerate(NAMES):
        for bar in (bars[k], bars[len(NAMES) + k]):
            assert to_hex(bar.get_edgecolor()) == CONTROLLER_COLOURS[n].lower()
    assert [to_hex(b.get_facecolor()) for b in bars[len(NAMES) :]] == ["#ffffff"] * len(NAMES)
    assert all(b.get_hatch() for b in bars[len(NAMES) :])
    # rates carry their intervals (asymmetric Wilson arms)
    assert all(c.errorbar is not None for c in outcome.containers if hasattr(c, "errorbar"))
    fig.canvas.draw()
    for ax in (clearance, detour):
        colours = {p.get_label(): to_hex(p.get_edgecolor()) for p in ax.patches}
        assert colours == {n: CONTROLLER_COLOURS[n].lower() for n in NAMES}
        assert ax.get_ylabel() == "flights [count]"
        ticks = ax.get_yticks()
        np.testing.assert_array_equal(ticks, np.round(ticks))
    for ax in (outcome, clearance, detour):
        assert ax.get_xlabel() and ax.get_ylabel()
    # the outcome colours are the controllers', not a success/collision pair
    assert len(set(CONTROLLER_COLOURS.values())) == len(CONTROLLER_COLOURS)


def test_membership_figures_use_the_papers_symbols():
    from quadavoid.avoidance import default_definition
    from quadavoid.avoidance.plots import membership_figures

    figs = membership_figures(default_definition())
    labels = {k: f.axes[0].get_xlabel() for k, f in figs.items()}
    assert labels["fig5_distance"].startswith("d = |RB|") and labels["fig5_distance"].endswith(
        "[m]"
    )
    assert labels["fig6_theta_right"].startswith("θ") and "right" in labels["fig6_theta_right"]
    assert labels["fig7_theta_left"].startswith("θ") and "left" in labels["fig7_theta_left"]
    assert labels["fig8_heading"].startswith("Δψ") and labels["fig8_heading"].endswith("[deg]")
    assert "theta_right" not in "".join(labels.values())


MAGIC = {"png": b"\x89PNG\r\n\x1a\n", "svg": b"<?xml", "pdf": b"%PDF-"}


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["svg"])
def test_fuzzy_figures_in_each_format(tmp_path, fmt):
    from quadavoid.avoidance.actions import FuzzyOptions, fuzzy

    report = fuzzy(FuzzyOptions(plot_dir=tmp_path, figure_format=fmt))
    assert sorted(Path(p).name for p in report.written) == sorted(
        f"{n}.{fmt}"
        for n in (
            "fig5_distance",
            "fig6_theta_right",
            "fig7_theta_left",
            "fig8_heading",
            "surface_left",
            "surface_right",
        )
    )
    for p in report.written:
        assert Path(p).read_bytes()[:5] == MAGIC[fmt][:5]


@pytest.mark.parametrize("fmt", FIGURE_FORMATS)
def test_figures_save_in_each_format(tmp_path, fmt):
    from matplotlib.figure import Figure

    fig = Figure()
    fig.add_subplot().plot([0, 1], [1, 0])
    save_figure(fig, tmp_path / f"f.{fmt}", fmt)
    assert (tmp_path / f"f.{fmt}").read_bytes()[:5] == MAGIC[fmt][:5]
    with pytest.raises(ValueError, match="png"):
        save_figure(fig, tmp_path / "x.jpg", "jpg")


@pytest.mark.slow
def test_fig10_tells_o_from_a_and_shows_the_zone(tmp_path):
    from matplotlib.patches import Patch

    from quadavoid.sim.actions import FlyOptions, fly
    from quadavoid.sim.loop_output import fig10_figure

    report = fly(
        FlyOptions(
            scene="demo", vision="oracle", out=tmp_path / "f", plot=True, figure_format="pdf"
        )
    )
    assert Path(report.outputs["plot"]).name == "trajectory.pdf"
    assert (tmp_path / "f" / "trajectory.pdf").read_bytes()[:5] == b"%PDF-"
    fig = fig10_figure(report.flight)
    top = fig.axes[1]
    legend = top.get_legend()
    entries = {
        t.get_text(): h for t, h in zip(legend.get_texts(), legend.legend_handles, strict=True)
    }
    assert entries["O start"].get_marker() != entries["A take-off point"].get_marker()
    zone = entries["obstacle zone (as seen)"]
    assert isinstance(zone, Patch) and zone.get_alpha() >= 0.3
    # O and A share x, y; their labels are set apart
    texts = {t.get_text(): t for t in top.texts}
    assert texts["O"].xyann != texts["A"].xyann


@pytest.mark.slow
def test_campaign_plot_in_a_vector_format(tmp_path):
    from quadavoid.sim.actions import CampaignOptions, campaign

    report = campaign(
        CampaignOptions(
            out=tmp_path / "c",
            scenes=1,
            vision="oracle",
            controllers=("none",),
            figure_format="svg",
        )
    )
    assert Path(report.outputs["plot"]) == tmp_path / "c" / "campaign.svg"
    assert (tmp_path / "c" / "campaign.svg").read_bytes()[:5] == b"<?xml"
    assert not (tmp_path / "c" / "campaign.png").exists()
