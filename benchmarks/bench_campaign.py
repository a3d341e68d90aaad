"""A points campaign through a Dask LocalCluster and through local processes, in one run.

Both executors fly the same scenes (seed 0) into a temporary folder the way a user's campaign
does (flights streamed to the staging folder, then sorted, summarised and published):

* ``local_wall_s``: ``ExecutorOptions(workers=K)``, K spawned processes;
* ``dask_wall_s``: ``ExecutorOptions.from_cluster("local:K")``, a Dask LocalCluster of K worker
  processes × 1 thread (cluster start-up and shutdown included);
* ``overhead``: dask_wall_s / local_wall_s − 1 (the bar: ≤ 0.10);
* ``*_efficiency``: the flights' own wall times summed, over K × the campaign's wall time: how
  busy the workers were kept (less sensitive to other load on a shared machine than the walls);
* the success and collision rates of fuzzy, potential and the straight line (``none``) with
  their Wilson 95 % intervals, and whether the two flights.csv are identical (wall times aside).

    python benchmarks/bench_campaign.py [--scenes 1000] [--workers 2] [--order local,dask]

The last stdout line is one JSON object.
"""

from __future__ import annotations

import argparse
import csv
import json
import tempfile
from pathlib import Path

from quadavoid.sim.campaign import WALL_FIELDS, run_campaign_folder
from quadavoid.sim.executors import ExecutorOptions


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return [{k: v for k, v in r.items() if k not in WALL_FIELDS} for r in csv.DictReader(f)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--order", default="local,dask", help="which executor runs first")
    args = parser.parse_args()
    executors = {
        "local": ExecutorOptions(workers=args.workers),
        "dask": ExecutorOptions.from_cluster(f"local:{args.workers}"),
    }
    results, rows = {}, {}
    with tempfile.TemporaryDirectory(prefix="bench_campaign_") as tmp:
        for name in args.order.split(","):
            out = Path(tmp) / name
            last = [0]

            def progress(text, done, total, last=last, name=name):
                if done - last[0] >= max(total // 10, 1) or done == total:
                    last[0] = done
                    print(f"  {name}: {done}/{total} {text}", flush=True)

            r = run_campaign_folder(
                out, args.scenes, seed=0, vision="points", executor=executors[name],
                progress=progress,
            )  # fmt: skip
            results[name] = r
            rows[name] = _rows(out / "flights.csv")
            busy = sum(row["wall_s"] for row in r.rows) / (args.workers * r.wall_s)
            print(f"{executors[name].describe()}: {r.wall_s:.1f} s wall, {busy:.0%} busy")
    local, dask = results["local"], results["dask"]
    ctrl = local.summary["controllers"]
    out = {
        "scenes": args.scenes,
        "workers": args.workers,
        "flights": len(local.rows),
        "local_wall_s": local.wall_s,
        "dask_wall_s": dask.wall_s,
        "overhead": dask.wall_s / local.wall_s - 1.0,
        "local_efficiency": sum(r["wall_s"] for r in local.rows) / (args.workers * local.wall_s),
        "dask_efficiency": sum(r["wall_s"] for r in dask.rows) / (args.workers * dask.wall_s),
        "identical_csv": rows["local"] == rows["dask"],
        "order": args.order,
    }
    for name, key in (("fuzzy", "fuzzy"), ("potential", "potential"), ("straight", "none")):
        s = ctrl[key]
        out[name] = {
            k: s[k]
            for k in ("success_rate", "success_rate_ci95", "collision_rate", "collision_rate_ci95")
        }
    out["paired"] = local.summary["paired"]
    for name, s in out.items():
        if isinstance(s, dict) and "success_rate" in s:
            lo, hi = s["collision_rate_ci95"]
            print(
                f"{name:9s}: success {s['success_rate']:.1%}, collision "
                f"{s['collision_rate']:.2%} (95 % {lo:.2%}–{hi:.2%})"
            )
    print(f"overhead of dask local:{args.workers}: {out['overhead']:+.1%}")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
