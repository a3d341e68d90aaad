"""Two-view reconstruction: accuracy and speed against OpenCV and pycolmap, measured in one run.

    python benchmarks/bench_recon.py            # everything (~5 min on 2 busy cores)
    python benchmarks/bench_recon.py --quick    # every 4th pair, fewer timing repeats

Accuracy (consecutive pairs of the shared KITTI chunk and templeRing, errors against ground
truth): ours in both modes and both E estimators, OpenCV findEssentialMat + recoverPose and
pycolmap estimate_essential_matrix on the same matches (ratio 0.8 + mutual check), the two
references again on ANCHORS.md's ratio-only matches (to show the anchors are reproduced), and
pycolmap's own pipeline (its SIFT, matcher, estimate_calibrated_two_view_geometry) on KITTI.

Speed: descriptor matching of consecutive KITTI frames against ``cv2.BFMatcher`` doing the same
(ratio test and mutual check; ``matching_speedup_vs_cv2``), RANSAC on 1000 synthetic
correspondences (0.5 px noise; 20 % and 30 % outliers), and a
whole pair along the KITTI sequence with each frame's features computed once, at both SIFT
first octaves, each against pycolmap's pipeline with its SIFT at the same first octave: 0 (the
speed setting: full resolution, keypoints of scale >= 1.6 px; ``pair_ms``) and -1 (both
libraries' default, the image doubled first; ``pair_ms_first_octave_m1``). The accuracy of
each setting is printed beside its time.

The last stdout line is one JSON object with all figures.
"""

from __future__ import annotations

import os

# A shared 2-core machine: OpenBLAS's threads thrash on the small batched matrices of RANSAC
# (measured 5 ms vs 70 ms per RANSAC with default threading under load); one thread each for
# every library keeps the comparison fair. Must be set before numpy is imported.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import itertools  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from quadavoid.datasets import load_scene  # noqa: E402
from quadavoid.deps import import_pycolmap  # noqa: E402
from quadavoid.recon import (  # noqa: E402
    EightPointEstimator,
    FeatureOptions,
    MatchOptions,
    RansacOptions,
    TwoViewOptions,
    estimate_two_view,
    extract_features,
    match_features,
    ransac,
)
from quadavoid.recon.epipolar import essential_from_pose, fundamental_from_essential  # noqa: E402
from quadavoid.recon.metrics import (  # noqa: E402
    rotation_error_deg,
    summarize,
    translation_direction_error_deg,
)
from quadavoid.recon.pose import rotation_from_vector  # noqa: E402
from quadavoid.recon.reference import (  # noqa: E402
    PycolmapPipeline,
    opencv_relative_pose,
    pycolmap_relative_pose,
)

DATA = Path(
    os.environ.get("QUADAVOID_DATA", Path(__file__).resolve().parents[2] / "shared" / "datasets")
)
cv2.setNumThreads(1)

OURS = {
    "ours_paper": TwoViewOptions(method="paper"),
    "ours_refined": TwoViewOptions(method="refined"),  # the default: E from F
    "ours_refined_E_direct": TwoViewOptions(method="refined", estimator="essential"),
}


def _errors(R, t, R_gt, t_gt):
    if R is None:
        return None, None
    return rotation_error_deg(R, R_gt), translation_direction_error_deg(t, t_gt)


