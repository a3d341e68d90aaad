"""Flights through real sequence models, judged against the judge set the vehicle never saw.

The models are reconstructed once and kept in pytest's cache (``.pytest_cache``): the first
run takes minutes (KITTI's 60 frames), later runs read the COLMAP model back. The cache is keyed
on the code that builds a model, so a change to it rebuilds the model rather than testing the
old one.
"""

from __future__ import annotations

import dataclasses
import fcntl
import hashlib
import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest

from quadavoid.datasets.sequence_world import load_real_scene, mission_world
from quadavoid.sim.loop import LoopOptions, fly_world

pytestmark = [pytest.mark.data, pytest.mark.slow]

KITTI = "kitti_odometry_07_frames0000-0059"
TEMPLE = "middlebury_templeRing"
TEMPLE_FRAMES = 16  # the first 16 views of the ring (115° of it)
TEMPLE_SCALE = 40.0  # the 0.16 m temple becomes 6.4 m tall, the ring 22 m in radius


def _model_code_key(frames: int | None) -> str:
    """A digest of everything that shapes a cached model: the package's top-level modules and
    its calib/, recon/ and datasets/ code, the frame count, and the versions of OpenCV (SIFT)
    and pycolmap (the bundle adjuster)."""
    import cv2

    from quadavoid.deps import import_pycolmap

    root = Path(__file__).resolve().parents[2]
    sources = [*root.glob("*.py")]
    for package in ("calib", "recon", "datasets"):
        sources += root.joinpath(package).rglob("*.py")
    h = hashlib.sha256(f"{frames} {cv2.__version__} {import_pycolmap().__version__}".encode())
    for path in sorted(sources):
        h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:12]


