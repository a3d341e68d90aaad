"""The colours, symbols and file formats every figure shares.

One colour per controller on every panel of every figure (Okabe–Ito's colour-blind-safe set),
outcomes told apart by fill rather than by colour (solid: success, hatched: collision), the
paper's stage colours for Fig. 10, and the figure formats we write.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

# Okabe & Ito (2008), "Color Universal Design": distinguishable under every common colour
# vision deficiency.
CONTROLLER_COLOURS = {
    "fuzzy": "#0072B2",  # blue: the paper's controller
    "potential": "#009E73",  # bluish green
    "none": "#CC79A7",  # reddish purple
}
_SPARE = ("#E69F00", "#56B4E9", "#D55E00", "#F0E442", "#000000")

# Fig. 10's trajectory by stage: take-off O→A, cruise A→B, avoidance B→C, return C→D
STAGE_COLOURS = {"OA": "#009E73", "AB": "#0072B2", "BC": "#E69F00", "CD": "#CC79A7"}
STAGE_LABELS = {"OA": "O→A take-off", "AB": "A→B cruise", "BC": "B→C avoid", "CD": "C→D to goal"}
KEYPOINT_COLOUR = "#D55E00"  # vermillion
ZONE_COLOUR = "#56B4E9"  # sky blue
OBSTACLE_COLOUR = "0.3"

FIGURE_FORMATS = ("png", "svg", "pdf")
PNG_DPI = 150


def controller_colour(name: str, names: list[str] | tuple[str, ...] = ()) -> str:
    """The colour of controller ``name``: fixed for the known ones, else a spare by position."""
    if name in CONTROLLER_COLOURS:
        return CONTROLLER_COLOURS[name]
    others = [n for n in names if n not in CONTROLLER_COLOURS]
    k = others.index(name) if name in others else len(others)
    return _SPARE[k % len(_SPARE)]


def check_figure_format(options: Any) -> None:
    """Raise OptionsError (field ``figure_format``) unless ``options.figure_format`` is one of
    :data:`FIGURE_FORMATS`."""
    from quadavoid.errors import OptionsError

    value = options.figure_format
    if value not in FIGURE_FORMATS:
        raise OptionsError(
            "figure_format", f"must be one of {', '.join(FIGURE_FORMATS)}, got {value!r}"
        )


def save_figure(fig: Any, path: str | Path, format: str = "png") -> None:
    """Save a matplotlib figure as ``format`` (PNG at :data:`PNG_DPI`, or vector SVG/PDF)."""
    if format not in FIGURE_FORMATS:
        raise ValueError(f"figure format must be one of {FIGURE_FORMATS}, got {format!r}")
    kwargs: dict[str, Any] = {
        "png": {"dpi": PNG_DPI},
        "svg": {"metadata": {"Date": None}},  # no timestamp: the same figure, the same file
        "pdf": {"metadata": {"CreationDate": None}},
    }[format]
    fig.savefig(path, format=format, **kwargs)


def integer_ticks(axis: Any) -> None:
    """Counts on ``axis`` (``ax.yaxis``): integer ticks only."""
    from matplotlib.ticker import MaxNLocator

    axis.set_major_locator(MaxNLocator(integer=True))
