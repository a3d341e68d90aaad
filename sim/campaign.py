"""Campaigns: many random scenes, each flown by our controller and by the two baselines.

Every (scene, controller) flight is a task that depends only on the scene (drawn from the
campaign seed and its index, :func:`quadavoid.datasets.campaign.draw_scenes`) and the controller,
so the results are the same whatever the number of worker processes.
"""

from __future__ import annotations

import csv
import io
import json
import os
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from quadavoid.datasets.campaign import CampaignScene, draw_scenes
from quadavoid.fileio import check_writable, write_text_atomic, write_with_atomic
from quadavoid.sim.controllers import CONTROLLERS
from quadavoid.sim.loop import LoopOptions, fly_world
from quadavoid.sim.params import SimulationError
from quadavoid.sim.wind import Wind

ROW_FIELDS = (
    "scene", "controller", "vision", "obstacles", "status", "success", "collision",
    "min_clearance_m", "path_length_m", "straight_line_m", "path_ratio", "time_s",
    "vision_frames", "vision_failures", "gust_sigma", "pixel_sigma", "dropout", "wall_s",
)  # fmt: skip
FILES = ("flights.csv", "summary.json", "campaign.png")


def fly_task(scene: CampaignScene, controller: str, vision: str) -> dict[str, Any]:
    """Fly one scene with one controller (a :data:`~quadavoid.sim.controllers.CONTROLLERS`
    name); a row of ``flights.csv``."""
    tic = time.perf_counter()
    world = scene.world(textures=vision == "render")  # only rendered vision needs textures
    options = LoopOptions(
        vision=vision,
        controller=controller,
        seed=scene.seed,
        pixel_sigma=scene.pixel_sigma,
        dropout=scene.dropout,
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


def _fly_star(args: tuple[CampaignScene, str, str]) -> dict[str, Any]:
    return fly_task(*args)


@dataclass(frozen=True)
class CampaignResult:
    rows: list[dict[str, Any]]  # one per flight, ordered by (scene, controller)
    summary: dict[str, Any]
    wall_s: float


def summarize(rows: list[dict[str, Any]], controllers: tuple[str, ...]) -> dict[str, Any]:
    """Per controller: success and collision rates, clearance percentiles, path ratio, time."""
    out: dict[str, Any] = {}
    for c in controllers:
        rs = [r for r in rows if r["controller"] == c]
        if not rs:
            continue
        clear = np.array([r["min_clearance_m"] for r in rs])
        ok = [r for r in rs if r["success"]]
        out[c] = {
            "flights": len(rs),
            "success_rate": len(ok) / len(rs),
            "collision_rate": sum(r["collision"] for r in rs) / len(rs),
            "clearance_m_p5": float(np.percentile(clear, 5)),
            "clearance_m_p50": float(np.percentile(clear, 50)),
            "clearance_m_p95": float(np.percentile(clear, 95)),
            # Over successful flights only: a collided flight's path says nothing about detours.
            "path_ratio_median": float(np.median([r["path_ratio"] for r in ok])) if ok else None,
            "path_ratio_p90": float(np.percentile([r["path_ratio"] for r in ok], 90))
            if ok
            else None,
            "time_s_median": float(np.median([r["time_s"] for r in ok])) if ok else None,
            "vision_failure_rate": float(
                sum(r["vision_failures"] for r in rs) / max(sum(r["vision_frames"] for r in rs), 1)
            ),
        }
    return out


def run_campaign(
    scenes: int,
    *,
    seed: int = 0,
    vision: str = "points",
    workers: int = 1,
    controllers: tuple[str, ...] = tuple(CONTROLLERS),
    distribution: str | os.PathLike[str] = "default",
    on_flight: Callable[[dict[str, Any]], None] | None = None,
) -> CampaignResult:
    """Draw ``scenes`` random scenes and fly each with every controller."""
    for c in controllers:
        LoopOptions(vision=vision, controller=c)  # fail on a bad name before any scene is drawn
    if workers < 1:
        raise SimulationError(f"workers must be at least 1, got {workers}")
    tic = time.perf_counter()
    drawn = draw_scenes(scenes, seed, distribution)
    tasks = [(s, c, vision) for s in drawn for c in controllers]
    rows: list[dict[str, Any]] = []
    if workers == 1:
        for task in tasks:
            rows.append(fly_task(*task))
            if on_flight:
                on_flight(rows[-1])
    else:
        # spawn, not fork: the parent may hold open3d/numba threads that fork does not copy.
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
            for row in pool.map(_fly_star, tasks, chunksize=max(1, len(tasks) // (8 * workers))):
                rows.append(row)
                if on_flight:
                    on_flight(row)
    summary = {
        "scenes": scenes,
        "seed": seed,
        "vision": vision,
        "workers": workers,
        "distribution": str(distribution),
        "controllers": summarize(rows, controllers),
    }
    if "none" in controllers:
        summary["straight_line_collision_rate"] = summary["controllers"]["none"]["collision_rate"]
    wall = time.perf_counter() - tic
    summary["wall_s"] = wall
    return CampaignResult(rows, summary, wall)


def check_campaign_outputs(out_dir: Path, *, force: bool) -> None:
    for name in FILES:
        check_writable(Path(out_dir) / name, force=force)


def write_campaign(
    result: CampaignResult, out_dir: str | Path, *, force: bool = False
) -> dict[str, str]:
    out = Path(out_dir)
    check_campaign_outputs(out, force=force)
    out.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=ROW_FIELDS)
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


def _plot(result: CampaignResult, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    ctrl = result.summary["controllers"]
    names = list(ctrl)
    fig = Figure(figsize=(12, 4.2), constrained_layout=True)
    ax1, ax2, ax3 = fig.subplots(1, 3)
    x = np.arange(len(names))
    ax1.bar(x - 0.2, [ctrl[n]["success_rate"] * 100 for n in names], 0.4, label="success")
    ax1.bar(x + 0.2, [ctrl[n]["collision_rate"] * 100 for n in names], 0.4, label="collision")
    ax1.set_xticks(x, names)
    ax1.set_ylabel("% of flights")
    ax1.set_ylim(0, 105)
    ax1.legend()
    ax1.set_title("outcome")
    for n in names:
        c = np.array([r["min_clearance_m"] for r in result.rows if r["controller"] == n])
        ax2.hist(np.clip(c, 0, 6), bins=30, range=(0, 6), histtype="step", lw=1.5, label=n)
    ax2.axvline(0.3, color="k", ls="--", lw=1)
    ax2.set_xlabel("minimum clearance [m] (dashed: vehicle radius)")
    ax2.set_ylabel("flights")
    ax2.legend()
    ax2.set_title("clearance")
    for n in names:
        pr = [r["path_ratio"] for r in result.rows if r["controller"] == n and r["success"]]
        if pr:
            ax3.hist(pr, bins=30, range=(0.95, 1.6), histtype="step", lw=1.5, label=n)
    ax3.set_xlabel("path length / straight line (successful flights)")
    ax3.legend()
    ax3.set_title("detour")
    s = result.summary
    fig.suptitle(f"campaign: {s['scenes']} scenes, {s['vision']} vision, seed {s['seed']}")
    fig.savefig(path, dpi=100, format="png")
