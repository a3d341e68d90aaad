"""The closed loop's speed and campaign figures, measured in one run.

* ``startup``: imports, the world's textures and a 4-s warm-up flight, paid once per process;
* ``demo_realtime_factor``: simulated seconds per wall second of the demo flight in a warm
  process (the loop itself) with rendered vision (render → tracked or matched keypoints →
  eight-point/RANSAC → Eq. 4 → Eq. 6 → fuzzy → PID → plant), default options (``klt``,
  the adaptive geometry cadence);
* ``vision_ms``: the per-frame time of each stage of that flight, median and mean over the
  camera frames, wall and process CPU (render, detect, track, match, undistort, ransac,
  homography, pose, refine, triangulate, eq6, memory, zone, control), and ``zone`` / ``control``
  again on the frame's own points alone, without the loop's memory;
* ``fly_command``: the same flight as the command ``quadavoid fly --scene demo --vision
  render`` in a fresh interpreter, start-up included (wall, real-time factor);
* ``depth_rel_error_median``: |z − z_true| / z_true of the loop's points against the
  renderer's true depth, over every frame of the flight;
* the same demo flight with the previous pipeline (``--before``: SIFT on every frame, matched
  per pair, the pure-rotation test on, the refinement on every inlier) for the ratios;
* ``cpu_s_per_sim_s``: process CPU seconds per simulated second, steadier than wall time on a
  shared machine;
* ``campaign_200_wall_s``: a 200-scene ``points`` campaign (three controllers each) on
  ``--workers`` processes, with the success and collision rates per controller;
* ``render_campaign_30_wall_s`` (``--render-scenes 30``): a render campaign.

    python benchmarks/bench_fly.py [--scenes 200] [--workers 2] [--render-scenes 30] [--before]

The last stdout line is one JSON object.
"""

from __future__ import annotations

import time

_T_START = time.perf_counter()

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import os  # noqa: E402
import resource  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from quadavoid.datasets import load_world  # noqa: E402
from quadavoid.sim.campaign import run_campaign  # noqa: E402
from quadavoid.sim.controllers import FuzzyController  # noqa: E402
from quadavoid.sim.loop import LoopOptions, fly_world  # noqa: E402
from quadavoid.sim.vision import RenderVisionOptions  # noqa: E402

_IMPORT_S = time.perf_counter() - _T_START

# The pipeline before tracking: SIFT with descriptors on every frame (first octave −1),
# matched per pair, the homography test and the refinement on every inlier, on every frame.
BEFORE = RenderVisionOptions(
    correspondences="sift", check_rotation=True, refine_max_points=0, geometry_every=1
)


def _children_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def startup() -> dict[str, float]:
    """What a process pays before its first frame: the imports, the world (textures), and a
    4-s warm-up flight (numba's cached kernels loaded, first frames rendered and tracked)."""
    tic = time.perf_counter()
    world = load_world("demo")
    load = time.perf_counter() - tic
    tic = time.perf_counter()
    fly_world(world, LoopOptions(vision="render", timeout_s=4.0))
    return {
        "imports_s": _IMPORT_S,
        "load_world_s": load,
        "warm_up_flight_s": time.perf_counter() - tic,
    }


def fly_command(out: str) -> dict[str, Any]:
    """The honest end-to-end figure: ``quadavoid fly --scene demo --vision render`` in a fresh
    interpreter, start-up and file output included."""
    cmd = [sys.executable, "-m", "quadavoid.cli", "fly", "--scene", "demo", "--vision", "render",
           "--out", out, "--force", "--json"]  # fmt: skip
    tic = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - tic
    s = json.loads(done.stdout)
    return {"wall_s": wall, "time_s": s["time_s"], "realtime_factor": s["time_s"] / wall,
            "success": s["success"]}  # fmt: skip


