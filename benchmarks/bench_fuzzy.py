"""Speed and agreement of the fuzzy engines, and the clustering backends, measured in one run.

    .venv/bin/python benchmarks/bench_fuzzy.py            # ~1 min on 2 shared cores
    .venv/bin/python benchmarks/bench_fuzzy.py --agree 100000   # also compare 1e5 inputs (~4 min)

The last stdout line is one JSON object: skfuzzy_us (median per ``compute()`` call, scikit-fuzzy's
default cache=True but never-repeating inputs), ours_us (median per single call), speedup,
batch_evals_per_s (median, 10⁶-element batch, threaded; the single-thread figure is reported
beside it), max_abs_diff_deg (ours vs scikit-fuzzy over every input the reference evaluated in
this run), and the clustering measurement (open3d vs scipy on the same point cloud).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import numpy as np

from quadavoid.avoidance import CompiledEngine, SkfuzzyEngine, ZoneOptions
from quadavoid.avoidance.zone import cluster_points, remove_outliers


def _median_per_call(fn, calls: int, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(calls)
        times.append((time.perf_counter() - t0) / calls)
    return statistics.median(times)


def _scene(rng: np.random.Generator) -> np.ndarray:
    """Three boxes with SIFT-like surface keypoints, 2 % stray points: ~2 000 points."""
    parts = []
    for x0, y0, w, dep, h in ((6, -1, 2.5, 1, 3), (9, 2.5, 1, 1, 4), (12, -4, 2, 2, 2.5)):
        n = 650
        face = rng.integers(0, 4, n)
        u, v = rng.uniform(0, 1, n), rng.uniform(0, 1, n)
        x = np.where(face < 2, x0 + dep * (face == 1), x0 + dep * u)
        y = np.where(face < 2, y0 + w * u, y0 + w * (face == 3))
        parts.append(np.stack([x, y, h * v], axis=1))
    pts = np.concatenate(parts)
    stray = rng.uniform([0, -8, 0], [15, 8, 4], size=(len(pts) // 50, 3))
    return np.concatenate([pts, stray])


def bench_clustering(rng: np.random.Generator) -> dict:
    pts = _scene(rng)
    out: dict = {"points": int(pts.shape[0])}
    t0 = time.perf_counter()
    from quadavoid.deps import import_open3d

    import_open3d()
    out["open3d_import_s"] = time.perf_counter() - t0
    labels = {}
    for backend in ("scipy", "open3d"):
        opts = ZoneOptions(backend=backend)

        def run(n, opts=opts):
            for _ in range(n):
                keep = remove_outliers(pts, opts)
                cluster_points(pts[keep], opts)

        run(1)
        out[f"{backend}_ms"] = 1e3 * _median_per_call(run, 5, 5)
        keep = remove_outliers(pts, opts)
        labels[backend] = (keep, cluster_points(pts[keep], opts))
    out["same_outliers"] = bool(np.array_equal(labels["scipy"][0], labels["open3d"][0]))
    out["same_clusters"] = bool(
        out["same_outliers"] and np.array_equal(labels["scipy"][1], labels["open3d"][1])
    )
    out["clusters"] = int(labels["scipy"][1].max() + 1)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--agree",
        type=int,
        default=0,
        help="also compare this many random inputs against scikit-fuzzy",
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)

    ours = CompiledEngine()
    ref_cached = SkfuzzyEngine(cache=True)  # scikit-fuzzy's default
    ref = SkfuzzyEngine(cache=False)
    ours.evaluate(3.0, 20.0)  # compile (or load numba's cache) outside the timing

    # Never-repeating inputs, so scikit-fuzzy's cache (keyed on the inputs) never hits.
    n_ref, repeats = 100, 3
    d = rng.uniform(0.0, 15.0, n_ref * repeats)
    th = rng.uniform(-180.0, 180.0, n_ref * repeats)

    def sk_calls(engine):
        start = [0]

        def run(n):
            for i in range(start[0], start[0] + n):
                engine.evaluate(d[i], th[i])
            start[0] += n

        return run

    skfuzzy_s = _median_per_call(sk_calls(ref_cached), n_ref, repeats)
    skfuzzy_nocache_s = _median_per_call(sk_calls(ref), n_ref, repeats)
    n_ref *= repeats
    sk_values = np.array([ref.evaluate(d[i], th[i]).heading_change_deg for i in range(n_ref)])

    # scikit-fuzzy's array path on 2 000 other inputs (its vectorized route: ~1 ms/element).
    d_arr = rng.uniform(0.0, 16.5, 2000)
    th_arr = rng.uniform(-180.0, 180.0, 2000)
    t0 = time.perf_counter()
    sk_arr, _ = ref.evaluate_batch(d_arr, th_arr)
    skfuzzy_array_s = (time.perf_counter() - t0) / d_arr.size

    dd, tt = float(d[0]), float(th[0])

    def ours_calls(n):
        f = ours.heading_change
        for _ in range(n):
            f(dd, tt)

    def ours_eval_calls(n):
        f = ours.evaluate
        for _ in range(n):
            f(dd, tt)

    ours_s = _median_per_call(ours_calls, 20_000, 7)
    ours_eval_s = _median_per_call(ours_eval_calls, 20_000, 7)

    big_d = rng.uniform(0.0, 16.5, 1_000_000)
    big_th = rng.uniform(-180.0, 180.0, 1_000_000)
    ours.evaluate_batch(big_d[:30_000], big_th[:30_000])  # warm the thread pool

    def batch(parallel):
        def run(n):
            for _ in range(n):
                ours.evaluate_batch(big_d, big_th, parallel=parallel)

        return run

    batch_s = _median_per_call(batch(True), 1, 5) / big_d.size
    batch_serial_s = _median_per_call(batch(False), 1, 5) / big_d.size

    mine_single = np.array([ours.evaluate(d[i], th[i]).heading_change_deg for i in range(n_ref)])
    mine_arr, _ = ours.evaluate_batch(d_arr, th_arr)
    diffs = [np.abs(mine_single - sk_values).max(), np.abs(mine_arr - sk_arr).max()]
    compared = n_ref + d_arr.size
    if args.agree:
        for turn in ("right", "left"):
            da = rng.uniform(0.0, 16.5, args.agree)
            ta = rng.uniform(-180.0, 180.0, args.agree)
            diffs.append(
                np.abs(
                    ours.evaluate_batch(da, ta, turn)[0] - ref.evaluate_batch(da, ta, turn)[0]
                ).max()
            )
            compared += args.agree

    clustering = bench_clustering(rng)

    result = {
        "skfuzzy_us": skfuzzy_s * 1e6,
        "skfuzzy_nocache_us": skfuzzy_nocache_s * 1e6,
        "skfuzzy_array_us_per_eval": skfuzzy_array_s * 1e6,
        "ours_us": ours_s * 1e6,
        "ours_evaluate_us": ours_eval_s * 1e6,
        "speedup": skfuzzy_s / ours_s,
        "batch_evals_per_s": 1.0 / batch_s,
        "batch_evals_per_s_single_thread": 1.0 / batch_serial_s,
        "max_abs_diff_deg": float(max(diffs)),
        "agreement_inputs_compared": int(compared),
        "clustering": clustering,
    }
    print(
        f"scikit-fuzzy compute(): {result['skfuzzy_us']:.0f} µs/call (cache=True, novel inputs),"
        f" {result['skfuzzy_nocache_us']:.0f} µs (cache=False),"
        f" array path {result['skfuzzy_array_us_per_eval']:.0f} µs/element"
    )
    print(
        f"ours: {result['ours_us']:.2f} µs/call (heading_change), "
        f"{result['ours_evaluate_us']:.2f} µs (evaluate)  → speedup {result['speedup']:.0f}×"
    )
    print(
        f"ours batched: {result['batch_evals_per_s']:.3g} evals/s threaded, "
        f"{result['batch_evals_per_s_single_thread']:.3g} single thread"
    )
    print(f"max |ours − scikit-fuzzy| = {result['max_abs_diff_deg']:.2e}° over {compared} inputs")
    print(
        f"clustering {clustering['points']} points: scipy {clustering['scipy_ms']:.1f} ms, "
        f"open3d {clustering['open3d_ms']:.1f} ms (+{clustering['open3d_import_s']:.2f} s "
        f"import), same result: {clustering['same_clusters']}"
    )
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
