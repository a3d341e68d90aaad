"""Real campaigns: blocked missions inside a real sequence model, flown by every controller.

Missions are drawn by :func:`quadavoid.datasets.sequence_world.draw_missions` (both ends in
seen free space, the straight line through the judge geometry at flight altitude, a way round
inside the covered region); each is flown by each controller with the same seed, vision noise
and odometry. Collisions and ``min_clearance_m`` are against the judge set's occupancy; the
vision-set clearance and the time outside the covered region are reported beside them. The
summary has the same per-controller rates (Wilson 95 % intervals), clearance percentiles and
exact McNemar tests as synthetic campaigns (:func:`quadavoid.sim.campaign.summarize`), plus the
share of missions whose straight line was blocked.
"""

from __future__ import annotations

import csv
import io
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadavoid.datasets.sequence_world import Mission, MissionOptions, RealScene, draw_missions
from quadavoid.fileio import staged_dir, write_text_atomic, write_with_atomic
from quadavoid.sim.campaign import paired_summary, summarize
from quadavoid.sim.controllers import CONTROLLERS, ControllerOptions
from quadavoid.sim.executors import ExecutorOptions, open_executor
from quadavoid.sim.loop import LoopOptions, fly_world

REAL_ROW_FIELDS = (
    "scene", "controller", "vision", "status", "success", "collision", "min_clearance_m",
    "judge_clearance_m", "vision_clearance_m", "outside_model_s", "path_length_m",
    "straight_line_m", "path_ratio", "time_s", "vision_frames", "vision_failures",
    "length_m", "blocked_m", "detour_m", "wall_s",
)  # fmt: skip


@dataclass(frozen=True)
class RealTask:
    """One mission flown by each of ``controllers`` (the unit of work of an executor)."""

    scene: RealScene
    mission: Mission
    controllers: tuple[str, ...]
    vision: str
    seed: int
    controller_options: ControllerOptions = field(default_factory=ControllerOptions)


def fly_mission(task: RealTask) -> tuple[list[dict[str, Any]], dict[str, np.ndarray]]:
    """Rows of ``flights.csv`` for one mission, and each controller's path (K, 3) for plots."""
    m = task.mission
    world = task.scene.world(m.start, m.goal, name=f"{task.scene.name} mission {m.index}")
    rows, paths = [], {}
    for c in task.controllers:
        tic = time.perf_counter()
        lf = fly_world(
            world,
            LoopOptions(
                vision=task.vision,
                controller=c,
                seed=task.seed + m.index,
                controller_options=task.controller_options,
            ),
        )
        s = lf.summary()
        row = {k: s.get(k) for k in REAL_ROW_FIELDS}
        row.update(
            scene=m.index,
            controller=c,
            vision=task.vision,
            length_m=round(m.length_m, 3),
            blocked_m=round(m.blocked_m, 3),
            detour_m=round(m.detour_m, 3),
            wall_s=time.perf_counter() - tic,
        )
        rows.append(row)
        p = lf.flight.positions
        paths[c] = p[np.all(np.isfinite(p), axis=1)][::10]
    return rows, paths


@dataclass(frozen=True)
class RealCampaignResult:
    scene: RealScene = field(repr=False)
    rows: list[dict[str, Any]]
    missions: list[Mission]
    summary: dict[str, Any]
    paths: dict[tuple[int, str], np.ndarray]
    outputs: dict[str, str]