def profile_demo(render: RenderVisionOptions) -> dict[str, Any]:
    """Fly the demo with render vision in a warm process; speed, per-stage times, depth
    error, the bars."""
    world = load_world("demo")
    options = LoopOptions(vision="render", render=render)
    cpu0, tic = time.process_time(), time.perf_counter()
    flight = fly_world(world, options, keep_frames=True)
    wall, cpu = time.perf_counter() - tic, time.process_time() - cpu0
    s = flight.summary()
    stages: dict[str, dict[str, list[float]]] = {}
    for r in flight.log:
        for kind, times in (("wall", r.time_s), ("cpu", r.cpu_s)):
            for k, v in times.items():
                stages.setdefault(k, {"wall": [], "cpu": []})[kind].append(1e3 * v)
    n = len(flight.log)
    vision_ms = {
        k: {
            "wall_median": float(np.median(v["wall"])),
            "wall_mean": float(np.sum(v["wall"]) / n),  # per frame, frames without it count 0
            "cpu_median": float(np.median(v["cpu"])),
            "cpu_mean": float(np.sum(v["cpu"]) / n),
        }
        for k, v in stages.items()
    }
    vision_ms["total"] = {
        kind: float(sum(v[kind] for v in vision_ms.values())) for kind in ("wall_mean", "cpu_mean")
    }
    # Zone and control on each frame's own points (no memory), replayed on the flown states.
    states = flight.flight.sim.state
    t_log = flight.flight.t
    ctrl = FuzzyController(world.path.goal, options.controller_options.fuzzy)
    own: dict[str, list[float]] = {"zone": [], "control": []}
    for r in flight.log:
        if r.frame is None:
            continue
        i = min(int(np.searchsorted(t_log, r.t)), len(t_log) - 1)
        d = ctrl.decide(r.t, states[i], r.frame.points_in_base)
        for k in own:
            own[k].append(1e3 * d.cpu_s.get(k, 0.0))
    vision_ms["without_memory"] = {
        f"{k}_cpu_median": float(np.median(v)) if v else None for k, v in own.items()
    }
    vision_ms["points_per_frame_median"] = {
        "with_memory": float(np.median([r.num_points for r in flight.log])),
        # the frames that ran geometry (the others carry no points of their own)
        "frame_only": float(
            np.median([len(f.points_in_base) for f in flight.log.frames if f.estimated] or [0])
        ),
    }
    errors = [f.depth_rel_error for f in flight.log.frames if f.depth_rel_error is not None]
    err = np.concatenate(errors) if errors else np.zeros(0)
    err = err[np.isfinite(err)]
    return {
        "correspondences": render.correspondences,
        "status": s["status"],
        "success": s["success"],
        "min_clearance_m": s["min_clearance_m"],
        "path_ratio": s["path_ratio"],
        "time_s": s["time_s"],
        "wall_s": wall,
        "cpu_s": cpu,
        "realtime_factor": s["time_s"] / wall,
        "cpu_s_per_sim_s": cpu / s["time_s"],
        "vision_frames": s["vision_frames"],
        "vision_failures": s["vision_failures"],
        "depth_rel_error_median": float(np.median(err)) if err.size else None,
        "depth_rel_error_p90": float(np.percentile(err, 90)) if err.size else None,
        "depth_points": int(err.size),
        "vision_ms": vision_ms,
    }