def accuracy(seq, step: int, with_pipeline: bool, first_octave: int = -1) -> dict:
    cam = seq.camera
    pairs = range(0, len(seq) - 1, step)
    feats: dict[int, object] = {}
    sift_s = {}
    fopt = FeatureOptions(first_octave=first_octave)

    def feat(i):
        if i not in feats:
            image = seq.image(i)  # decoding is not timed, for either library
            tic = time.perf_counter()
            feats[i] = extract_features(image, fopt)
            sift_s[i] = time.perf_counter() - tic
        return feats[i]

    methods = [*OURS, "opencv", "pycolmap", "opencv_anchor_protocol", "pycolmap_anchor_protocol"]
    if with_pipeline:
        methods += ["pycolmap_pipeline", "pycolmap_pipeline_E_forced"]
        pipe = PycolmapPipeline(cam, first_octave=first_octave)
        pfeats: dict[int, object] = {}
        psift_s = {}
    rows = {m: {"rot": [], "trans": [], "failed": 0, "time_s": []} for m in methods}
    rot_diff_pc = []
    pair_s, pc_pair_s = [], []
    for i in pairs:
        R_gt, t_gt = seq.relative_pose(i, i + 1)
        f1, f2 = feat(i), feat(i + 1)
        tic = time.perf_counter()
        m = match_features(f1, f2)
        t_match = time.perf_counter() - tic
        p1, p2 = f1.keypoints[m[:, 0]], f2.keypoints[m[:, 1]]
        est = {}
        for name, opt in OURS.items():
            tic = time.perf_counter()
            r = estimate_two_view(p1, p2, cam, opt)
            dt = time.perf_counter() - tic
            est[name] = (
                (r.R_cam2_from_cam1, r.t_cam2_from_cam1, dt) if r.has_pose else (None, None, dt)
            )
            if name == "ours_refined":
                # a pair along the sequence: one new frame's SIFT, matching, geometry
                pair_s.append(sift_s[i + 1] + t_match + dt)
        for tag, mopt in (("", None), ("_anchor_protocol", MatchOptions(mutual=False))):
            if mopt is not None:
                m2 = match_features(f1, f2, mopt)
                q1, q2 = f1.keypoints[m2[:, 0]], f2.keypoints[m2[:, 1]]
            else:
                q1, q2 = p1, p2
            n1, n2 = cam.normalized_from_pixels(q1), cam.normalized_from_pixels(q2)
            ref = opencv_relative_pose(n1, n2, cam.fx)
            est["opencv" + tag] = (ref.R, ref.t, ref.time_s)
            ref = pycolmap_relative_pose(cam.undistort_pixels(q1), cam.undistort_pixels(q2), cam)
            est["pycolmap" + tag] = (ref.R, ref.t, ref.time_s)
        if with_pipeline:
            for k in (i, i + 1):
                if k not in pfeats:
                    image = seq.image(k)
                    tic = time.perf_counter()
                    pfeats[k] = pipe.extract(image)
                    psift_s[k] = time.perf_counter() - tic
            ref = pipe.two_view(pfeats[i], pfeats[i + 1])
            est["pycolmap_pipeline"] = (ref.R, ref.t, ref.time_s)
            pc_pair_s.append(psift_s[i + 1] + ref.time_s)
            ref = pipe.two_view(pfeats[i], pfeats[i + 1], max_H_inlier_ratio=1.0)
            est["pycolmap_pipeline_E_forced"] = (ref.R, ref.t, ref.time_s)
        for name, (R, t, dt) in est.items():
            a, b = _errors(R, t, R_gt, t_gt)
            row = rows[name]
            row["time_s"].append(dt)
            if a is None:
                row["failed"] += 1
            else:
                row["rot"].append(a)
                row["trans"].append(b)
        if est["ours_refined"][0] is not None and est["pycolmap"][0] is not None:
            rot_diff_pc.append(rotation_error_deg(est["ours_refined"][0], est["pycolmap"][0]))
    out = {"pairs": len(pairs), "first_octave": first_octave}
    for name, row in rows.items():
        n_ok = len(row["rot"])
        # failures counted as 180° for a percentile over all pairs (a failure is never "good")
        trans_all = row["trans"] + [180.0] * row["failed"]
        out[name] = {
            "rot_deg": summarize(row["rot"]),
            "trans_dir_deg": summarize(row["trans"]),
            "trans_dir_p90_failures_as_180": float(np.percentile(trans_all, 90)),
            "ok": n_ok,
            "failed": row["failed"],
            "median_ms": 1e3 * float(np.median(row["time_s"])),
        }
    out["ours_vs_pycolmap_rot_diff_deg"] = summarize(rot_diff_pc)
    out["pair_ms"] = 1e3 * float(np.median(pair_s))
    if with_pipeline:
        out["pycolmap_pair_ms"] = 1e3 * float(np.median(pc_pair_s))
    out["sift_ms"] = 1e3 * float(np.median(list(sift_s.values())))
    out["features_per_frame"] = float(np.median([len(f) for f in feats.values()]))
    return out