def run_real_campaign(
    scene: RealScene,
    flights: int,
    *,
    seed: int = 0,
    vision: str = "points",
    controllers: tuple[str, ...] = tuple(CONTROLLERS),
    mission_options: MissionOptions | None = None,
    controller_options: ControllerOptions | None = None,
    executor: ExecutorOptions | None = None,
    out: Path | None = None,
    force: bool = False,
    progress: Callable[[str, int, int], None] | None = None,
) -> RealCampaignResult:
    """Draw ``flights`` blocked missions in ``scene`` and fly each with every controller;
    with ``out``, write flights.csv, missions.json, summary.json, campaign.png, real_scene.png
    (published whole)."""
    tic = time.perf_counter()
    mopt = mission_options or MissionOptions()
    missions, draw_stats = draw_missions(scene, flights, seed, mopt)
    controllers = tuple(controllers)
    copt = controller_options or ControllerOptions()
    tasks = [RealTask(scene, m, controllers, vision, seed, copt) for m in missions]
    rows: list[dict[str, Any]] = []
    paths: dict[tuple[int, str], np.ndarray] = {}
    total = len(tasks) * len(controllers)
    if progress is not None:
        progress("flying", 0, total)
    with open_executor(executor or ExecutorOptions()) as ex:
        for _i, (mission_rows, mission_paths) in ex.imap_unordered(fly_mission, tasks):
            rows.extend(mission_rows)
            for c, p in mission_paths.items():
                paths[(int(mission_rows[0]["scene"]), c)] = p
            if progress is not None:
                progress("flying", len(rows), total)
    order = {c: k for k, c in enumerate(controllers)}
    rows.sort(key=lambda r: (int(r["scene"]), order[r["controller"]]))
    summary = real_summary(scene, missions, draw_stats, rows, controllers, seed, vision, flights)
    summary["flight_height_m"] = mopt.height(scene)
    summary["wall_s"] = time.perf_counter() - tic
    result = RealCampaignResult(scene, rows, missions, summary, paths, {})
    if out is None:
        return result
    with staged_dir(out, force=force) as staging:
        written = write_real_campaign(result, staging)
    outputs = {k: str(Path(out) / Path(v).name) for k, v in written.items()}
    return RealCampaignResult(scene, rows, missions, dict(summary, outputs=outputs), paths, outputs)


def real_summary(
    scene: RealScene,
    missions: list[Mission],
    draw_stats: dict[str, Any],
    rows: list[dict[str, Any]],
    controllers: tuple[str, ...],
    seed: int,
    vision: str,
    requested: int,
) -> dict[str, Any]:
    """summary.json: the synthetic campaign's per-controller numbers (clearance = judge) plus
    the real scene's own: blocked share, vision clearance, time outside the covered region."""
    per = summarize(rows, controllers)
    for c, entry in per.items():
        rs = [r for r in rows if r["controller"] == c]
        vis = np.array([np.inf if r["vision_clearance_m"] is None else r["vision_clearance_m"]
                        for r in rs])  # fmt: skip
        out_s = np.array([r["outside_model_s"] for r in rs])
        entry["judge_clearance_m_p5"] = entry["clearance_m_p5"]
        entry["vision_clearance_m_p5"] = float(np.percentile(vis, 5)) if len(vis) else None
        entry["outside_model_s_median"] = float(np.median(out_s)) if len(out_s) else None
        entry["outside_model_s_max"] = float(out_s.max()) if len(out_s) else None
        entry["flights_outside_model"] = int((out_s > 0).sum())
    blocked = sum(m.blocked_m > 0 for m in missions)
    summary: dict[str, Any] = {
        "real": scene.source,
        "scenes": len(missions),
        "flights_requested": requested,
        "seed": seed,
        "vision": vision,
        "clearance": "min_clearance_m and collisions are against the judge set's occupancy",
        "blocked_share": blocked / len(missions) if missions else None,
        "scene_info": dict(scene.info),
        "judge": {
            "voxel_m": scene.options.voxel_m,
            "min_voxel_points": scene.options.min_voxel_points,
            "ground_margin_m": scene.options.ground_margin_m,
            "vision_frames": [int(f) for f in scene.vision_frames],
            "judge_frames": [int(f) for f in scene.judge_frames],
        },
        "draw": draw_stats,
        "flight_height_m": float(missions[0].start[2]) if missions else scene.flight_height_m,
        "controllers": per,
        "paired": paired_summary(rows, controllers),
    }
    if "none" in per:
        summary["straight_line_collision_rate"] = per["none"]["collision_rate"]
        summary["straight_line_collision_rate_ci95"] = per["none"]["collision_rate_ci95"]
    return summary


