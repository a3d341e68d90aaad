"""What dropping uncertain poses changes in the closed loop with rendered vision.

    python benchmarks/bench_uncertain_frames.py --scenes 4      # ~2 min per flight, 2 busy cores

The same campaign scenes (the default distribution, seed 0) are flown twice with the fuzzy
controller and render vision: once as the loop does by default (a frame whose pose is
"uncertain" gives no points: recon.confidence), once using every estimated pose. Per flight:
success, collision, minimum clearance, path ratio, frames without points, frames dropped as
uncertain, and the largest rotation error of the relative poses whose points were used (the
truth is the simulator's state at both frames). The last stdout line is one JSON object.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402

import numpy as np  # noqa: E402

from quadavoid.datasets.campaign import draw_scenes  # noqa: E402
from quadavoid.frames import world_from_cam  # noqa: E402
from quadavoid.recon.metrics import rotation_error_deg  # noqa: E402
from quadavoid.sim import vision as vision_mod  # noqa: E402
from quadavoid.sim.loop import LoopOptions, fly_world  # noqa: E402
from quadavoid.sim.vision import body_pose  # noqa: E402


class _Watched(vision_mod.RenderVision):
    """Render vision that also records, per frame, the pose's status and true rotation error."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.log: list[dict] = []
        self._truth: dict[int, np.ndarray] = {}  # id(features) -> true T_world_from_cam

    def observe(self, t, state):
        import quadavoid.recon as recon

        truth = world_from_cam(body_pose(state))
        seen: dict = {}
        estimate, between = recon.estimate_two_view, self.pairs.between

        def spy_between(obs0, obs, lap):  # which remembered frame is paired with this one
            seen["key"] = id(obs0)
            return between(obs0, obs, lap)

        def spy(pix0, pix1, cam, opt):
            seen["res"] = res = estimate(pix0, pix1, cam, opt)
            return res

        recon.estimate_two_view, self.pairs.between = spy, spy_between
        try:
            frame = super().observe(t, state)
        finally:
            recon.estimate_two_view = estimate
            del self.pairs.between
        self._truth[id(self._history[-1][0])] = truth
        live = {id(h[0]) for h in self._history}
        self._truth = {k: v for k, v in self._truth.items() if k in live}
        res = seen.get("res")
        if res is not None and res.has_pose:
            T1 = self._truth.get(seen["key"])
            err = None
            if T1 is not None:
                T_rel = np.linalg.inv(truth) @ T1  # cam2_from_cam1
                err = rotation_error_deg(res.R_cam2_from_cam1, T_rel[:3, :3])
            self.log.append(
                {
                    "status": res.status,
                    "used": frame.ok,
                    "rot_err_deg": err,
                    "confidence": None if res.assessment is None else res.assessment.confidence,
                }
            )
        return frame


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    rows = []
    for sc in draw_scenes(args.scenes, args.seed):
        world = sc.world(textures=True)
        for drop in (True, False):
            made: list[_Watched] = []

            def factory(w, seed, ps, d, ro, drop=drop, made=made):
                v = _Watched(w, seed=seed, options=replace(ro, drop_uncertain=drop))
                made.append(v)
                return v

            saved = vision_mod.VISION["render"]
            vision_mod.VISION["render"] = factory
            try:
                tic = time.perf_counter()
                flight = fly_world(world, LoopOptions(vision="render", seed=sc.seed))
            finally:
                vision_mod.VISION["render"] = saved
            s = flight.summary()
            log = made[0].log
            used = [r["rot_err_deg"] for r in log if r["used"] and r["rot_err_deg"] is not None]
            rows.append(
                {
                    "scene": sc.index,
                    "drop_uncertain": drop,
                    "success": s["success"],
                    "collision": s["collision"],
                    "min_clearance_m": s["min_clearance_m"],
                    "path_ratio": s["path_ratio"],
                    "vision_frames": s["vision_frames"],
                    "frames_without_points": s["vision_failures"],
                    "poses_uncertain": sum(r["status"] == "uncertain" for r in log),
                    "max_used_rot_err_deg": max(used) if used else None,
                    "p90_used_rot_err_deg": float(np.percentile(used, 90)) if used else None,
                    "wall_s": time.perf_counter() - tic,
                }
            )
            print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    out = {"rows": rows}
    for drop in (True, False):
        rs = [r for r in rows if r["drop_uncertain"] == drop]
        key = "drop" if drop else "use_all"
        out[key] = {
            "success": sum(r["success"] for r in rs),
            "collisions": sum(r["collision"] for r in rs),
            "flights": len(rs),
            "median_min_clearance_m": float(np.median([r["min_clearance_m"] for r in rs])),
            "median_path_ratio": float(np.median([r["path_ratio"] for r in rs])),
            "frames_without_points": sum(r["frames_without_points"] for r in rs),
            "vision_frames": sum(r["vision_frames"] for r in rs),
            "max_used_rot_err_deg": max((r["max_used_rot_err_deg"] or 0.0) for r in rs),
        }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
