"""Do a sequence's images agree with its ground-truth scale? A test with no mapper in it.

    python benchmarks/sequence_scale_consistency.py [--data DIR] [--scene NAME] [--focal 700,707]

For every three consecutive frames (a, b, c): Shi–Tomasi corners of b are tracked into a and c
(pyramidal Lucas–Kanade with a forward–backward check, so no scale-space keypoint localisation
is involved), triangulated from (a, b) with the *true* poses, and the length of the true step
b → c is scaled by the factor s that reprojects those points best into c (robust cost, true
rotation and direction of c kept). With images, calibration and ground truth consistent, s is 1
up to noise, and the product of s over a stretch of frames is the scale drift any monocular
method that trusts the images must show there. The script prints that product over each
quarter of the sequence, for each focal length asked (the scene's own first): how strongly the
drift depends on the focal length says how well the sequence constrains its own scale.

The last line is one JSON object: per focal length, the per-step factors and the products.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DATA = REPO.parent / "shared" / "datasets"
CHUNK = "kitti_odometry_07_frames0000-0059"


def step_scales(images: list[np.ndarray], T_world_from_cam: np.ndarray, K: np.ndarray) -> list:
    """Per middle frame b: (b, points used, best step scale s)."""
    import cv2
    from scipy.optimize import minimize_scalar

    lk = {
        "winSize": (21, 21),
        "maxLevel": 4,
        "criteria": (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-3),
    }

    def track(i: int, j: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        y, st, _ = cv2.calcOpticalFlowPyrLK(images[i], images[j], x, None, **lk)
        back, st2, _ = cv2.calcOpticalFlowPyrLK(images[j], images[i], y, None, **lk)
        ok = (st[:, 0] == 1) & (st2[:, 0] == 1) & (np.linalg.norm(back - x, axis=1) < 0.2)
        return y.astype(np.float64), ok

    def project(T_cam_from_world: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = X @ T_cam_from_world[:3, :3].T + T_cam_from_world[:3, 3]
        uv = x @ K.T
        return uv[:, :2] / uv[:, 2:3], x[:, 2]

    out = []
    for b in range(1, len(images) - 1):
        a, c = b - 1, b + 1
        corners = cv2.goodFeaturesToTrack(images[b], 3000, 0.01, 7)
        if corners is None:
            continue
        xb = corners.reshape(-1, 2).astype(np.float32)
        xa, ok_a = track(b, a, xb)
        xc, ok_c = track(b, c, xb)
        ok = ok_a & ok_c
        xa, xb64, xc = xa[ok], xb[ok].astype(np.float64), xc[ok]
        Ta = np.linalg.inv(T_world_from_cam[a])
        Tb = np.linalg.inv(T_world_from_cam[b])
        Xh = cv2.triangulatePoints(K @ Ta[:3], K @ Tb[:3], xa.T, xb64.T)
        X = (Xh[:3] / Xh[3]).T
        pa, za = project(Ta, X)
        pb, zb = project(Tb, X)
        good = (za > 0) & (zb > 0) & (zb < 40.0)
        good &= (np.linalg.norm(pa - xa, axis=1) < 1.0) & (np.linalg.norm(pb - xb64, axis=1) < 1.0)
        if good.sum() < 30:
            continue
        X, xc = X[good], xc[good]
        cb = T_world_from_cam[b][:3, 3]
        cc = T_world_from_cam[c][:3, 3]
        Tc = T_world_from_cam[c].copy()

        def cost(s: float, X=X, xc=xc, cb=cb, cc=cc, Tc=Tc) -> float:
            T = Tc.copy()
            T[:3, 3] = cb + s * (cc - cb)
            p, _ = project(np.linalg.inv(T), X)
            return float(np.sum(np.minimum(np.linalg.norm(p - xc, axis=1), 2.0) ** 2))

        r = minimize_scalar(cost, bounds=(0.5, 1.5), method="bounded")
        out.append((b, int(good.sum()), float(r.x)))
    return out


def main() -> None:
    import cv2

    from quadavoid.datasets import load_scene

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--data", type=Path, default=Path(os.environ.get("QUADAVOID_DATA", DEFAULT_DATA))
    )
    ap.add_argument("--scene", default=CHUNK)
    ap.add_argument("--focal", default="", help="extra focal lengths to try, px (comma list)")
    args = ap.parse_args()
    scene = load_scene(args.data / args.scene)
    if not scene.has_poses:
        raise SystemExit(f"{args.scene} has no ground-truth poses")
    images = [cv2.imread(str(f.path), cv2.IMREAD_GRAYSCALE) for f in scene.frames]
    T = np.stack([f.T_world_from_cam for f in scene.frames])
    K0 = np.asarray(scene.camera.K, dtype=float)
    focals = [K0[0, 0]] + [float(v) for v in args.focal.split(",") if v.strip()]
    result = {"scene": args.scene, "frames": len(images), "by_focal": {}}
    for f in focals:
        K = K0.copy()
        K[1, 1] *= f / K[0, 0]
        K[0, 0] = f
        steps = step_scales(images, T, K)
        s = np.array([v for _, _, v in steps])
        quarters = [float(np.prod(q)) for q in np.array_split(s, 4)]
        result["by_focal"][f"{f:.2f}"] = {
            "steps": [{"frame": b, "points": n, "scale": round(v, 4)} for b, n, v in steps],
            "product_by_quarter": quarters,
            "product": float(np.prod(s)),
        }
        print(
            f"focal {f:8.2f} px: step-scale product per quarter "
            + "  ".join(f"{q:.3f}" for q in quarters)
            + f"   whole {np.prod(s):.3f}",
            flush=True,
        )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
