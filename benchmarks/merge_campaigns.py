"""Join campaigns flown on the same scenes by different controllers into one comparison.

A campaign's scene ``i`` depends on (seed, distribution, i) only, so controllers flown in two
campaigns with the same seed, distribution and vision met the same scenes, wind and noise. This
script checks that (the parameters in each ``campaign.json``, and for every scene the drawn
values ``flights.csv`` records: obstacles, narrowest gap, gusts, pixel noise, dropout), then
writes the summary of the union (rates with Wilson intervals, exact McNemar tests on the paired
scenes) as if one campaign had flown every controller.

    python benchmarks/merge_campaigns.py runs/a runs/b --out runs/ab

The last stdout line is the merged summary as one JSON object (also written to
``OUT/summary.json``, with the joined ``flights.csv``).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

from quadavoid.sim.campaign import ROW_FIELDS, campaign_summary, parse_row
from quadavoid.sim.executors import ExecutorOptions

SAME = ("seed", "vision", "distribution", "scenes", "drop_uncertain")
DRAWN = ("obstacles", "narrowest_gap_m", "gust_sigma", "pixel_sigma", "dropout")


def _load(folder: Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    summary = json.loads((folder / "summary.json").read_text())
    with open(folder / "flights.csv", newline="") as f:
        rows = [parse_row(r) for r in csv.DictReader(f)]
    return summary, rows


def merge(folders: list[Path]) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """(summary, rows) of the campaigns in ``folders`` joined; ValueError when they did not fly
    the same scenes or share a controller."""
    loaded = [_load(f) for f in folders]
    first = loaded[0][0]
    for folder, (s, _) in zip(folders, loaded, strict=True):
        for k in SAME:
            if s.get(k) != first.get(k):
                raise ValueError(
                    f"{folder}: {k} is {s.get(k)!r}, {folders[0]} has {first.get(k)!r}"
                )
    controllers: list[str] = []
    rows: list[dict[str, Any]] = []
    drawn: dict[int, tuple[Any, ...]] = {}
    for folder, (s, r) in zip(folders, loaded, strict=True):
        for c in s["controllers"]:
            if c in controllers:
                raise ValueError(f"{folder}: controller {c} was flown in an earlier campaign too")
            controllers.append(c)
        for row in r:
            key = tuple(row[k] for k in DRAWN)
            if drawn.setdefault(int(row["scene"]), key) != key:
                raise ValueError(
                    f"{folder}: scene {row['scene']} differs from the earlier campaign's "
                    f"({dict(zip(DRAWN, key, strict=True))} against "
                    f"{dict(zip(DRAWN, drawn[int(row['scene'])], strict=True))})"
                )
        rows.extend(r)
    rows.sort(key=lambda row: (int(row["scene"]), controllers.index(row["controller"])))
    summary = campaign_summary(
        rows,
        scenes=int(first["scenes"]),
        seed=int(first["seed"]),
        vision=first["vision"],
        controllers=tuple(controllers),
        distribution=first["distribution"],
        executor=ExecutorOptions(),
    )
    summary["merged_from"] = [str(f) for f in folders]
    summary["wall_s"] = sum(float(s.get("wall_s") or 0.0) for s, _ in loaded)
    return summary, rows


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("folders", nargs="+", type=Path, help="campaign output folders")
    p.add_argument("--out", type=Path, required=True, help="folder for the merged outputs")
    args = p.parse_args(argv)
    try:
        summary, rows = merge(args.folders)
    except (OSError, ValueError, KeyError) as exc:
        sys.exit(f"merge_campaigns: {exc}")
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "flights.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(ROW_FIELDS))
        w.writeheader()
        w.writerows({k: row.get(k) for k in ROW_FIELDS} for row in rows)
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    for c, s in summary["controllers"].items():
        lo, hi = s["collision_rate_ci95"]
        print(
            f"{c:10s} success {s['success_rate']:.2%}  collisions {s['collision_rate']:.2%} "
            f"[{lo:.2%}, {hi:.2%}]"
        )
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
