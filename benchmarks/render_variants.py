"""The default campaign scenes flown with rendered vision under variants of its options.

Each variant is a ``+``-joined list of ``RenderVisionOptions`` fields (``tracker.`` for the
``TrackerOptions`` inside), or ``base`` for the defaults; every variant flies the same scenes
(``--seed``, 0 by default; the default distribution) with one controller, on ``--workers``
processes::

    python benchmarks/render_variants.py --scenes 0:100 --controller fuzzy base min_baseline_m=0.6
    python benchmarks/render_variants.py --scenes 21,25 tracker.max_tracks=1600+refine_max_points=0

Per variant: successes, the failing scenes, the clearance's 5th percentile and median, the
flights' CPU. One JSON line per flight as it finishes (``--flights``), the summary as the last
stdout line. The README's rows for the keyframe's baseline were measured this way.
"""

from __future__ import annotations

import argparse
import ast
import json
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from quadavoid.datasets.campaign import scene_drawer
from quadavoid.errors import OptionsError
from quadavoid.recon.flow import TrackerOptions
from quadavoid.sim.campaign import fly_task
from quadavoid.sim.vision import RenderVisionOptions


def variant_options(name: str) -> RenderVisionOptions:
    """``a=1+tracker.b=2`` → ``RenderVisionOptions(a=1, tracker=TrackerOptions(b=2))``."""
    top: dict[str, Any] = {}
    tracker: dict[str, Any] = {}
    for item in name.split("+"):
        if item in ("", "base"):
            continue
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"variant item {item!r}: expected field=value")
        (tracker if key.startswith("tracker.") else top)[key.removeprefix("tracker.")] = (
            ast.literal_eval(value)
        )
    return RenderVisionOptions(tracker=TrackerOptions(**tracker), **top)


def _fly(job: tuple[int, int, str, str]) -> dict[str, Any]:
    seed, index, controller, name = job
    tic = time.process_time()
    row = fly_task(
        scene_drawer(seed, "default")(index), controller, "render", render=variant_options(name)
    )
    return {
        "variant": name,
        "scene": index,
        "success": bool(row["success"]),
        "collision": bool(row["collision"]),
        "min_clearance_m": round(float(row["min_clearance_m"]), 3),
        "cpu_s": round(time.process_time() - tic, 2),
    }


def _scenes(text: str) -> list[int]:
    if ":" in text:
        lo, hi = (int(v) for v in text.split(":"))
        return list(range(lo, hi))
    return [int(v) for v in text.split(",")]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("variants", nargs="*", default=["base"])
    parser.add_argument("--scenes", type=_scenes, default=list(range(30)), help="A:B or i,j,…")
    parser.add_argument("--controller", default="fuzzy")
    parser.add_argument("--seed", type=int, default=0, help="the campaign's scene seed")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--flights", action="store_true", help="print each flight's row")
    args = parser.parse_args()
    for name in args.variants:  # a bad variant fails before any flight
        try:
            variant_options(name)
        except (OptionsError, TypeError, ValueError, SyntaxError) as exc:
            raise SystemExit(f"variant {name!r}: {exc}") from None
    jobs = [(args.seed, i, args.controller, v) for v in args.variants for i in args.scenes]
    rows: list[dict[str, Any]] = []
    with ProcessPoolExecutor(args.workers) as pool:
        for row in pool.map(_fly, jobs):
            rows.append(row)
            if args.flights:
                print(json.dumps(row), flush=True)
    summary: dict[str, Any] = {
        "controller": args.controller,
        "seed": args.seed,
        "scenes": len(args.scenes),
    }
    for name in args.variants:
        mine = [r for r in rows if r["variant"] == name]
        clear = np.array([r["min_clearance_m"] for r in mine])
        summary[name] = {
            "success": sum(r["success"] for r in mine),
            "failed_scenes": [r["scene"] for r in mine if not r["success"]],
            "clearance_m_p5": float(np.percentile(clear, 5)),
            "clearance_m_median": float(np.median(clear)),
            "cpu_s": round(sum(r["cpu_s"] for r in mine), 1),
        }
        s = summary[name]
        print(
            f"{name}: {s['success']}/{len(mine)} reached, failed {s['failed_scenes']}, "
            f"clearance p5 {s['clearance_m_p5']:.2f} m, median {s['clearance_m_median']:.2f} m"
        )
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
