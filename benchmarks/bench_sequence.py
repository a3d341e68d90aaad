"""Sequence model against pycolmap's incremental mapper on the KITTI chunk, in the same run.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_sequence.py [--data DIR] [--out DIR]
        [--first-octave -1|0] [--refine-distortion | --fixed-distortion]
        [--pycolmap-first-octave -1|0] [--pycolmap-refine-distortion]

Both run on one thread (BLAS, OpenCV and pycolmap), on the same images and the same
calibration. Our defaults are the sequence mode's: SIFT's first octave by frame size (0 on
KITTI's 1226 px frames) and the lens distortion refined when the camera has none. pycolmap runs
the protocol of the reference measurements whatever our settings: SIFT from octave 0
(``--pycolmap-first-octave``), its mapper keeping the calibration's PINHOLE camera fixed; at
octave -1 its mapper does much worse on this chunk (ATE 3.17 m), which would flatter us.
``--pycolmap-refine-distortion`` also runs it with the same distortion terms refined. Both
match sequentially with the same overlap. The last line printed is one JSON object:
``ate_rmse_m``, ``pycolmap_ate_rmse_m``, ``wall_s``, ``pycolmap_wall_s``, ``ate_ratio`` (ours /
pycolmap's), ``speed_ratio`` (our wall time / pycolmap's) and the rest of both reports. The
machine's load average is recorded: the ratios, measured in the same run, are what compare.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DATA = REPO.parent / "shared" / "datasets"
CHUNK = "kitti_odometry_07_frames0000-0059"


def main() -> None:
    import cv2

    cv2.setNumThreads(1)
    from quadavoid.datasets import load_scene
    from quadavoid.recon.features import FeatureOptions
    from quadavoid.recon.sfm import SequenceOptions, reconstruct_sequence_model

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--data", type=Path, default=Path(os.environ.get("QUADAVOID_DATA", DEFAULT_DATA))
    )
    ap.add_argument("--scene", default=CHUNK)
    ap.add_argument("--out", type=Path, default=None, help="also write the outputs here")
    ap.add_argument(
        "--first-octave",
        type=int,
        choices=(-1, 0),
        default=None,
        help="our SIFT's first octave (default: by frame size)",
    )
    lens = ap.add_mutually_exclusive_group()
    lens.add_argument(
        "--refine-distortion",
        action="store_true",
        default=None,
        help="our BA refines the distortion (default: when the camera has none)",
    )
    lens.add_argument(
        "--fixed-distortion",
        dest="refine_distortion",
        action="store_false",
        default=None,
        help="our BA keeps the calibration's distortion",
    )
    ap.add_argument(
        "--pycolmap-first-octave",
        type=int,
        choices=(-1, 0),
        default=0,
        help="pycolmap's SIFT's first octave (default 0, the reference protocol)",
    )
    ap.add_argument(
        "--pycolmap-refine-distortion",
        action="store_true",
        help="also run pycolmap's mapper refining the same distortion terms (its extra"
        " parameters), reported as pycolmap_refined_*",
    )
    args = ap.parse_args()
    scene = load_scene(args.data / args.scene)
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp) / "out"
        opt = SequenceOptions(
            features=FeatureOptions(first_octave=args.first_octave),  # None: by frame size
            refine_distortion=args.refine_distortion,
            check_pycolmap=True,
            pycolmap_first_octave=args.pycolmap_first_octave,
            out_dir=out,
            force=True,
            num_threads=1,
        )
        rep = reconstruct_sequence_model(scene, options=opt)
        doc = rep.to_dict()
    pc = doc.get("pycolmap", {})
    result = {
        "scene": args.scene,
        "first_octave": doc["settings"]["first_octave"],
        "refine_distortion": doc["settings"]["refine_distortion"],
        "refined_distortion": doc.get("refined_distortion"),
        "frames": doc["frames"],
        "registered": doc["registered"],
        "segments": len(doc["segments"]),
        "ate_rmse_m": doc.get("ate_rmse_m"),
        "ate_rmse_m_metric": doc.get("ate_rmse_m_metric"),
        "scale_drift_pct": doc.get("scale_drift_pct"),
        "rpe_trans_pct": doc.get("rpe_trans_pct"),
        "wall_s": doc["wall_s"],
        "time_s": doc["time_s"],
        "points": doc["points"],
        "pycolmap_first_octave": pc.get("first_octave"),
        "pycolmap_registered": pc.get("registered"),
        "pycolmap_ate_rmse_m": pc.get("ate_rmse_m"),
        "pycolmap_scale_drift_pct": pc.get("scale_drift_pct"),
        "pycolmap_wall_s": pc.get("wall_s"),
        "pycolmap_time_s": pc.get("time_s"),
        "pycolmap_points": pc.get("points"),
        "load_average_before": list(load_before),
        "load_average_after": list(os.getloadavg()),
    }
    if args.pycolmap_refine_distortion:
        result.update(_pycolmap_refined(scene, args.pycolmap_first_octave))
    if result["ate_rmse_m"] is not None and pc.get("ate_rmse_m"):
        result["ate_ratio"] = result["ate_rmse_m"] / pc["ate_rmse_m"]
    result["speed_ratio"] = doc["wall_s"] / pc["wall_s"] if pc.get("wall_s") else None
    print(json.dumps(result), flush=True)


def _pycolmap_refined(scene, octave: int) -> dict:
    """pycolmap's mapper with OPENCV k1, k2, p1, p2 refined from zero (f and c held), the
    protocol otherwise unchanged (the same octave, sequential matching, one thread)."""
    import numpy as np

    from quadavoid.recon.colmap_mapper import run_incremental_mapper
    from quadavoid.recon.sequence_metrics import trajectory_metrics

    run = run_incremental_mapper(
        [f.path for f in scene.frames],
        scene.camera,
        first_octave=octave,
        refine_distortion=True,
    )
    out = {
        "pycolmap_refined_registered": len(run.T_world_from_cam),
        "pycolmap_refined_wall_s": run.wall_s,
        "pycolmap_refined_distortion": None
        if run.reconstruction is None
        else [float(v) for v in np.asarray(run.reconstruction.cameras[1].params)[4:]],
    }
    frames = sorted(run.T_world_from_cam)
    if scene.poses is not None and len(frames) >= 3:
        T = np.stack([run.T_world_from_cam[f] for f in frames])
        m = trajectory_metrics(T, scene.poses[frames], 10)
        out["pycolmap_refined_ate_rmse_m"] = m["ate_rmse_m"]
        out["pycolmap_refined_scale_drift_pct"] = m["scale_drift_pct"]
        out["pycolmap_refined_rot_err_deg_median"] = m["rot_err_deg"]["median"]
    return out


if __name__ == "__main__":
    sys.exit(main())