def _cached_model(request, name: str, dataset_dir: Path, frames: int | None = None) -> Path:
    from quadavoid.datasets.readers import load_scene
    from quadavoid.datasets.sequence_world import flight_model_options
    from quadavoid.recon.sfm import reconstruct_sequence_model

    key = f"{name}-{_model_code_key(frames)}"
    cache = getattr(request.config, "cache", None)  # absent under -p no:cacheprovider
    if cache is not None:
        folder = Path(cache.mkdir(f"real_model_{key}"))
    else:
        folder = Path(tempfile.gettempdir()) / f"quadavoid-tests-{os.getuid()}" / key
        folder.mkdir(parents=True, exist_ok=True)
    # pytest-xdist workers share the folder: the first one reconstructs, the others wait.
    with open(folder.parent / f".{folder.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (folder / "sparse" / "cameras.bin").is_file():
            scene = load_scene(dataset_dir)
            if frames is not None:
                scene = dataclasses.replace(scene, frames=scene.frames[:frames])
            options = flight_model_options(out_dir=folder, force=True)
            reconstruct_sequence_model(scene, options=options)
    return folder


def _dataset(name: str) -> Path:
    from tests.conftest import data_root

    root = data_root()
    if root is None or not (root / name).is_dir():
        pytest.skip(f"dataset {name!r} not found (set QUADAVOID_DATA)")
    return root / name


@pytest.fixture(scope="session")
def kitti_model(request):
    return _cached_model(request, KITTI, _dataset(KITTI))


@pytest.fixture(scope="session")
def kitti_scene(kitti_model):
    return load_real_scene(kitti_model)


def _hidden_rates(scene, folder: Path, window: int) -> tuple[float, float]:
    """Share of the vision points in view of each registered camera that the z-buffer hides,
    among those the camera really observed in that frame (visible: the ground truth) and among
    the others (occluded, or only not detected)."""
    from quadavoid.datasets.sequence_world import (
        model_observations,
        triangulate_set,
    )
    from quadavoid.deps import import_pycolmap
    from quadavoid.frames import invert_pose
    from quadavoid.sim.vision import in_view

    obs = model_observations(import_pycolmap().Reconstruction(os.fspath(folder / "sparse")))
    rows = np.flatnonzero(obs.frames % 2 == scene.options.vision_parity)
    X, tids = triangulate_set(obs, rows, scene.options)
    M = scene.T_base_from_cam[0] @ invert_pose(obs.T_model_from_cam[0])
    points = X @ M[:3, :3].T + M[:3, 3]
    assert np.allclose(points, scene.vision_points)  # the same vision set, in the same order
    opts = dataclasses.replace(scene.options, zbuffer_window=window)
    world = dataclasses.replace(scene, options=opts).world(points[0], points[1] + 1.0)
    at = np.full(obs.num_tracks, -1)
    at[tids] = np.arange(len(tids))
    counts = np.zeros(4)  # hidden & observed, observed, hidden & unobserved, unobserved
    for r in range(len(obs.frames)):
        T = scene.T_base_from_cam[r]
        seen, px = in_view(points, T, scene.camera)
        hidden = world.hidden(points, seen, px, T)
        observed = np.zeros(len(points), bool)
        k = at[obs.obs_track[obs.obs_row == r]]
        observed[k[k >= 0]] = True
        vis, other = seen & observed, seen & ~observed
        counts += [(hidden & vis).sum(), vis.sum(), (hidden & other).sum(), other.sum()]
    return counts[0] / counts[1], counts[2] / counts[3]


def test_a_one_cell_zbuffer_rarely_hides_what_the_camera_observed(kitti_scene, kitti_model):
    # Ground truth of visibility: a track observed in a frame was visible from that camera.
    false_hidden, other_hidden = _hidden_rates(kitti_scene, kitti_model, 1)
    assert false_hidden < 0.05
    assert other_hidden > 2 * false_hidden  # it still tells the two apart
    wide, _ = _hidden_rates(kitti_scene, kitti_model, 3)
    assert wide > 2 * false_hidden  # the 3 × 3 window hid what the camera saw


@pytest.fixture(scope="session")
def temple_scene(request):
    folder = _cached_model(request, TEMPLE, _dataset(TEMPLE), TEMPLE_FRAMES)
    return load_real_scene(folder, scale=TEMPLE_SCALE)


def test_the_judge_never_shares_a_frame_with_vision(kitti_scene):
    s = kitti_scene
    assert set(s.vision_frames.tolist()).isdisjoint(s.judge_frames.tolist())
    assert set(s.vision_frames.tolist()) | set(s.judge_frames.tolist()) == set(s.frames.tolist())
    # KITTI's camera is 1.65 m above the road (its setup sheet); the fitted ground puts it there.
    assert s.info["up_from"] == "ground plane"
    assert 1.45 < s.info["camera_height_m_median"] < 1.95


# Start cameras before, in and after the left turn at the crossing; the goal is a later
# camera's position (where the car itself drove: free at camera height).
@pytest.mark.parametrize("start_frame, goal_frame", [(0, 20), (30, 45), (50, 59)])
def test_kitti_start_frames_fly_without_judge_collision(kitti_scene, start_frame, goal_frame):
    world = mission_world(kitti_scene, start_frame, goal_frame=goal_frame)
    s = fly_world(world, LoopOptions(vision="points", timeout_s=40.0)).summary()
    assert not s["collision"], s
    assert s["judge_clearance_m"] >= 0.3 and s["vision_clearance_m"] is not None
    assert s["min_clearance_m"] == s["judge_clearance_m"]
    assert s["outside_model_s"] >= 0.0


def test_kitti_real_campaign_meets_the_bars(kitti_scene):
    """The real campaign of the README: 30 missions whose straight line the judge blocks.
    fuzzy-plus reaches ≥ 95 % with no collision against the judge and judge clearance p5
    ≥ 0.3 m; the straight line collides in ≥ 80 % (measured on today's model: 30/30, none,
    0.46 m; 30/30)."""
    from quadavoid.sim.real_campaign import run_real_campaign

    r = run_real_campaign(kitti_scene, 30, controllers=("fuzzy-plus", "none"))
    s = r.summary
    assert s["scenes"] == 30 and s["blocked_share"] == 1.0
    plus = s["controllers"]["fuzzy-plus"]
    assert plus["success_rate"] >= 0.95 and plus["collision_rate"] == 0.0, plus
    assert plus["judge_clearance_m_p5"] >= 0.3, plus
    assert s["straight_line_collision_rate"] >= 0.8


def test_scaled_temple_is_avoided_and_judged_by_the_other_views(temple_scene):
    scene = temple_scene
    judge = scene.judge_points
    centre = np.median(judge, axis=0)
    frame = int(scene.frames[0])
    start, _ = scene.camera_pose(frame)
    # Level flight through the temple's middle height, from the first camera straight at it,
    # to as far beyond it: the straight line runs through the judge's temple.
    height = float(centre[2])
    to_centre = centre[:2] - start[:2]
    goal = (*(start[:2] + 2.0 * to_centre), height)
    heading = math.atan2(to_centre[1], to_centre[0])
    world = scene.world(np.array([*start[:2], height]), np.array(goal), heading)
    straight = fly_world(world, LoopOptions(vision="points", controller="none")).summary()
    assert straight["collision"]
    s = fly_world(world, LoopOptions(vision="points")).summary()
    assert s["status"] == "reached" and not s["collision"], s
