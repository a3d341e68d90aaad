"""The ``fuzzy`` command as a library action: Table 2's rules, one evaluation, figures, a grid.

``fuzzy(FuzzyOptions)`` returns a :class:`FuzzyReport`; it never parses strings, prints or
exits. Heading change > 0 turns left (counter-clockwise seen from above), < 0 right.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadavoid.errors import InputError, OptionsError
from quadavoid.fileio import check_writable, write_text_atomic, write_with_atomic
from quadavoid.palette import check_figure_format, save_figure

TURNS = ("right", "left")


@dataclass(frozen=True)
class FuzzyOptions:
    """What to show of the controller of section 4."""

    rules: bool = False  # the rule tables, IF … THEN …, for both turns
    evaluate: tuple[float, float] | None = None  # (d [m], θ [deg]): both engines at this input
    turn: str = "right"  # the turn of the evaluation and the surface grid
    plot_dir: Path | None = None  # folder for Fig. 5–8 and the control surfaces (PNG)
    surface: Path | None = None  # the d × θ surface as a CSV grid
    force: bool = False  # replace existing figures or grid
    figure_format: str = "png"  # png, svg or pdf (quadavoid.palette.FIGURE_FORMATS)

    def __post_init__(self) -> None:
        check_figure_format(self)
        if self.turn not in TURNS:
            raise OptionsError("turn", f"must be 'right' or 'left', got {self.turn!r}")
        if not (self.rules or self.evaluate or self.plot_dir or self.surface):
            raise OptionsError("rules", "nothing to do: ask for rules, evaluate, plot or surface")
        if self.evaluate is not None:
            if len(self.evaluate) != 2 or not all(math.isfinite(v) for v in self.evaluate):
                raise OptionsError(
                    "evaluate", f"must be two finite numbers (d, θ), got {self.evaluate!r}"
                )
            if self.evaluate[0] < 0:
                raise OptionsError("evaluate", f"d must be ≥ 0 m, got {self.evaluate[0]}")


@dataclass(frozen=True)
class FuzzyReport:
    rules: dict[str, list[str]] | None = None  # turn → rule lines
    evaluation: dict[str, Any] | None = None  # both engines' outputs and their difference
    written: tuple[str, ...] = field(default=())  # figures and grid written

    def to_dict(self) -> dict[str, Any]:
        doc: dict[str, Any] = {}
        if self.rules is not None:
            doc["rules"] = self.rules
        if self.evaluation is not None:
            doc["eval"] = self.evaluation
        if self.written:
            doc["written"] = list(self.written)
        return doc


def fuzzy(options: FuzzyOptions) -> FuzzyReport:
    """The rule tables, one evaluation by both engines, and the figures / grid asked for."""
    from quadavoid import avoidance
    from quadavoid.avoidance.engines import compare_engines

    definition = avoidance.default_definition()
    rules = None
    if options.rules:
        rules = {t: definition.system(t).rules_text() for t in TURNS}
    evaluation = None
    if options.evaluate is not None:
        d, theta = options.evaluate
        evaluation = compare_engines(d, theta, options.turn, definition)
    written: tuple[str, ...] = ()
    if options.plot_dir is not None or options.surface is not None:
        written = _write_figures(definition, options)
    return FuzzyReport(rules, evaluation, written)


def _write_figures(definition: Any, options: FuzzyOptions) -> tuple[str, ...]:
    from quadavoid.avoidance import plots
    from quadavoid.avoidance.engines import CompiledEngine

    engine = CompiledEngine(definition)
    figures: dict[Path, Any] = {}
    ext = options.figure_format
    if options.plot_dir is not None:
        if options.plot_dir.exists() and not options.plot_dir.is_dir():
            raise InputError(f"{options.plot_dir} exists and is not a folder")
        for name, fig in plots.membership_figures(definition).items():
            figures[options.plot_dir / f"{name}.{ext}"] = fig
        for t in TURNS:
            figures[options.plot_dir / f"surface_{t}.{ext}"] = plots.surface_figure(
                *engine.surface(t), t
            )
    targets = [*figures, *([options.surface] if options.surface is not None else [])]
    for path in targets:
        check_writable(path, force=options.force)  # all or nothing: check every output first
    written = []
    for path, fig in figures.items():
        write_with_atomic(path, lambda tmp, fig=fig: save_figure(fig, tmp, ext), force=True)
        written.append(str(path))
    if options.surface is not None:
        grid = plots.surface_csv(*engine.surface(options.turn))
        write_text_atomic(options.surface, grid, force=options.force)
        written.append(str(options.surface))
    return tuple(written)