def synthetic_correspondences(n: int, outlier_ratio: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    K = np.array([[707.0, 0, 601.9], [0, 707.0, 183.1], [0, 0, 1]])
    R = rotation_from_vector(np.array([0.02, -0.08, 0.01]))
    t = np.array([0.3, -0.05, 1.0])
    uv = rng.uniform([0, 0], [1226, 370], (4 * n, 2))
    X = (
        np.column_stack([(uv - K[:2, 2]) / 707.0, np.ones(4 * n)])
        * rng.uniform(4, 30, 4 * n)[:, None]
    )
    X2 = X @ R.T + t
    h2 = X2 @ K.T
    p2 = h2[:, :2] / h2[:, 2:]
    ok = (X2[:, 2] > 0.5) & np.all((p2 >= 0) & (p2 < [1226, 370]), axis=1)
    p1 = uv[ok][:n] + rng.normal(0, 0.5, (n, 2))
    p2 = p2[ok][:n] + rng.normal(0, 0.5, (n, 2))
    out = rng.random(n) < outlier_ratio
    p2[out] = rng.uniform([0, 0], [1226, 370], (int(out.sum()), 2))
    F = fundamental_from_essential(essential_from_pose(R, t), K, K)
    return K, p1, p2, out, F


def ransac_timing(outlier_ratio: float, repeats: int) -> dict:
    pycolmap = import_pycolmap()
    K, p1, p2, _, _ = synthetic_correspondences(1000, outlier_ratio)
    n1 = cv2.undistortPoints(p1.reshape(-1, 1, 2), K, None).reshape(-1, 2)
    n2 = cv2.undistortPoints(p2.reshape(-1, 1, 2), K, None).reshape(-1, 2)
    data = np.hstack([p1, p2])
    cam = pycolmap.Camera(
        model="PINHOLE", width=1226, height=370, params=[707.0, 707.0, 601.9, 183.1]
    )
    opts = RansacOptions(max_error=1.0, confidence=0.999)
    opts_paper = RansacOptions(max_error=1.0, confidence=0.999, local_optimization=False)
    pc_opts = pycolmap.RANSACOptions()
    pc_opts.max_error = 1.0
    pc_opts.confidence = 0.999
    pc_tuned = pycolmap.RANSACOptions()
    pc_tuned.max_error, pc_tuned.confidence, pc_tuned.min_num_trials = 1.0, 0.999, 100
    cases = {
        "ours_lo": lambda s: ransac(EightPointEstimator(), data, opts, np.random.default_rng(s)),
        "ours_plain": lambda s: ransac(
            EightPointEstimator(), data, opts_paper, np.random.default_rng(s)
        ),
        "cv2_findFundamentalMat_RANSAC": lambda s: cv2.findFundamentalMat(
            p1, p2, cv2.FM_RANSAC, 1.0, 0.999
        ),
        "cv2_findEssentialMat_RANSAC": lambda s: cv2.findEssentialMat(
            n1, n2, np.eye(3), cv2.RANSAC, 0.999, 1.0 / 707.0
        ),
        "cv2_findEssentialMat_MAGSAC": lambda s: cv2.findEssentialMat(
            n1, n2, np.eye(3), cv2.USAC_MAGSAC, 0.999, 1.0 / 707.0
        ),
        "pycolmap_estimate_fundamental_matrix": lambda s: pycolmap.estimate_fundamental_matrix(
            p1, p2, pc_opts
        ),
        "pycolmap_estimate_essential_matrix_default": lambda s: pycolmap.estimate_essential_matrix(
            p1, p2, cam, cam
        ),
        "pycolmap_estimate_essential_matrix_tuned": lambda s: pycolmap.estimate_essential_matrix(
            p1, p2, cam, cam, pc_tuned
        ),
    }
    out = {}
    for name, fn in cases.items():
        fn(0)  # warm-up
        times = []
        for s in range(repeats):
            tic = time.perf_counter()
            fn(s)
            times.append(time.perf_counter() - tic)
        out[name] = 1e3 * float(np.median(times))
    rep = ransac(EightPointEstimator(), data, opts, np.random.default_rng(0))
    out["ours_lo_num_trials"] = rep.num_trials
    return out


def matching_timing(seq, repeats: int, pairs: int = 10) -> dict:
    """Descriptor matching of consecutive KITTI frames (SIFT at octave -1), ratio 0.8 and the
    mutual check: ours against ``cv2.BFMatcher`` doing the same (``knnMatch`` k=2 plus the
    reverse ``match``); medians over the pairs of each one's median time, and whether the two
    give the same matches."""
    feats = [extract_features(seq.image(i)) for i in range(pairs + 1)]
    bf = cv2.BFMatcher(cv2.NORM_L2)

    def opencv(f1, f2):
        knn = bf.knnMatch(f1.descriptors, f2.descriptors, k=2)
        back = bf.match(f2.descriptors, f1.descriptors)
        rev = {m.queryIdx: m.trainIdx for m in back}
        return {(m[0].queryIdx, m[0].trainIdx) for m in knn
                if len(m) == 2 and m[0].distance < 0.8 * m[1].distance
                and rev.get(m[0].trainIdx) == m[0].queryIdx}  # fmt: skip

    def median_ms(fn):
        fn()
        times = []
        for _ in range(repeats):
            tic = time.perf_counter()
            fn()
            times.append(1e3 * (time.perf_counter() - tic))
        return float(np.median(times))

    ours, ref, differ = [], [], 0
    for f1, f2 in itertools.pairwise(feats):
        ours.append(median_ms(lambda f1=f1, f2=f2: match_features(f1, f2)))
        ref.append(median_ms(lambda f1=f1, f2=f2: opencv(f1, f2)))
        differ += len({tuple(r) for r in match_features(f1, f2)} ^ opencv(f1, f2))
    return {
        "pairs": pairs,
        "keypoints_per_frame": float(np.mean([len(f) for f in feats])),
        "ours_ms": float(np.median(ours)),
        "cv2_bfmatcher_ms": float(np.median(ref)),
        "speedup_vs_cv2": float(np.median(ref) / np.median(ours)),
        "matches_differing": differ,
    }


def _fmt(d):
    r, t = d["rot_deg"], d["trans_dir_deg"]
    if r["median"] is None:
        return "all failed"
    return (
        f"rot med {r['median']:.4f}° p90 {r['p90']:.3f}° | trans med {t['median']:.3f}° "
        f"p90 {t['p90']:.2f}° max {t['max']:.1f}° | ok {d['ok']} failed {d['failed']} "
        f"| p90 (fail=180°) {d['trans_dir_p90_failures_as_180']:.2f}° | {d['median_ms']:.1f} ms"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="every 4th pair, fewer repeats")
    args = ap.parse_args()
    step = 4 if args.quick else 1
    repeats = 5 if args.quick else 21
    result: dict = {"threads": "OPENBLAS/OMP=1, cv2.setNumThreads(1)"}

    def log(*a):
        print(*a, flush=True)

    for key, folder, pipeline, octave in (
        ("kitti", "kitti_odometry_07_frames0000-0059", True, 0),
        ("kitti_first_octave_m1", "kitti_odometry_07_frames0000-0059", True, -1),
        ("templeRing", "middlebury_templeRing", False, -1),
    ):
        path = DATA / folder
        if not path.is_dir():
            log(f"{key}: {path} not found, skipped")
            continue
        acc = accuracy(load_scene(path), step, pipeline, octave)
        result[key] = acc
        log(
            f"\n== {key}: {acc['pairs']} consecutive pairs, SIFT first octave {octave} "
            f"(ours {acc['features_per_frame']:.0f} keypoints/frame, {acc['sift_ms']:.1f} ms) =="
        )
        for name, d in acc.items():
            if isinstance(d, dict) and "rot_deg" in d:
                log(f"{name:28s} {_fmt(d)}")
        diff = acc["ours_vs_pycolmap_rot_diff_deg"]
        log(f"ours vs pycolmap rotation difference: median {diff['median']:.4f}°")
        log(f"pair along the sequence (1 SIFT + match + geometry): {acc['pair_ms']:.1f} ms")
        if "pycolmap_pair_ms" in acc:
            ms = acc["pycolmap_pair_ms"]
            log(f"pycolmap pipeline pair (its SIFT + match + two-view): {ms:.1f} ms")

    kitti_path = DATA / "kitti_odometry_07_frames0000-0059"
    if kitti_path.is_dir():
        mt = matching_timing(load_scene(kitti_path), max(3, repeats // 3))
        result["matching"] = mt
        log(
            f"\n== matching, {mt['pairs']} KITTI pairs, {mt['keypoints_per_frame']:.0f} keypoints:"
            f" ours {mt['ours_ms']:.1f} ms, cv2.BFMatcher (knn + reverse) "
            f"{mt['cv2_bfmatcher_ms']:.1f} ms, {mt['speedup_vs_cv2']:.1f}x;"
            f" matches differing: {mt['matches_differing']} =="
        )

    for ratio in (0.2, 0.3):
        r = ransac_timing(ratio, repeats)
        result[f"ransac_1000pts_{int(ratio * 100)}pct_outliers_ms"] = r
        log(f"\n== RANSAC, 1000 correspondences, 0.5 px noise, {ratio:.0%} outliers, 0.999 ==")
        for name, v in r.items():
            log(f"{name:44s} {v:8.2f}" + ("" if name.endswith("trials") else " ms"))

    r30 = result["ransac_1000pts_30pct_outliers_ms"]
    summary = {
        "ransac_ms": r30["ours_lo"],
        "cv2_ransac_ms": r30["cv2_findFundamentalMat_RANSAC"],
        "cv2_essential_ransac_ms": r30["cv2_findEssentialMat_RANSAC"],
        "pycolmap_ransac_ms": r30["pycolmap_estimate_fundamental_matrix"],
        "pycolmap_essential_ms": r30["pycolmap_estimate_essential_matrix_default"],
    }
    if "matching" in result:
        summary["matching_ms"] = result["matching"]["ours_ms"]
        summary["cv2_matching_ms"] = result["matching"]["cv2_bfmatcher_ms"]
        summary["matching_speedup_vs_cv2"] = result["matching"]["speedup_vs_cv2"]
    for key, suffix in (("kitti", ""), ("kitti_first_octave_m1", "_first_octave_m1")):
        if key in result:
            k = result[key]
            summary["pair_ms" + suffix] = k["pair_ms"]
            summary["pycolmap_pair_ms" + suffix] = k.get("pycolmap_pair_ms")
            if k.get("pycolmap_pair_ms"):
                summary["speedup_vs_pycolmap" + suffix] = k["pycolmap_pair_ms"] / k["pair_ms"]
    if "kitti" in result:
        summary["pair_first_octave"] = result["kitti"]["first_octave"]
    for key in ("kitti", "kitti_first_octave_m1", "templeRing"):
        if key in result:
            summary[key] = {
                m: {
                    "rot_median": d["rot_deg"]["median"],
                    "rot_p90": d["rot_deg"]["p90"],
                    "trans_median": d["trans_dir_deg"]["median"],
                    "trans_p90": d["trans_dir_deg"]["p90"],
                    "failed": d["failed"],
                }
                for m, d in result[key].items()
                if isinstance(d, dict) and "rot_deg" in d
            }
    result["summary"] = summary
    sys.stdout.write(json.dumps({**summary, "detail": result}) + "\n")


if __name__ == "__main__":
    main()