def write_real_campaign(result: RealCampaignResult, folder: Path) -> dict[str, str]:
    """The campaign's files in ``folder``: flights.csv, missions.json, summary.json and the
    two figures."""
    from quadavoid.sim.campaign import _plot

    folder = Path(folder)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=REAL_ROW_FIELDS, lineterminator="\n")
    writer.writeheader()
    for row in result.rows:
        writer.writerow({k: row.get(k) for k in REAL_ROW_FIELDS})
    written = {
        "flights": str(write_text_atomic(folder / "flights.csv", buf.getvalue(), force=True))
    }
    missions = json.dumps([m.to_dict() for m in result.missions], indent=1) + "\n"
    written["missions"] = str(write_text_atomic(folder / "missions.json", missions, force=True))
    written["plot"] = str(write_with_atomic(folder / "campaign.png", lambda p: _plot(result, p),
                                            force=True))  # fmt: skip
    written["scene_plot"] = str(
        write_with_atomic(
            folder / "real_scene.png", lambda p: plot_real_campaign(result, p), force=True
        )
    )
    outputs = {k: Path(v).name for k, v in written.items()}
    outputs["summary"] = "summary.json"
    text = json.dumps(dict(result.summary, outputs=outputs), indent=2, allow_nan=False) + "\n"
    written["summary"] = str(write_text_atomic(folder / "summary.json", text, force=True))
    return written


def plot_real_campaign(result: RealCampaignResult, path: Path) -> None:
    """Top view: covered region, the vision set and the judge set near flight altitude in two
    colours, judge voxels at flight altitude, each mission's straight line and the flown paths
    (fuzzy solid, others thin)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    s = result.summary
    z = s["flight_height_m"]
    fig = Figure(figsize=(11, 10), constrained_layout=True)
    ax = fig.subplots()
    sc = result.scene
    cov = sc.coverage
    extent = (cov.origin[0], cov.origin[0] + cov.free.shape[1] * cov.cell_m,
              cov.origin[1], cov.origin[1] + cov.free.shape[0] * cov.cell_m)  # fmt: skip
    ax.imshow(cov.covered, origin="lower", extent=extent, cmap="Greens", alpha=0.2, vmin=0,
              vmax=1.5, interpolation="nearest")  # fmt: skip
    occ = sc.occupancy.centres
    band = occ[np.abs(occ[:, 2] - z) <= 0.5]
    ax.scatter(band[:, 0], band[:, 1], s=5, marker="s", c="tab:orange", alpha=0.7, lw=0,
               zorder=4, label="judge voxels at flight altitude ± 0.5 m")  # fmt: skip
    for pts, colour, label in ((sc.vision_points, "tab:cyan", "vision set"),
                               (sc.judge_points, "tab:brown", "judge set")):  # fmt: skip
        near = pts[np.abs(pts[:, 2] - z) <= 2.0]
        ax.scatter(near[:, 0], near[:, 1], s=1.5, c=colour, alpha=0.6, label=f"{label} (±2 m)")
    cams = sc.T_base_from_cam[:, :3, 3]
    ax.plot(cams[:, 0], cams[:, 1], "k.", ms=2, label="cameras")
    colours = {"fuzzy": "tab:blue", "none": "tab:red", "potential": "tab:purple"}
    for m in result.missions:
        ax.plot([m.start[0], m.goal[0]], [m.start[1], m.goal[1]], color="0.4", lw=0.6, ls=":")
        ax.plot(*m.start[:2], "g^", ms=4)
        ax.plot(*m.goal[:2], "r*", ms=5)
    seen = set()
    for (_, c), p in result.paths.items():
        if c == "none":
            continue
        label = None if c in seen else f"{c} paths"
        seen.add(c)
        ax.plot(p[:, 0], p[:, 1], color=colours.get(c, "k"), lw=1.2 if c == "fuzzy" else 0.6,
                alpha=0.8, label=label)  # fmt: skip
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m] (base frame)")
    ax.set_ylabel("y [m]")
    ax.legend(loc="best", markerscale=4, fontsize=8)
    title = f"{Path(s['real']).name}: {s['scenes']} blocked missions at {z:.2f} m"
    for name, c in s["controllers"].items():
        title += f"; {name} success {100 * c['success_rate']:.0f} %"
    ax.set_title(title)
    fig.savefig(path, dpi=110, format="png")
