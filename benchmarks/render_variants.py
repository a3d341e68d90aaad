"""The default campaign scenes flown with rendered vision under variants of its options.

Each variant is a ``+``-joined list of ``RenderVisionOptions`` fields (``tracker.`` for the
``TrackerOptions`` inside), or ``base`` for the defaults; every variant flies the same scenes
(``--seed``, 0 by default; the default distribution) with one controller, on ``--workers``
processes::

    python benchmarks/render_variants.py --scenes 0:100 --controller fuzzy base min_baseline_m=0.6
    python benchmarks/render_variants.py --scenes 21,25 tracker.max_tracks=1600+refine_max_points=0

Per variant: the campaign summary's figures (success and collision rates with their
intervals, the failing scenes, clearance percentiles, …) and the flights' CPU; for each pair of
variants the exact McNemar test on the scenes' success and collision. One JSON line per
flight as it finishes (``--flights``), the summary as the last stdout line. The README's rows
for the keyframe's baseline were measured this way.
"""

from __future__ import annotations

import argparse
import ast
import json
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from quadavoid.datasets.campaign import scene_drawer
from quadavoid.errors import OptionsError
from quadavoid.recon.flow import TrackerOptions
from quadavoid.sim.campaign import fly_task, paired_summary, summarize
from quadavoid.sim.controllers import check_controller_name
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
    """One flight; its flights.csv row, with the variant in the ``controller`` column (so the
    campaign's own summary and paired tests compare variants) and the flight's CPU time."""
    seed, index, controller, name = job
    tic = time.process_time()
    scene = scene_drawer(seed, "default")(index)
    row = fly_task(scene, controller, "render", render=variant_options(name))
    row.update(controller=name, flown_by=controller, cpu_s=time.process_time() - tic)
    return row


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
    try:  # a bad controller or variant fails before any flight
        check_controller_name(args.controller, "--controller")
    except OptionsError as exc:
        raise SystemExit(str(exc)) from None
    for name in args.variants:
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
                print(json.dumps(row, default=str), flush=True)
    variants = tuple(args.variants)
    summary: dict[str, Any] = {
        "controller": args.controller,
        "seed": args.seed,
        "scenes": len(args.scenes),
        "variants": summarize(rows, variants),
        "paired": paired_summary(rows, variants),
    }
    for name, v in summary["variants"].items():
        cpu = sum(r["cpu_s"] for r in rows if r["controller"] == name)
        v["cpu_s"] = round(cpu, 1)
        print(
            f"{name}: {v['success_rate']:.1%} reached, failed {v['failed_scenes']}, "
            f"clearance p5 {v['clearance_m_p5']:.2f} m, median {v['clearance_m_p50']:.2f} m, "
            f"{cpu:.0f} CPU s"
        )
    for pair, tests in summary["paired"].items():
        t = tests["success"]
        print(
            f"{pair}, success: {t['discordant']} discordant scenes, McNemar p = {t['p_value']:.3f}"
        )
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
