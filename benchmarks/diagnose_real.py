"""Why a real-campaign mission fails: per mission, the closest approach to the judge, what the
vehicle's vision held at that moment and what the obstacle zone made of it.

    python benchmarks/diagnose_real.py REC_DIR [--flights 30] [--controller fuzzy] [--only 3,7]
        [--plan-margin M] [--lead-in L] [--height H]   (MissionOptions; default: the campaign's)
        [--zbuffer-window W]   (JudgeOptions)

REC_DIR is a ``reconstruct --mode sequence`` output folder. The missions are those
``campaign --real REC_DIR --flights N`` draws (same seed). Per mission one line of the outcome,
then, for a flight that collided or did not reach the goal, the closest approach:

* ``judge``: the nearest occupied judge voxel (its centre, its height above the ground, how
  many judge voxels lie within 1 m of it: a lone voxel is a sparse edge);
* ``model``: how many vision-set points lie within 1 m of that voxel (what the vision set could
  have shown there at all) and their height range;
* ``seen``: how many of the points the controller was given in the last frame before the
  closest approach lie within 1.5 m of the vehicle there, and of those in the altitude slab;
* ``zone``: that frame's decision, d, θ, obstacles found / in the corridor / in the zone, and
  the decisions of the 3 s before.
"""

from __future__ import annotations

import argparse
import math
import time
from collections import Counter

import numpy as np
from scipy.spatial import cKDTree

from quadavoid.datasets.sequence_world import (
    JudgeOptions,
    MissionOptions,
    draw_missions,
    load_real_scene,
)
from quadavoid.sim.loop import LoopOptions, fly_world


def diagnose(scene, mission, controller: str, seed: int) -> dict:
    world = scene.world(mission.start, mission.goal, name=f"mission {mission.index}")
    lf = fly_world(world, LoopOptions(vision="points", controller=controller, seed=seed))
    s = lf.summary()
    out = {"summary": s, "lines": []}
    pos = lf.flight.positions
    t = lf.flight.t
    k = int(np.nanargmin(lf.clearance))
    p = pos[k]
    occ = scene.occupancy
    _, vi = occ.tree.query(p)
    voxel = occ.centres[vi]
    n_vox = len(occ.tree.query_ball_point(voxel, 1.0))
    vis = scene.vision_points
    near_model = vis[cKDTree(vis).query_ball_point(voxel, 1.0)]
    zr = f"z {near_model[:, 2].min():.2f}..{near_model[:, 2].max():.2f}" if len(near_model) else "-"
    out["lines"].append(
        f"  closest t={t[k]:.1f}s at ({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f}) clearance "
        f"{lf.clearance[k]:.2f} m; judge voxel ({voxel[0]:.2f}, {voxel[1]:.2f}, z {voxel[2]:.2f})"
        f" with {n_vox} judge voxels within 1 m; model: {len(near_model)} vision points within"
        f" 1 m of it ({zr})"
    )
    recs = [r for r in lf.log.records if r.t <= t[k] + 1e-9]
    if recs and controller != "none":
        r = recs[-1]
        pts = r.points
        if len(pts):
            dh = np.linalg.norm(pts[:, :2] - p[:2], axis=1)
            close = dh < 1.5
            slab = close & (np.abs(pts[:, 2] - p[2]) <= 1.0)
            seen = f"{int(close.sum())} within 1.5 m horizontally, {int(slab.sum())} in the slab"
        else:
            seen = "no points"
        zone = r.decision.zone
        if zone is not None:
            zs = (
                f"{len(zone.obstacles)} obstacles, {len(zone.in_corridor)} in corridor, "
                f"{len(zone.zone)} in zone"
            )
        else:
            zs = "-"
        before = Counter(x.decision.name for x in recs if t[k] - 3.0 <= x.t)
        out["lines"].append(
            f"  seen at t={r.t:.1f}s: {len(pts)} points, {seen}; decision {r.decision.name}"
            f" d={r.decision.d:.2f} θ={math.degrees(r.decision.theta):.0f}°; {zs};"
            f" last 3 s: {dict(before)}"
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("rec")
    ap.add_argument("--flights", type=int, default=30)
    ap.add_argument("--controller", default="fuzzy")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", default="")
    ap.add_argument("--plan-margin", type=float, default=MissionOptions.plan_margin_m)
    ap.add_argument("--lead-in", type=float, default=MissionOptions.lead_in_m)
    ap.add_argument("--height", type=float, default=MissionOptions.flight_height_m)
    ap.add_argument("--zbuffer-window", type=int, default=JudgeOptions.zbuffer_window)
    args = ap.parse_args()
    scene = load_real_scene(args.rec, options=JudgeOptions(zbuffer_window=args.zbuffer_window))
    missions, stats = draw_missions(
        scene,
        args.flights,
        args.seed,
        MissionOptions(
            plan_margin_m=args.plan_margin, lead_in_m=args.lead_in, flight_height_m=args.height
        ),
    )
    print(f"{scene.info}\nflight height {missions[0].start[2]:.2f} m; draw {stats}")
    only = {int(x) for x in args.only.split(",") if x}
    tally = Counter()
    for m in missions:
        if only and m.index not in only:
            continue
        tic = time.perf_counter()
        d = diagnose(scene, m, args.controller, args.seed + m.index)
        s = d["summary"]
        tally[s["status"]] += 1
        print(
            f"mission {m.index}: {s['status']} judge {s['judge_clearance_m']:.2f} m vision "
            f"{s['vision_clearance_m']:.2f} m outside {s['outside_model_s']:.1f} s path "
            f"{s['path_ratio']:.2f}x length {m.length_m:.1f} blocked {m.blocked_m:.1f} "
            f"({time.perf_counter() - tic:.0f} s)",
            flush=True,
        )
        if not s["success"]:
            print("\n".join(d["lines"]), flush=True)
    print(dict(tally))


if __name__ == "__main__":
    main()