def _line(name: str, d: dict[str, Any]) -> str:
    return (
        f"fly --scene demo (render, {name}): {d['status']}, clearance "
        f"{d['min_clearance_m']:.2f} m, path ratio {d['path_ratio']:.3f}, {d['time_s']:.1f} s "
        f"simulated in {d['wall_s']:.1f} s wall = {d['realtime_factor']:.2f}x real time, "
        f"{d['cpu_s_per_sim_s']:.3f} CPU s per simulated s, depth error median "
        f"{d['depth_rel_error_median']:.4f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=200, help="points campaign (0: none)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--render-scenes", type=int, default=0, help="also a render campaign")
    parser.add_argument("--before", action="store_true", help="also the pre-tracking pipeline")
    parser.add_argument("--no-demo", action="store_true", help="campaigns only")
    args = parser.parse_args()

    result: dict[str, Any] = {"load_average": list(os.getloadavg())}
    if not args.no_demo:
        _demo(result, args.before)
    _campaigns(result, args)
    result["load_average_end"] = list(os.getloadavg())
    print(json.dumps(result))


def _demo(result: dict[str, Any], before_too: bool) -> None:
    start = startup()
    print(
        f"start-up: imports {start['imports_s']:.2f} s, world {start['load_world_s']:.2f} s, "
        f"4-s warm-up flight {start['warm_up_flight_s']:.2f} s"
    )
    demo = profile_demo(RenderVisionOptions(measure_depth=True))
    print(_line(demo["correspondences"], demo))
    for k, v in demo["vision_ms"].items():
        print(f"  {k:24s} {v}")
    with tempfile.TemporaryDirectory() as tmp:
        command = fly_command(os.path.join(tmp, "flight"))
    print(
        f"fly --scene demo --vision render, end to end: {command['wall_s']:.1f} s wall for "
        f"{command['time_s']:.1f} s flown = {command['realtime_factor']:.2f}x real time"
    )
    result.update(
        startup=start,
        fly_command=command,
        demo_realtime_factor=demo["realtime_factor"],
        demo_wall_s=demo["wall_s"],
        demo_cpu_s_per_sim_s=demo["cpu_s_per_sim_s"],
        demo={k: demo[k] for k in ("status", "success", "min_clearance_m", "path_ratio")},
        vision_ms=demo["vision_ms"],
        depth_rel_error_median=demo["depth_rel_error_median"],
    )
    if before_too:
        before = profile_demo(dataclasses.replace(BEFORE, measure_depth=True))
        print(_line("before: sift, homography, full refine", before))
        result["before"] = {k: v for k, v in before.items() if k != "vision_ms"}
        result["before"]["vision_ms"] = before["vision_ms"]
        result["speedup_wall"] = (
            before["wall_s"] / before["time_s"] / (demo["wall_s"] / demo["time_s"])
        )
        result["speedup_cpu"] = before["cpu_s_per_sim_s"] / demo["cpu_s_per_sim_s"]


def _campaigns(result: dict[str, Any], args: argparse.Namespace) -> None:
    if args.scenes:
        camp = run_campaign(args.scenes, seed=0, vision="points", workers=args.workers)
        ctrl = camp.summary["controllers"]
        for name, s in ctrl.items():
            print(
                f"campaign {args.scenes} points, {name:9s}: success {s['success_rate']:.1%}, "
                f"collision {s['collision_rate']:.1%}, clearance p5 {s['clearance_m_p5']:.2f} m"
            )
        print(f"campaign wall {camp.wall_s:.1f} s on {args.workers} workers")
        result.update(
            {
                f"campaign_{args.scenes}_wall_s": camp.wall_s,
                "campaign_workers": args.workers,
                "campaign": {
                    n: {k: s[k] for k in ("success_rate", "collision_rate", "clearance_m_p5")}
                    for n, s in ctrl.items()
                },
                "straight_line_collision_rate": camp.summary["straight_line_collision_rate"],
            }
        )
    if args.render_scenes:
        cpu0 = _children_cpu_s()
        render = run_campaign(args.render_scenes, seed=0, vision="render", workers=args.workers)
        cpu = _children_cpu_s() - cpu0
        rows = render.rows
        sim_s = sum(r["time_s"] for r in rows if r["controller"] != "none")
        result["render_campaign"] = {
            n: {k: s[k] for k in ("success_rate", "collision_rate", "failed_scenes")}
            for n, s in render.summary["controllers"].items()
        }
        result[f"render_campaign_{args.render_scenes}_wall_s"] = render.wall_s
        # Worker processes' CPU (0 when they outlive the campaign) per simulated second flown
        # with vision (the straight baseline does not look).
        result["render_campaign_cpu_s"] = cpu
        result["render_campaign_cpu_s_per_vision_sim_s"] = cpu / sim_s if sim_s else None
        fuzzy = render.summary["controllers"].get("fuzzy", {})
        print(
            f"render campaign {args.render_scenes} scenes: wall {render.wall_s:.1f} s on "
            f"{args.workers} workers, fuzzy success {fuzzy.get('success_rate', math.nan):.1%}"
        )


if __name__ == "__main__":
    main()
