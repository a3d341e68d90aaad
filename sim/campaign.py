"""Campaigns: many random scenes, each flown by our controller and by the two baselines.

Every (scene, controller) flight depends only on the scene (drawn from the campaign seed and its
index, :func:`quadavoid.datasets.campaign.draw_scenes`) and the controller, so the results are
the same whatever runs them: this process, local processes or a Dask cluster
(:mod:`quadavoid.sim.executors`). The unit of work is one scene flown by every controller (the
scene's features are measured once). :func:`run_campaign_folder` streams each finished flight to
a staging folder's ``flights.csv`` (:mod:`quadavoid.sim.journal`), can resume an interrupted
campaign, and publishes the folder when done; ``summary.json`` carries Wilson 95 % intervals for
every rate, the failing scenes and exact McNemar tests between controllers
(:mod:`quadavoid.sim.stats`).
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadavoid.datasets.campaign import CampaignScene, distribution_file, scene_drawer
from quadavoid.errors import OptionsError
from quadavoid.fileio import check_writable, is_empty_dir, write_text_atomic, write_with_atomic
from quadavoid.sim.controllers import CAMPAIGN_CONTROLLERS
from quadavoid.sim.executors import ExecutorOptions, open_executor
from quadavoid.sim.features import narrowest_gap_m
from quadavoid.sim.journal import (
    CampaignParams,
    FlightJournal,
    ResumeError,
    file_sha256,
    publish,
    staging_dir,
)
from quadavoid.sim.loop import LoopOptions, fly_world
from quadavoid.sim.stats import paired_tests, wilson_interval
from quadavoid.sim.vision import RenderVisionOptions
from quadavoid.sim.wind import Wind

ROW_FIELDS = (
    "scene", "controller", "vision", "obstacles", "narrowest_gap_m", "status", "success",
    "collision", "min_clearance_m", "path_length_m", "straight_line_m", "path_ratio", "time_s",
    "vision_frames", "vision_failures", "gust_sigma", "pixel_sigma", "dropout", "wall_s",
)  # fmt: skip
# How flights.csv reads back (a resumed campaign sums the same numbers as an uninterrupted one:
# Python writes the shortest text that reads back to the same float).
_ROW_TYPES: dict[str, Callable[[str], Any]] = {
    "scene": int, "controller": str, "vision": str, "obstacles": int, "narrowest_gap_m": float,
    "status": str, "success": lambda v: {"True": True, "False": False}[v],
    "collision": lambda v: {"True": True, "False": False}[v],
    "min_clearance_m": lambda v: None if v == "" else float(v), "path_length_m": float,
    "straight_line_m": float, "path_ratio": float, "time_s": float, "vision_frames": int,
    "vision_failures": int, "gust_sigma": float, "pixel_sigma": float, "dropout": float,
    "wall_s": float,
}  # fmt: skip
# Columns that are not a function of (seed, scene, controller): left out when comparing runs.
WALL_FIELDS = ("wall_s",)
FILES = ("flights.csv", "summary.json", "campaign.png")


def fly_task(
    scene: CampaignScene,
    controller: str,
    vision: str,
    drop_uncertain: bool = True,
    render: RenderVisionOptions | None = None,
) -> dict[str, Any]:
    """Fly one scene with one controller (a :data:`~quadavoid.sim.controllers.CONTROLLERS`
    name); a row of ``flights.csv``. ``drop_uncertain``: render vision's
    :attr:`~quadavoid.sim.vision.RenderVisionOptions.drop_uncertain`; ``render``: all of render
    vision's options instead (``drop_uncertain`` is then theirs)."""
    tic = time.perf_counter()
    world = scene.world(textures=vision == "render")  # only rendered vision needs textures
    options = LoopOptions(
        vision=vision,
        controller=controller,
        seed=scene.seed,
        pixel_sigma=scene.pixel_sigma,
        dropout=scene.dropout,
        render=render or RenderVisionOptions(drop_uncertain=drop_uncertain),
    )
    wind = Wind.gusts(sigma=scene.gust_sigma, seed=scene.seed) if scene.gust_sigma > 0 else None
    s = fly_world(world, options, wind=wind).summary()
    row = {k: s[k] for k in ROW_FIELDS if k in s}
    row.update(
        scene=scene.index,
        controller=controller,
        vision=vision,
        obstacles=len(world.obstacles),
        gust_sigma=scene.gust_sigma,
        pixel_sigma=scene.pixel_sigma,
        dropout=scene.dropout,
        wall_s=time.perf_counter() - tic,
    )
    return row


