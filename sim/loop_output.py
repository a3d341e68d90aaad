"""Outputs of a closed-loop flight: flight.json, trajectory.csv, our Fig. 10, a rerun recording."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from quadavoid.fileio import check_writable, write_text_atomic, write_with_atomic
from quadavoid.frames import rotation_from_euler
from quadavoid.palette import (
    KEYPOINT_COLOUR,
    OBSTACLE_COLOUR,
    STAGE_COLOURS,
    STAGE_LABELS,
    ZONE_COLOUR,
    save_figure,
)
from quadavoid.sim.loop import LoopFlight
from quadavoid.sim.output import (
    FLIGHT_JSON,
    PLOT_PNG,
    TRAJECTORY_CSV,
    check_outputs,
    trajectory_csv,
)

# Fig. 10's named points: O on the ground and A above it coincide in the top view, so each has
# its own marker and label side.
POINT_STYLES = {
    "O": {"marker": "o", "s": 90, "facecolors": "none", "edgecolors": "k", "lw": 1.5},
    "A": {"marker": "^", "s": 36, "color": "k"},
    "D": {"marker": "*", "s": 120, "color": "k"},
}
LABEL_OFFSETS = {"O": (-14, -14), "A": (6, 6), "D": (6, 6)}


def write_loop_flight(
    lf: LoopFlight,
    out_dir: str | Path,
    *,
    plot: bool = False,
    rerun_path: str | Path | None = None,
    force: bool = False,
    published: Callable[[str], str] = str,
    figure_format: str = "png",
) -> dict[str, str]:
    """Write a closed-loop flight's outputs into ``out_dir``; returns ``{kind: path}``.

    ``published`` maps a written path to where it will be read from (a staging folder's files
    are published under another name); flight.json lists the published paths."""
    out = Path(out_dir)
    rr_path = None if rerun_path is None else Path(rerun_path)
    plot_name = PLOT_PNG if figure_format == "png" else f"trajectory.{figure_format}"
    check_outputs(out, plot=plot, rerun_path=rr_path, force=force)
    if plot and plot_name != PLOT_PNG:
        check_writable(out / plot_name, force=force)
    out.mkdir(parents=True, exist_ok=True)
    written = {
        "trajectory": str(
            write_text_atomic(out / TRAJECTORY_CSV, trajectory_csv(lf.flight), force=force)
        )
    }
    if plot:
        written["plot"] = str(
            write_with_atomic(
                out / plot_name, lambda p: plot_fig10(lf, p, figure_format), force=force
            )
        )
    if rr_path is not None:
        written["rerun"] = str(write_with_atomic(rr_path, lambda p: _rerun(lf, p), force=force))
    summary = lf.summary()
    summary["outputs"] = {k: published(v) for k, v in written.items()}
    text = json.dumps(summary, indent=2, allow_nan=False) + "\n"
    written["flight"] = str(write_text_atomic(out / FLIGHT_JSON, text, force=force))
    return {k: published(v) for k, v in written.items()}


def _zone_hulls(lf: LoopFlight) -> list[np.ndarray]:
    """The obstacle zone's horizontal hulls, each frame where one was found (Fig. 10's blue)."""
    hulls = []
    for record in lf.log:
        zone = record.decision.zone
        if zone is None or zone.geometry is None:
            continue
        for i in zone.zone:
            hulls.append(zone.obstacles[i].hull_xy)
    return hulls


def _keypoints(lf: LoopFlight, limit: int = 4000) -> np.ndarray:
    pts = [r.points for r in lf.log if len(r.points)]
    if not pts:
        return np.zeros((0, 3))
    allp = np.concatenate(pts)
    if len(allp) > limit:
        allp = allp[np.random.default_rng(0).choice(len(allp), limit, replace=False)]
    return allp


def plot_fig10(lf: LoopFlight, path: Path, format: str = "png") -> None:
    """Save :func:`fig10_figure` at ``path`` as ``format`` (png, svg, pdf)."""
    save_figure(fig10_figure(lf), path, format)


def fig10_figure(lf: LoopFlight) -> Any:
    """Our Fig. 10: 3-D view and top view — trajectory by stage, keypoints (red), the obstacle
    zone (blue), the true obstacles (grey outline), O, A and D, with a legend of each."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    f = lf.flight
    p = f.positions
    fig = Figure(figsize=(13, 5.6), constrained_layout=True)
    FigureCanvasAgg(fig)
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    kp = _keypoints(lf)
    if len(kp):
        ax3.scatter(kp[:, 0], kp[:, 1], kp[:, 2], s=1, c=KEYPOINT_COLOUR, alpha=0.25)
        ax2.scatter(kp[:, 0], kp[:, 1], s=1, c=KEYPOINT_COLOUR, alpha=0.25)
    hulls = _zone_hulls(lf)
    for hull in hulls:  # faint each, so that where the zone was seen often reads darker
        ax2.fill(hull[:, 0], hull[:, 1], color=ZONE_COLOUR, alpha=0.06, lw=0)
    cloud = lf.world.cloud
    judge = getattr(lf.world, "judge_points", None)  # a real sequence: vision and judge sets
    if judge is not None:
        _draw_real_sets(lf, ax2, ax3)
    elif len(cloud):
        c = cloud[:: max(1, len(cloud) // 5000)]
        ax3.scatter(c[:, 0], c[:, 1], c[:, 2], s=1, c="0.45", alpha=0.4)
        ax2.scatter(c[:, 0], c[:, 1], s=1, c="0.45", alpha=0.4)
    for ob in lf.world.obstacles:
        fp = np.vstack([ob.footprint, ob.footprint[:1]])
        ax2.plot(fp[:, 0], fp[:, 1], color=OBSTACLE_COLOUR, lw=1.2)
        for z in (ob.z_min, ob.z_max):
            ax3.plot(fp[:, 0], fp[:, 1], np.full(len(fp), z), color=OBSTACLE_COLOUR, lw=0.8)
        for x, y in ob.footprint:
            ax3.plot([x, x], [y, y], [ob.z_min, ob.z_max], color=OBSTACLE_COLOUR, lw=0.8)
    for stage, colour in STAGE_COLOURS.items():
        idx = np.flatnonzero(f.stage == stage)
        if idx.size == 0:
            continue
        # A stage may be entered more than once (BC, CD, BC…): draw each run on its own.
        breaks = np.flatnonzero(np.diff(idx) > 1)
        for k, run in enumerate(np.split(idx, breaks + 1)):
            seg = p[run[0] : run[-1] + 2]
            label = stage if k == 0 else None
            ax3.plot(seg[:, 0], seg[:, 1], seg[:, 2], color=colour, lw=2, label=label)
            ax2.plot(seg[:, 0], seg[:, 1], color=colour, lw=2, label=label)
    s = f.scenario
    points = {"O": s.start, "A": s.waypoints[0], "D": s.waypoints[-1]}
    for name, w in points.items():
        ax3.scatter(*w, **POINT_STYLES[name], zorder=5)
        ax3.text(w[0], w[1], w[2], f" {name}")
        ax2.scatter(w[0], w[1], **POINT_STYLES[name], zorder=5)
        ax2.annotate(
            name, (w[0], w[1]), textcoords="offset points", xytext=LABEL_OFFSETS[name],
            fontweight="bold",
        )  # fmt: skip
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax3.set_title("3-D view")
    ax2.set_xlabel("x [m]")
    ax2.set_ylabel("y [m]")
    if judge is not None:  # a whole street is drawn: show the flight's surroundings
        fin = p[np.all(np.isfinite(p), axis=1)]
        lo, hi = fin[:, :2].min(0) - 6.0, fin[:, :2].max(0) + 6.0
        ax2.set_xlim(lo[0], hi[0])
        ax2.set_ylim(lo[1], hi[1])
        ax2.set_aspect("equal", adjustable="box")
    else:
        ax2.set_aspect("equal", adjustable="datalim")
    ax2.grid(True, alpha=0.3)
    ax2.set_title("top view")
    handles = [
        Line2D([], [], color=c, lw=2, label=STAGE_LABELS[k]) for k, c in STAGE_COLOURS.items()
    ]
    marker = {"ls": "", "markeredgecolor": "k"}
    handles += [
        Line2D([], [], marker="o", markerfacecolor="none", ms=9, label="O start", **marker),
        Line2D([], [], marker="^", markerfacecolor="k", ms=7, label="A take-off point", **marker),
        Line2D([], [], marker="*", markerfacecolor="k", ms=11, label="D goal", **marker),
    ]
    handles.append(Line2D([], [], ls="", marker="o", color=KEYPOINT_COLOUR, label="keypoints"))
    if hulls:
        handles.append(Patch(color=ZONE_COLOUR, alpha=0.5, label="obstacle zone (as seen)"))
    if len(cloud):
        handles.append(Line2D([], [], ls="", marker="o", color="0.45", label="real cloud"))
    if lf.world.obstacles:
        handles.append(Line2D([], [], color=OBSTACLE_COLOUR, lw=1.2, label="true obstacles"))
    ax2.legend(handles=handles, loc="best", fontsize=8, framealpha=0.85)
    m = lf.summary()
    fig.suptitle(
        f"{m['scene']} ({m['vision']} vision, {m['controller']}): {m['status']}, "
        f"min clearance {_metres(m['min_clearance_m'])}, path {m['path_length_m']:.1f} m "
        f"({m['path_ratio']:.2f}× straight), {m['time_s']:.1f} s"
    )
    return fig


def _draw_real_sets(lf: LoopFlight, ax2, ax3) -> None:
    """A real sequence's two sets in two colours (points within 2 m of flight altitude in the
    top view), the covered region shaded and the judge voxels at flight altitude outlined."""
    world = lf.world
    z = float(world.path.start[2])
    cov = world.scene.coverage
    extent = (cov.origin[0], cov.origin[0] + cov.free.shape[1] * cov.cell_m,
              cov.origin[1], cov.origin[1] + cov.free.shape[0] * cov.cell_m)  # fmt: skip
    ax2.imshow(cov.covered, origin="lower", extent=extent, cmap="Greens", alpha=0.15,
               vmin=0, vmax=1.5, interpolation="nearest")  # fmt: skip
    occ = world.scene.occupancy.centres
    band = occ[np.abs(occ[:, 2] - z) <= 0.5]
    ax2.scatter(band[:, 0], band[:, 1], s=4, marker="s", c="tab:orange", alpha=0.7, lw=0,
                zorder=4, label="judge voxels at flight altitude")  # fmt: skip
    for pts, colour, label in ((world.cloud, "tab:cyan", "vision set"),
                               (world.judge_points, "tab:brown", "judge set")):  # fmt: skip
        c = pts[:: max(1, len(pts) // 5000)]
        ax3.scatter(c[:, 0], c[:, 1], c[:, 2], s=1, c=colour, alpha=0.3)
        near = c[np.abs(c[:, 2] - z) <= 2.0]
        ax2.scatter(near[:, 0], near[:, 1], s=1, c=colour, alpha=0.5, label=label)


def _metres(v: float | None) -> str:
    return "n/a (no obstacle)" if v is None else f"{v:.2f} m"


def _rerun(lf: LoopFlight, path: Path, rate_hz: float = 30.0) -> None:
    """Trajectory, body frame, camera images with keypoints, points, zone and commands."""
    from scipy.spatial.transform import Rotation

    from quadavoid.deps import import_rerun
    from quadavoid.recording import flight_blueprint, jpeg_image

    rr = import_rerun()
    rec = rr.RecordingStream("quadavoid_fly")
    rec.save(str(path), default_blueprint=flight_blueprint())
    f = lf.flight
    p = f.positions
    ok = np.all(np.isfinite(f.sim.state), axis=1)
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log("world/path", rr.LineStrips3D([p[ok]], colors=[[40, 120, 220]]), static=True)
    cloud = lf.world.cloud
    s = f.scenario
    rec.log(
        "world/waypoints",
        rr.Points3D([s.start, s.waypoints[0], s.waypoints[-1]], radii=0.1, labels=["O", "A", "D"]),
        static=True,
    )
    judge = getattr(lf.world, "judge_points", None)
    if judge is not None:  # a real sequence: what vision can see, and what judges
        rec.log("world/vision_set", rr.Points3D(cloud, colors=[[40, 190, 210]], radii=0.03),
                static=True)  # fmt: skip
        rec.log("world/judge_set", rr.Points3D(judge, colors=[[150, 90, 40]], radii=0.03),
                static=True)  # fmt: skip
        occ = lf.world.scene.occupancy
        rec.log("world/judge_voxels",
                rr.Boxes3D(centers=occ.centres, half_sizes=[[occ.voxel_m / 2] * 3],
                           colors=[[230, 140, 30]]), static=True)  # fmt: skip
    elif len(cloud):
        rec.log(
            "world/cloud", rr.Points3D(cloud, colors=[[120, 120, 120]], radii=0.02), static=True
        )
    for k, ob in enumerate(lf.world.obstacles):
        ring = np.vstack([ob.footprint, ob.footprint[:1]])
        strips = [np.column_stack([ring, np.full(len(ring), z)]) for z in (ob.z_min, ob.z_max)]
        strips += [np.array([[x, y, ob.z_min], [x, y, ob.z_max]]) for x, y in ob.footprint]
        rec.log(f"world/obstacles/{k}", rr.LineStrips3D(strips, colors=[[90, 90, 90]]), static=True)
    step = max(1, round(1.0 / (rate_hz * f.dt)))
    idx = np.flatnonzero(ok)[::step]
    quat = Rotation.from_matrix(rotation_from_euler(*f.sim.state[idx, 6:9].T)).as_quat()
    rec.log("world/body", rr.TransformAxes3D(0.5), static=True)
    rec.send_columns(
        "world/body",
        indexes=[rr.TimeColumn("time", duration=f.t[idx])],
        columns=rr.Transform3D.columns(translation=p[idx], quaternion=quat),
    )
    log = lf.log
    for record in log:
        rec.set_time("time", duration=record.t)
        if len(record.points):
            rec.log(
                "world/keypoints", rr.Points3D(record.points, colors=[[220, 30, 30]], radii=0.03)
            )
        zone = record.decision.zone
        if zone is not None and zone.geometry is not None:
            z = p[min(np.searchsorted(f.t, record.t), len(p) - 1), 2]
            hulls = [zone.obstacles[j].hull_xy for j in zone.zone]
            rec.log(
                "world/zone",
                rr.LineStrips3D(
                    [
                        np.column_stack([np.vstack([h, h[:1]]), np.full(len(h) + 1, z)])
                        for h in hulls
                    ],
                    colors=[[30, 90, 230]],
                ),
            )
        else:
            rec.log("world/zone", rr.Clear(recursive=False))
        cmd = record.decision.heading
        rec.log("commands/heading_cmd_deg", rr.Scalars(np.nan if cmd is None else np.degrees(cmd)))
        rec.log("commands/d_m", rr.Scalars(record.decision.d))
    for frame in log.frames:
        rec.set_time("time", duration=frame.t)
        if frame.image is not None:
            rec.log("camera/image", jpeg_image(rr, frame.image))
        if frame.pixels is not None and len(frame.pixels):
            rec.log(
                "camera/image/keypoints",
                rr.Points2D(frame.pixels, radii=1.5, colors=[[255, 60, 60]]),
            )
    rec.flush()
    rec.disconnect()
