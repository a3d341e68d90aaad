"""fuzzy-plus's switches on real missions: all on, each one off, all off, on the same missions.

    python benchmarks/ablate_real.py REC_DIR [--flights 30] [--only 4,6,15] [--workers 2]
        [--variants all,-top,-path_check,none] [--seed 0]

REC_DIR is a ``reconstruct --mode sequence`` output folder; the missions are those
``campaign --real REC_DIR --flights N --seed S`` draws, each flown with the campaign's seed.
A variant is ``all``, ``none`` (the paper's controller with its side hysteresis), ``-SWITCH``
(all but that one) or ``+SWITCH`` (only that one). One line per mission (the status of every
variant), then per variant the successes and collisions; the last line is JSON.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from quadavoid.datasets.sequence_world import draw_missions, load_real_scene
from quadavoid.sim.controllers import ControllerOptions
from quadavoid.sim.executors import ExecutorOptions, open_executor
from quadavoid.sim.fuzzy_plus import SWITCHES, FuzzyPlusOptions
from quadavoid.sim.loop import LoopOptions, fly_world

_SCENE: dict[str, Any] = {}


def options_of(variant: str) -> FuzzyPlusOptions:
    """The variant's options, through :meth:`FuzzyPlusOptions.only` (the ablation's rows)."""
    if variant == "all":
        return FuzzyPlusOptions()
    if variant == "none":
        return FuzzyPlusOptions().only()
    name = variant[1:]
    if variant[:1] not in "+-" or name not in SWITCHES:
        raise SystemExit(f"unknown variant {variant!r}: all, none, -SWITCH or +SWITCH {SWITCHES}")
    if variant[0] == "+":
        return FuzzyPlusOptions().only(name)
    return FuzzyPlusOptions().only(*(s for s in SWITCHES if s != name))


def _task(job: tuple[str, int, int, str, int]) -> dict[str, Any]:
    rec, seed, flights, variant, index = job
    if rec not in _SCENE:
        scene = load_real_scene(rec)
        _SCENE[rec] = (scene, draw_missions(scene, flights, seed)[0])
    scene, missions = _SCENE[rec]
    m = missions[index]
    world = scene.world(m.start, m.goal, name=f"mission {m.index}")
    options = LoopOptions(
        vision="points",
        controller="fuzzy-plus",
        seed=seed + m.index,
        controller_options=ControllerOptions(fuzzy_plus=options_of(variant)),
    )
    s = fly_world(world, options).summary()
    return {
        "variant": variant,
        "mission": m.index,
        "status": s["status"],
        "success": s["success"],
        "collision": s["collision"],
        "judge_clearance_m": s["judge_clearance_m"],
        "path_ratio": s["path_ratio"],
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("rec")
    ap.add_argument("--flights", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", default="")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--variants", default="all," + ",".join(f"-{s}" for s in SWITCHES) + ",none")
    args = ap.parse_args()
    variants = [v for v in args.variants.split(",") if v]
    for v in variants:
        options_of(v)
    only = [int(x) for x in args.only.split(",") if x] or list(range(args.flights))
    jobs = [(args.rec, args.seed, args.flights, v, i) for i in only for v in variants]
    with open_executor(ExecutorOptions(workers=args.workers)) as ex:
        rows = []
        for _i, r in ex.imap_unordered(_task, iter(jobs)):
            rows.append(r)
            print(f"  flown: mission {r['mission']} {r['variant']}: {r['status']}"
                  f"{' (collided)' if r['collision'] else ''} judge {r['judge_clearance_m']:.2f} m"
                  f" path {r['path_ratio']:.2f}x", flush=True)  # fmt: skip
    by = {(r["mission"], r["variant"]): r for r in rows}
    short = {"reached": "ok", "collided": "COL", "timeout": "t/o"}
    print("mission " + " ".join(f"{v:>20}" for v in variants))
    for i in only:
        cells = []
        for v in variants:
            r = by[(i, v)]
            tag = short.get(r["status"], r["status"])
            if r["collision"] and tag != "COL":
                tag += "+COL"
            cells.append(f"{tag} {r['judge_clearance_m']:.2f} {r['path_ratio']:.1f}x")
        print(f"{i:7d} " + " ".join(f"{c:>20}" for c in cells), flush=True)
    summary = {}
    for v in variants:
        rs = [by[(i, v)] for i in only]
        summary[v] = {
            "missions": len(rs),
            "successes": sum(r["success"] for r in rs),
            "collisions": sum(r["collision"] for r in rs),
            "collided": [r["mission"] for r in rs if r["collision"]],
            "failed": [r["mission"] for r in rs if not r["success"]],
        }
        print(f"{v:>20}: {summary[v]['successes']}/{len(rs)} succeed, "
              f"{summary[v]['collisions']} collide {summary[v]['collided']}")  # fmt: skip
    print(json.dumps({"rec": args.rec, "seed": args.seed, "flights": args.flights,
                      "variants": summary}))  # fmt: skip


if __name__ == "__main__":
    main()