def parse_row(raw: dict[str, str]) -> dict[str, Any]:
    """A row of ``flights.csv`` as text back to the values :func:`fly_task` returned."""
    return {k: conv(raw[k]) for k, conv in _ROW_TYPES.items()}


def _row_key(row: dict[str, Any]) -> tuple[int, str]:
    return (int(row["scene"]), str(row["controller"]))


@dataclass(frozen=True)
class SceneTask:
    """One unit of work: a scene flown by each of ``controllers``."""

    scene: CampaignScene
    controllers: tuple[str, ...]
    vision: str
    drop_uncertain: bool = True  # render vision: frames with an uncertain pose give no points


def fly_scene(task: SceneTask) -> list[dict[str, Any]]:
    """Fly one scene with each controller of the task; rows of ``flights.csv``."""
    radius = LoopOptions(vision=task.vision, controller=task.controllers[0]).radius_m
    gap = narrowest_gap_m(task.scene.world(), radius)
    rows = []
    for c in task.controllers:
        row = fly_task(task.scene, c, task.vision, task.drop_uncertain)
        row["narrowest_gap_m"] = round(gap, 3)
        rows.append(row)
    return rows


@dataclass(frozen=True)
class CampaignResult:
    rows: list[dict[str, Any]]  # one per flight, ordered by (scene, controller)
    summary: dict[str, Any]
    wall_s: float
    flown: int = 0  # flights flown by this run (the others were resumed)
    outputs: dict[str, str] = field(default_factory=dict)  # written files, when written


def _rate(k: int, n: int) -> dict[str, Any]:
    lo, hi = wilson_interval(k, n)
    return {"rate": k / n, "ci95": [lo, hi]}


def summarize(rows: list[dict[str, Any]], controllers: tuple[str, ...]) -> dict[str, Any]:
    """Per controller: success and collision rates with their Wilson 95 % intervals, the failing
    scenes, clearance percentiles, path ratio, time."""
    out: dict[str, Any] = {}
    for c in controllers:
        rs = [r for r in rows if r["controller"] == c]
        if not rs:
            continue
        clear = np.array([np.inf if r["min_clearance_m"] is None else r["min_clearance_m"]
                          for r in rs])  # fmt: skip
        ok = [r for r in rs if r["success"]]
        collided = sum(bool(r["collision"]) for r in rs)
        frames = sum(r["vision_frames"] for r in rs)
        failures = sum(r["vision_failures"] for r in rs)
        success, collision = _rate(len(ok), len(rs)), _rate(collided, len(rs))
        out[c] = {
            "flights": len(rs),
            "success_rate": success["rate"],
            "success_rate_ci95": success["ci95"],
            "collision_rate": collision["rate"],
            "collision_rate_ci95": collision["ci95"],
            "failed_scenes": sorted(int(r["scene"]) for r in rs if not r["success"]),
            "collided_scenes": sorted(int(r["scene"]) for r in rs if r["collision"]),
            "clearance_m_p5": _finite(np.percentile(clear, 5)),
            "clearance_m_p50": _finite(np.percentile(clear, 50)),
            "clearance_m_p95": _finite(np.percentile(clear, 95)),
            # Over successful flights only: a collided flight's path says nothing about detours.
            "path_ratio_median": float(np.median([r["path_ratio"] for r in ok])) if ok else None,
            "path_ratio_p90": float(np.percentile([r["path_ratio"] for r in ok], 90))
            if ok
            else None,
            "time_s_median": float(np.median([r["time_s"] for r in ok])) if ok else None,
            "vision_failure_rate": float(failures / max(frames, 1)),
            # Frames of one flight are not independent: this interval is too narrow to compare
            # controllers by; it bounds the per-frame rate of this set of flights.
            "vision_failure_rate_ci95": list(wilson_interval(failures, frames)) if frames else None,
        }
    return out


