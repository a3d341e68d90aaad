"""Calibration of the two-view pose uncertainty against ground truth.

    python benchmarks/calib_pose_uncertainty.py                 # all sets (~15 min, 2 busy cores)
    python benchmarks/calib_pose_uncertainty.py --quick         # gaps 1 and 3 only
    python benchmarks/calib_pose_uncertainty.py --records r.json  # also keep every pair's record

Sets: the shared KITTI chunk and templeRing (pairs (i, i+g) for gaps g = 1, 3, 5, and 8 on
templeRing, the widest baselines), the built-in demo scene rendered with its textures, and the
same scene rendered weakly textured (blurred and noisy: few, poor matches) and untextured
(flat grey faces), and the hard ring sets of ``datasets.ring`` (an untextured, a weakly and a
repetitively textured object, 16 views 22.5° apart; wide baselines, 24 views paired 30–60°
apart, textured and weak). For each pose
estimated: the true rotation error |δ| (geodesic angle) against the reported
``rot_sigma_deg`` (√trace of the calibrated covariance, the predicted RMS error angle), the
Mahalanobis distance of δ under the 3×3 covariance (χ² with 3 degrees of freedom), and the same
for the translation direction (2 degrees of freedom).

Coverage figures printed per set and for all "ok" pairs, with the reported (calibrated) sigmas
and with the raw Gauss–Newton ones: the fraction with |δ| ≤ 1σ, ≤ 3σ (σ = √trace, the
predicted RMS error angle: ~61 % and ~100 % for an isotropic 3-D Gaussian, 68 % and 99.7 % for
one dominated by one axis); the fraction with Mahalanobis² below the χ²₃ 68.3 % and 99.73 %
quantiles; the largest rotation error among "ok" pairs. The last stdout
line is one JSON object with all figures.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from quadavoid import datasets  # noqa: E402
from quadavoid.recon import reconstruct_sequence  # noqa: E402
from quadavoid.recon.twoview import TwoViewOptions  # noqa: E402

DATA = Path(
    os.environ.get("QUADAVOID_DATA", Path(__file__).resolve().parents[2] / "shared" / "datasets")
)
CHI2_3 = {1: 3.5267, 3: 14.1563}  # χ²₃ quantiles at 68.27 % and 99.73 %
CHI2_2 = {1: 2.2958, 3: 11.8290}  # χ²₂ quantiles at the same probabilities


def rotvec_from_rotation(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R).as_rotvec()


def pair_record(set_name: str, rep, T_rel: np.ndarray) -> dict:
    """Everything the calibration needs of one pair (JSON-ready)."""
    res = rep.result
    rec = {"set": set_name, "i": rep.i, "j": rep.j, "status": res.status, "reason": res.reason}
    rec.update(num_matches=res.num_matches, num_inliers=res.num_inliers)
    if not res.has_pose:
        return rec
    a = res.assessment
    cov = res.covariance
    R_gt, t_gt = T_rel[:3, :3], T_rel[:3, 3] / np.linalg.norm(T_rel[:3, 3])
    delta = rotvec_from_rotation(R_gt @ res.R_cam2_from_cam1.T)  # R_gt = Exp(δ) R_est
    rec["rot_err_deg"] = float(np.degrees(np.linalg.norm(delta)))
    t = res.t_cam2_from_cam1
    ang = float(np.arccos(np.clip(t @ t_gt, -1, 1)))
    rec["trans_dir_err_deg"] = float(np.degrees(ang))
    rec.update(
        inlier_ratio=res.inlier_ratio,
        h_inlier_ratio=res.h_inlier_ratio,
        tri_angle_deg=res.tri_angle_deg,
        confidence=None if a is None else a.confidence,
        factors=None if a is None else a.factors,
        rot_sigma_deg=None if a is None else a.rot_sigma_deg,
        trans_dir_sigma_deg=None if a is None else a.trans_dir_sigma_deg,
    )
    if cov is not None:
        rec["raw_rot_sigma_deg"] = float(np.degrees(cov.rot_sigma_rad))
        rec["raw_trans_dir_sigma_deg"] = float(np.degrees(cov.trans_dir_sigma_rad))
        rec["residual_sigma_px"] = cov.residual_sigma_px
        rec["condition"] = cov.condition
        rec["rot_mahal2_raw"] = float(delta @ np.linalg.solve(cov.rot_cov, delta))
        beta_dir = cov.tangent_basis.T @ t_gt
        nb = np.linalg.norm(beta_dir)
        beta = beta_dir / nb * ang if nb > 0 else np.zeros(2)
        rec["trans_mahal2_raw"] = float(beta @ np.linalg.solve(cov.cov[3:, 3:], beta))
    if a is not None:
        d_deg = np.degrees(delta)
        rec["rot_mahal2"] = float(d_deg @ np.linalg.solve(a.rot_cov_deg2, d_deg))
    return rec


def run_set(name: str, scene, gaps: list[int], options: TwoViewOptions) -> list[dict]:
    pairs = [(i, i + g) for g in gaps for i in range(len(scene) - g)]
    rep = reconstruct_sequence(scene.image, scene.names, scene.camera, pairs, options=options)
    out = []
    for p in rep.pairs:
        T_rel = np.linalg.inv(scene.poses[p.j]) @ scene.poses[p.i]
        rec = pair_record(name, p, T_rel)
        rec["gap"] = p.j - p.i
        out.append(rec)
    return out


def coverage(records: list[dict], raw: bool = False) -> dict:
    """Coverage of the true errors by the reported sigmas (see the module doc); ``raw``: by
    the uncalibrated Gauss–Newton ones."""
    rs = [r for r in records if r.get("rot_sigma_deg") is not None]
    if not rs:
        return {"n": 0}
    pre = "raw_" if raw else ""
    err = np.array([r["rot_err_deg"] for r in rs])
    sig = np.array([r[f"{pre}rot_sigma_deg"] for r in rs])
    m2 = np.array([r["rot_mahal2_raw" if raw else "rot_mahal2"] for r in rs])
    terr = np.array([r["trans_dir_err_deg"] for r in rs])
    tsig = np.array([r[f"{pre}trans_dir_sigma_deg"] for r in rs])
    return {
        "n": len(rs),
        "rot_within_1sigma": float(np.mean(err <= sig)),
        "rot_within_3sigma": float(np.mean(err <= 3 * sig)),
        "rot_mahal_68": float(np.mean(m2 <= CHI2_3[1])),
        "rot_mahal_9973": float(np.mean(m2 <= CHI2_3[3])),
        "trans_within_1sigma": float(np.mean(terr <= tsig)),
        "trans_within_3sigma": float(np.mean(terr <= 3 * tsig)),
        "max_rot_err_deg": float(err.max()),
        "median_rot_err_over_sigma": float(np.median(err / sig)),
    }


def rendered_scene(folder: Path, name: str):
    from quadavoid.datasets.render import RenderOptions

    # demo_flat: the same geometry with flat grey faces (no texture at all)
    world = datasets.load_world("demo", textures=name != "demo_flat")
    opts = RenderOptions(noise_sigma=6.0, blur_sigma=3.0) if name == "demo_weak" else None
    datasets.synthesize(world, folder, options=opts, seed=1)
    return datasets.load_scene(folder)


class RingScene:
    """Views of ``datasets.ring`` as a scene: ``image(k)``, ``names``, ``camera``, ``poses``."""

    def __init__(self, texture: str, views: int):
        from quadavoid.datasets.ring import render_views, ring_poses, ring_world

        world = ring_world(texture)
        self.poses = ring_poses(views)
        self._images = render_views(world, self.poses)
        self.names = [f"view{k}" for k in range(views)]
        self.camera = world.camera

    def image(self, k: int) -> np.ndarray:
        return self._images[k]

    def __len__(self) -> int:
        return len(self.names)


# ring sets: (texture, views, gaps); 24 views are 15° apart, so gaps 2–4 are 30–60°
RING_SETS = {
    "ring_flat": ("flat", 16, [1]),
    "ring_weak": ("weak", 16, [1]),
    "ring_repetitive": ("repetitive", 16, [1]),
    "ring_wide": ("textured", 24, [2, 3, 4]),
    "ring_wide_weak": ("weak", 24, [2, 3, 4]),
}
REAL_SETS = ("kitti", "temple")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--records", type=Path, default=None)
    ap.add_argument(
        "--sets", default="kitti,temple,demo,demo_weak,demo_flat," + ",".join(RING_SETS)
    )
    ap.add_argument(
        "--from-records", type=Path, default=None, help="recompute the figures of a --records file"
    )
    args = ap.parse_args(argv)
    gaps = [1, 3] if args.quick else [1, 3, 5]
    options = TwoViewOptions()
    records: list[dict] = []
    sets = args.sets.split(",")
    if args.from_records is not None:
        records = json.loads(args.from_records.read_text())
        sets = list(dict.fromkeys(r["set"] for r in records))
    with tempfile.TemporaryDirectory() as tmp:
        for name in sets if args.from_records is None else []:
            if name == "kitti":
                scene = datasets.load_scene(DATA / "kitti_odometry_07_frames0000-0059")
                g = gaps
            elif name == "temple":
                scene = datasets.load_scene(DATA / "middlebury_templeRing")
                g = gaps if args.quick else [*gaps, 8]
            elif name in RING_SETS:
                texture, views, g = RING_SETS[name]
                scene = RingScene(texture, views)
            else:
                scene = rendered_scene(Path(tmp) / name, name)
                g = gaps
            recs = run_set(name, scene, g, options)
            records.extend(recs)
            print(f"{name}: {len(recs)} pairs", file=sys.stderr, flush=True)
    figures: dict = {"sets": {}}
    for name in sets:
        rs = [r for r in records if r["set"] == name]
        ok = [r for r in rs if r["status"] == "ok"]
        figures["sets"][name] = {
            "pairs": len(rs),
            "ok": len(ok),
            "uncertain": sum(r["status"] == "uncertain" for r in rs),
            "failed": sum(r["status"] == "failed" for r in rs),
            "coverage_ok": coverage(ok),
            "coverage_ok_raw": coverage(ok, raw=True),
            "coverage_all_poses": coverage(rs),
        }
    ok = [r for r in records if r["status"] == "ok"]
    figures["all_ok"] = coverage(ok)
    figures["all_ok_raw"] = coverage(ok, raw=True)
    figures["all_poses"] = coverage(records)
    real = [r for r in ok if r["set"] in ("kitti", "temple")]
    figures["real_ok"] = coverage(real)
    figures["real_ok_max_rot_err_deg"] = max((r["rot_err_deg"] for r in real), default=None)
    figures["ok_max_rot_err_deg"] = max((r["rot_err_deg"] for r in ok), default=None)
    consecutive = [r for r in records if r["set"] == "kitti" and r["gap"] == 1]
    figures["kitti_consecutive_ok"] = [
        sum(r["status"] == "ok" for r in consecutive),
        len(consecutive),
    ]
    # The trade-off of min_confidence (max_rot_sigma_deg at its default) on the real sets.
    sweep = {}
    for m in (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8):
        chosen = [
            r
            for r in records
            if r.get("confidence") is not None
            and r["confidence"] >= m
            and r["rot_sigma_deg"] <= options.max_rot_sigma_deg
        ]
        real = [r for r in chosen if r["set"] in ("kitti", "temple")]
        sweep[str(m)] = {
            "ok_real": len(real),
            "ok_all": len(chosen),
            "max_rot_err_deg_real": max((r["rot_err_deg"] for r in real), default=None),
            "max_rot_err_deg_all": max((r["rot_err_deg"] for r in chosen), default=None),
        }
    figures["min_confidence_sweep"] = sweep
    if args.records is not None:
        args.records.write_text(json.dumps(records, indent=1))
    for name, f in figures["sets"].items():
        print(name, json.dumps(f), file=sys.stderr)
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
