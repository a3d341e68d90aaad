"""Avoidance methods compared on the same scenes: five controllers, four distributions, ablation.

For each distribution (``default``, ``dense``, ``forest``, ``walls``) a points-vision campaign
(:func:`quadavoid.sim.campaign.run_campaign_folder`, seed 0) flies every scene with
``fuzzy-plus``, ``fuzzy`` (the paper's), ``vfh`` (VFH+), ``potential`` and ``none`` (straight
line). Reported per controller: success and collision rates with Wilson 95 % intervals, the
failing scenes, and the exact McNemar test of each controller against ``fuzzy-plus`` on the
same scenes (success and collision). The ablation flies ``fuzzy-plus`` with one switch off at a
time (and all off: the paper's controller with its side hysteresis) on the first
``--ablation-scenes`` scenes of one distribution, and counts what each switch buys against the
full controller on the same scenes (McNemar on collisions). ``--render-scenes`` adds a
render-vision campaign of ``fuzzy-plus`` on the default distribution.

    nice -n 10 python benchmarks/bench_avoidance.py --default-scenes 1200 --hard-scenes 400 \\
        --ablation-scenes 200 --render-scenes 100 --workers 2 --out runs/bench_avoidance

The last stdout line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

from quadavoid.datasets.campaign import scene_drawer
from quadavoid.sim.campaign import run_campaign_folder
from quadavoid.sim.controllers import ControllerOptions
from quadavoid.sim.executors import ExecutorOptions, open_executor
from quadavoid.sim.fuzzy_plus import SWITCHES, FuzzyPlusOptions
from quadavoid.sim.loop import LoopOptions, fly_world
from quadavoid.sim.stats import mcnemar_exact, wilson_interval
from quadavoid.sim.wind import Wind

CONTROLLERS = ("fuzzy-plus", "fuzzy", "vfh", "potential", "none")
DISTRIBUTIONS = ("default", "dense", "forest", "walls")


def _table(summary: dict[str, Any]) -> dict[str, Any]:
    """Per controller: rates, intervals, failures and the paired test against fuzzy-plus."""
    out = {}
    for c, s in summary["controllers"].items():
        row = {
            "flights": s["flights"],
            "success_rate": s["success_rate"],
            "success_rate_ci95": s["success_rate_ci95"],
            "collision_rate": s["collision_rate"],
            "collision_rate_ci95": s["collision_rate_ci95"],
            "collided_scenes": s["collided_scenes"],
            "failed_scenes": s["failed_scenes"],
            "path_ratio_median": s["path_ratio_median"],
            "clearance_m_p5": s["clearance_m_p5"],
        }
        pair = summary["paired"].get(f"fuzzy-plus_vs_{c}")
        if pair is not None:
            row["vs_fuzzy_plus"] = {
                k: {"p_value": v["p_value"], "fuzzy_plus_only": v["fuzzy-plus_only"],
                    f"{c}_only": v[f"{c}_only"]}
                for k, v in pair.items()
            }  # fmt: skip
        out[c] = row
    return out


def _ablation_task(job: tuple[str, int, str, dict[str, bool]]) -> dict[str, Any]:
    distribution, index, variant, switches = job
    scene = scene_drawer(0, distribution)(index)
    options = LoopOptions(
        vision="points",
        controller="fuzzy-plus",
        seed=scene.seed,
        pixel_sigma=scene.pixel_sigma,
        dropout=scene.dropout,
        controller_options=ControllerOptions(fuzzy_plus=FuzzyPlusOptions(**switches)),
    )
    wind = Wind.gusts(sigma=scene.gust_sigma, seed=scene.seed) if scene.gust_sigma > 0 else None
    flight = fly_world(scene.world(), options, wind=wind)
    return {"variant": variant, "scene": index, "success": flight.success,
            "collision": flight.collision}  # fmt: skip


def ablation(distribution: str, scenes: int, workers: int) -> dict[str, Any]:
    """fuzzy-plus with all switches, each one off, and all off, on the same scenes."""
    variants = {"all": dict.fromkeys(SWITCHES, True)}
    for s in SWITCHES:
        variants[f"without {s}"] = {k: k != s for k in SWITCHES}
    variants["none (paper + side hysteresis)"] = dict.fromkeys(SWITCHES, False)
    jobs = [(distribution, i, v, sw) for v, sw in variants.items() for i in range(scenes)]
    with open_executor(ExecutorOptions(workers=workers)) as ex:
        rows = [r for _i, r in ex.imap_unordered(_ablation_task, iter(jobs))]
    by = {v: {r["scene"]: r for r in rows if r["variant"] == v} for v in variants}
    out = {}
    for v in variants:
        col = sum(r["collision"] for r in by[v].values())
        ok = sum(r["success"] for r in by[v].values())
        full_only = sum(by["all"][i]["collision"] and not by[v][i]["collision"] for i in by[v])
        v_only = sum(by[v][i]["collision"] and not by["all"][i]["collision"] for i in by[v])
        out[v] = {
            "scenes": scenes,
            "collisions": col,
            "collision_rate_ci95": list(wilson_interval(col, scenes)),
            "successes": ok,
            "collided_scenes": sorted(i for i, r in by[v].items() if r["collision"]),
            # Collisions this variant adds over the full controller, and the paired p-value.
            "extra_collisions_vs_all": v_only - full_only,
            "p_value_vs_all": mcnemar_exact(v_only, full_only),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--default-scenes", type=int, default=1200)
    parser.add_argument("--hard-scenes", type=int, default=400)
    parser.add_argument("--ablation-scenes", type=int, default=200)
    parser.add_argument("--ablation-distribution", default="dense")
    parser.add_argument("--render-scenes", type=int, default=0)
    parser.add_argument("--distributions", default=",".join(DISTRIBUTIONS))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=None, help="keep the campaign folders here")
    args = parser.parse_args()
    result: dict[str, Any] = {"workers": args.workers, "load_average": list(os.getloadavg())}
    with tempfile.TemporaryDirectory(prefix="bench_avoidance_") as tmp:
        root = args.out or Path(tmp)
        for dist in args.distributions.split(","):
            n = args.default_scenes if dist == "default" else args.hard_scenes
            if n <= 0:
                continue
            tic = time.perf_counter()
            r = run_campaign_folder(
                root / dist, n, seed=0, vision="points", controllers=CONTROLLERS,
                distribution=dist, executor=ExecutorOptions(workers=args.workers), force=True,
            )  # fmt: skip
            result[dist] = {"scenes": n, "wall_s": time.perf_counter() - tic,
                            "controllers": _table(r.summary)}  # fmt: skip
            print(json.dumps({dist: result[dist]}), flush=True)
        if args.render_scenes > 0:
            tic = time.perf_counter()
            r = run_campaign_folder(
                root / "default-render", args.render_scenes, seed=0, vision="render",
                controllers=("fuzzy-plus",), distribution="default",
                executor=ExecutorOptions(workers=args.workers), force=True,
            )  # fmt: skip
            result["default_render"] = {"scenes": args.render_scenes,
                                        "wall_s": time.perf_counter() - tic,
                                        "controllers": _table(r.summary)}  # fmt: skip
            print(json.dumps({"default_render": result["default_render"]}), flush=True)
    if args.ablation_scenes > 0:
        tic = time.perf_counter()
        result["ablation"] = {
            "distribution": args.ablation_distribution,
            "variants": ablation(args.ablation_distribution, args.ablation_scenes,
                                 args.workers),
            "wall_s": time.perf_counter() - tic,
        }  # fmt: skip
        print(json.dumps({"ablation": result["ablation"]}), flush=True)
    result["load_average_end"] = list(os.getloadavg())
    print(json.dumps(result))


if __name__ == "__main__":
    main()