def _finite(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def paired_summary(rows: list[dict[str, Any]], controllers: tuple[str, ...]) -> dict[str, Any]:
    """``{"A_vs_B": {"success": {...}, "collision": {...}}}``: exact McNemar tests on the scenes
    both flew (see :func:`quadavoid.sim.stats.paired_tests`)."""
    out: dict[str, Any] = {}
    for t in paired_tests(rows, controllers, ("success", "collision")):
        out.setdefault(f"{t.a}_vs_{t.b}", {})[t.outcome] = t.to_dict()
    return out


def campaign_summary(
    rows: list[dict[str, Any]],
    *,
    scenes: int,
    seed: int,
    vision: str,
    controllers: tuple[str, ...],
    distribution: str,
    executor: ExecutorOptions,
) -> dict[str, Any]:
    summary: dict[str, Any] = {
        "scenes": scenes,
        "seed": seed,
        "vision": vision,
        "workers": executor.workers,
        "executor": executor.describe(),
        "distribution": str(distribution),
        "controllers": summarize(rows, controllers),
        "paired": paired_summary(rows, controllers),
    }
    if "none" in controllers and "none" in summary["controllers"]:
        none = summary["controllers"]["none"]
        summary["straight_line_collision_rate"] = none["collision_rate"]
        summary["straight_line_collision_rate_ci95"] = none["collision_rate_ci95"]
    return summary


def _check(scenes: int, vision: str, controllers: tuple[str, ...]) -> None:
    if not isinstance(scenes, int) or scenes < 1:
        raise OptionsError("scenes", f"must be a whole number ≥ 1, got {scenes!r}")
    if not controllers:
        raise OptionsError("controllers", "must name at least one controller, got none")
    if len(set(controllers)) != len(controllers):
        raise OptionsError("controllers", f"lists a controller twice: {', '.join(controllers)}")
    for c in controllers:
        LoopOptions(vision=vision, controller=c)  # fail on a bad name before any scene is drawn


class _Progress:
    """Calls ``progress(text, done, total)`` with the rate of this run and an ETA."""

    def __init__(self, progress: Callable[[str, int, int], None] | None, total: int, done: int):
        self.progress, self.total, self.start_done = progress, total, done
        self.done, self.tic = done, time.perf_counter()
        self._emit()

    def step(self, n: int = 1) -> None:
        self.done += n
        self._emit()

    def _emit(self) -> None:
        if self.progress is None:
            return
        flown, dt = self.done - self.start_done, time.perf_counter() - self.tic
        text = "flying"
        if flown and dt > 0:
            rate = flown / dt
            eta = (self.total - self.done) / rate
            text = f"flying, {rate * 60:.0f} flights/min, ETA {_duration(eta)}"
        self.progress(text, self.done, self.total)


def _duration(s: float) -> str:
    s = round(s)
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


def run_campaign(
    scenes: int,
    *,
    seed: int = 0,
    vision: str = "points",
    workers: int = 1,
    controllers: tuple[str, ...] = CAMPAIGN_CONTROLLERS,
    distribution: str | os.PathLike[str] = "default",
    on_flight: Callable[[dict[str, Any]], None] | None = None,
    executor: ExecutorOptions | None = None,
    journal: FlightJournal | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    drop_uncertain: bool = True,
) -> CampaignResult:
    """Draw ``scenes`` random scenes and fly each with every controller.

    ``executor`` chooses where the flights run (default: ``workers`` local processes).
    With a ``journal`` every finished flight is appended to it as it arrives, and the flights it
    already holds are not flown again. ``on_flight(row)`` is called for each flight flown here,
    in the order they finish; ``progress(text, done, total)`` counts flights (resumed included).
    """
    controllers = tuple(controllers)
    _check(scenes, vision, controllers)
    if executor is None:
        executor = ExecutorOptions(workers=workers)
    tic = time.perf_counter()
    draw = scene_drawer(seed, distribution)  # a bad distribution fails before any start-up
    todo = [
        (i, missing)
        for i in range(scenes)
        if (missing := tuple(c for c in controllers if journal is None or (i, c) not in journal))
    ]
    # Drawn lazily: the executor's workers start flying while the later scenes are drawn.
    tasks = (SceneTask(draw(i), missing, vision, drop_uncertain) for i, missing in todo)
    total = scenes * len(controllers)
    rows: list[dict[str, Any]] = [] if journal is None else list(journal.rows.values())
    bar = _Progress(progress, total, len(rows))
    flown = 0
    if todo:
        with open_executor(executor) as ex:
            for _i, scene_rows in ex.imap_unordered(fly_scene, tasks):
                for row in scene_rows:
                    if journal is not None and not journal.append(row):
                        continue  # already recorded: never counted twice
                    rows.append(row)
                    flown += 1
                    if on_flight:
                        on_flight(row)
                bar.step(len(scene_rows))
    order = {c: k for k, c in enumerate(controllers)}
    rows.sort(key=lambda r: (int(r["scene"]), order[r["controller"]]))
    summary = campaign_summary(
        rows,
        scenes=scenes,
        seed=seed,
        vision=vision,
        controllers=controllers,
        distribution=str(distribution),
        executor=executor,
    )
    if vision == "render":
        summary["drop_uncertain"] = drop_uncertain
    wall = time.perf_counter() - tic
    summary["flights_flown"] = flown
    summary["flights_resumed"] = 0 if journal is None else journal.resumed
    summary["wall_s"] = wall
    return CampaignResult(rows, summary, wall, flown)


def campaign_params(
    scenes: int,
    seed: int,
    vision: str,
    controllers: tuple[str, ...],
    distribution: str | os.PathLike[str],
    drop_uncertain: bool = True,
) -> CampaignParams:
    return CampaignParams(
        scenes=scenes,
        seed=seed,
        vision=vision,
        controllers=tuple(controllers),
        distribution=str(distribution),
        distribution_sha256=file_sha256(distribution_file(distribution)),
        drop_uncertain=drop_uncertain,
    )


def out_for_resume(folder: str | os.PathLike[str]) -> Path:
    """The output folder of the campaign to resume, given it or its staging folder."""
    p = Path(folder)
    if p.name.startswith(".") and p.name.endswith(".partial"):
        return p.parent / p.name[1 : -len(".partial")]
    return p


def run_campaign_folder(
    out: str | os.PathLike[str],
    scenes: int,
    *,
    seed: int = 0,
    vision: str = "points",
    controllers: tuple[str, ...] = CAMPAIGN_CONTROLLERS,
    distribution: str | os.PathLike[str] = "default",
    executor: ExecutorOptions | None = None,
    resume: bool = False,
    force: bool = False,
    progress: Callable[[str, int, int], None] | None = None,
    on_flight: Callable[[dict[str, Any]], None] | None = None,
    figure_format: str = "png",
    drop_uncertain: bool = True,
) -> CampaignResult:
    """Fly a campaign into the folder ``out``: ``flights.csv``, ``summary.json``,
    ``campaign.png`` (or ``.svg``, ``.pdf``: ``figure_format``) and ``campaign.json`` (the
    parameters).

    The flights stream into the staging folder :func:`quadavoid.sim.journal.staging_dir`
    (``out``) as they finish; when all are flown, ``flights.csv`` is rewritten sorted by
    (scene, controller), the summary and plot are added and the folder is published as ``out``
    with one rename. An interruption (KeyboardInterrupt, a crash) leaves the staging folder:
    ``resume=True`` with the same ``out`` and parameters flies only what is missing.
    An existing ``out`` is refused unless ``force`` — checked before any flight and again at
    publication.
    """
    controllers = tuple(controllers)
    _check(scenes, vision, controllers)
    scene_drawer(seed, distribution)  # a bad distribution is an error before any folder exists
    executor = executor or ExecutorOptions()
    out = out_for_resume(out) if resume else Path(out)
    if out.exists() and not force and not is_empty_dir(out):
        if resume and (out / "summary.json").is_file():
            raise ResumeError(f"nothing to resume: {out} is a finished campaign")
        check_writable(out, force=False)
    staging = staging_dir(out)
    if resume and not staging.is_dir():
        raise ResumeError(f"no interrupted campaign to resume for {out} (looked in {staging})")
    params = campaign_params(scenes, seed, vision, controllers, distribution, drop_uncertain)
    order = {c: k for k, c in enumerate(controllers)}
    try:
        with FlightJournal.open(
            staging, params, ROW_FIELDS, _row_key, parse_row, resume=resume, force=force
        ) as journal:
            result = run_campaign(
                scenes,
                seed=seed,
                vision=vision,
                controllers=controllers,
                distribution=distribution,
                executor=executor,
                journal=journal,
                progress=progress,
                on_flight=on_flight,
                drop_uncertain=drop_uncertain,
            )
            journal.rewrite_sorted(lambda r: (int(r["scene"]), order[r["controller"]]))
            written = {"flights": str(out / "flights.csv"), "params": str(out / "campaign.json")}
            plot_name = f"campaign.{figure_format}"
            written["plot"] = str(out / plot_name)
            write_with_atomic(
                staging / plot_name, lambda p: _plot(result, p, figure_format), force=True
            )
            written["summary"] = str(out / "summary.json")
            summary = dict(result.summary, outputs=dict(written))
            text = json.dumps(summary, indent=2, allow_nan=False) + "\n"
            write_text_atomic(staging / "summary.json", text, force=True)
    except Exception:
        # A failure (not an interruption) before any flight finished leaves no resume point.
        if not resume and not _flown_any(staging):
            shutil.rmtree(staging, ignore_errors=True)
        raise
    publish(staging, out, force=force)
    return CampaignResult(result.rows, summary, result.wall_s, result.flown, written)


def _flown_any(staging: Path) -> bool:
    csv_path = staging / "flights.csv"
    return csv_path.is_file() and len(csv_path.read_text().splitlines()) > 1


def check_campaign_outputs(out_dir: Path, *, force: bool) -> None:
    for name in FILES:
        check_writable(Path(out_dir) / name, force=force)


def write_campaign(
    result: CampaignResult, out_dir: str | Path, *, force: bool = False
) -> dict[str, str]:
    """Write an in-memory campaign's files into ``out_dir`` (no staging, no resume)."""
    out = Path(out_dir)
    check_campaign_outputs(out, force=force)
    out.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=ROW_FIELDS, lineterminator="\n")
    writer.writeheader()
    for row in result.rows:
        writer.writerow({k: row.get(k) for k in ROW_FIELDS})
    written = {"flights": str(write_text_atomic(out / "flights.csv", buf.getvalue(), force=force))}
    written["plot"] = str(
        write_with_atomic(out / "campaign.png", lambda p: _plot(result, p), force=force)
    )
    summary = dict(result.summary, outputs=dict(written))
    text = json.dumps(summary, indent=2, allow_nan=False) + "\n"
    written["summary"] = str(write_text_atomic(out / "summary.json", text, force=force))
    return written


def _plot(result: CampaignResult, path: Path, format: str = "png") -> None:
    from quadavoid.palette import save_figure

    save_figure(campaign_figure(result), path, format)


def campaign_figure(result: CampaignResult) -> Any:
    """campaign.png: outcome rates with Wilson 95 % intervals, clearance and detour histograms;
    one colour per controller on every panel (:mod:`quadavoid.palette`)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    from quadavoid.palette import controller_colour, integer_ticks

    ctrl = result.summary["controllers"]
    names = list(ctrl)
    colours = [controller_colour(n, names) for n in names]
    fig = Figure(figsize=(12, 4.2), constrained_layout=True)
    FigureCanvasAgg(fig)
    ax1, ax2, ax3 = fig.subplots(1, 3)
    x = np.arange(len(names))
    for dx, key, hatch in ((-0.2, "success", None), (0.2, "collision", "///")):
        rate = np.array([ctrl[n][f"{key}_rate"] for n in names]) * 100
        ci = np.array([ctrl[n][f"{key}_rate_ci95"] for n in names]).reshape(-1, 2).T * 100
        # Wilson intervals are not symmetric about the rate: give both arms.
        err = np.clip(np.abs(ci - rate), 0, None)
        ax1.bar(
            x + dx, rate, 0.4, yerr=err, capsize=4, color="white" if hatch else colours,
            edgecolor=colours, hatch=hatch, lw=1.5,
        )  # fmt: skip
    ax1.set_xticks(x, names)
    ax1.set_xlabel("controller")
    ax1.set_ylabel("flights [%] (error bars: Wilson 95 % interval)")
    ax1.set_ylim(0, 105)
    ax1.legend(
        handles=[
            Patch(facecolor="0.5", edgecolor="0.5", label="success"),
            Patch(facecolor="white", edgecolor="0.5", hatch="///", label="collision"),
        ]
    )
    ax1.set_title("outcome")
    for n, colour in zip(names, colours, strict=True):
        c = np.array([r["min_clearance_m"] for r in result.rows if r["controller"] == n])
        ax2.hist(
            np.clip(c, 0, 6), bins=30, range=(0, 6), histtype="step", lw=1.5, label=n, color=colour
        )
    ax2.axvline(0.3, color="k", ls="--", lw=1)
    ax2.set_xlabel("minimum clearance [m] (dashed: vehicle radius)")
    ax2.set_ylabel("flights [count]")
    integer_ticks(ax2.yaxis)
    ax2.legend()
    ax2.set_title("clearance")
    for n, colour in zip(names, colours, strict=True):
        pr = [r["path_ratio"] for r in result.rows if r["controller"] == n and r["success"]]
        if pr:
            ax3.hist(pr, bins=30, range=(0.95, 1.6), histtype="step", lw=1.5, label=n, color=colour)
    ax3.set_xlabel("path length / straight line [-] (successful flights)")
    ax3.set_ylabel("flights [count]")
    integer_ticks(ax3.yaxis)
    if ax3.patches:
        ax3.legend()
    ax3.set_title("detour")
    s = result.summary
    fig.suptitle(f"campaign: {s['scenes']} scenes, {s['vision']} vision, seed {s['seed']}")
    return fig
