"""Real worlds from a sequence model: the two sets' triangulation and the judge's geometry,
checked against exact synthetic answers (no dataset needed)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from quadavoid.calib import Camera
from quadavoid.datasets.sequence_world import (
    JudgeOptions,
    ModelObservations,
    VoxelOccupancy,
    carve_coverage,
    triangulate_set,
)
from quadavoid.errors import OptionsError
from quadavoid.frames import pose_matrix


def _model(num_frames=8, num_points=60, seed=0):
    """Cameras 1 m apart along x looking along +z (OpenCV), points 5–15 m ahead, exact pixels;
    track k is seen by every frame except where the mask below leaves it out."""
    rng = np.random.default_rng(seed)
    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    cam = Camera(K, np.zeros(0), 640, 480)
    T = np.stack(
        [pose_matrix(np.eye(3), np.array([float(f), 0.0, 0.0])) for f in range(num_frames)]
    )
    X = np.column_stack(
        [rng.uniform(0, num_frames - 1, num_points), rng.uniform(-2, 2, num_points),
         rng.uniform(5, 15, num_points)]
    )  # fmt: skip
    track, row, px = [], [], []
    for k, f in itertools.product(range(num_points), range(num_frames)):
        if k == 0 and f % 2 == 1:
            continue  # track 0: even frames only, so the odd set cannot triangulate it
        pc = X[k] - T[f, :3, 3]
        track.append(k)
        row.append(f)
        px.append(K[:2, :2] @ (pc[:2] / pc[2]) + K[:2, 2])
    obs = ModelObservations(cam, np.arange(num_frames), tuple(map(str, range(num_frames))), T,
                            np.array(track), np.array(row), np.array(px), num_points)  # fmt: skip
    return obs, X


def test_each_set_triangulates_exactly_from_its_own_frames():
    obs, X = _model()
    opt = JudgeOptions(min_tri_angle_deg=0.5)
    even, tids_even = triangulate_set(obs, np.array([0, 2, 4, 6]), opt)
    odd, tids_odd = triangulate_set(obs, np.array([1, 3, 5, 7]), opt)
    assert 0 in tids_even and 0 not in tids_odd  # track 0 has no odd views
    np.testing.assert_allclose(even, X[tids_even], atol=1e-9)
    np.testing.assert_allclose(odd, X[tids_odd], atol=1e-9)


def test_a_bad_view_is_dropped_and_the_point_solved_again():
    obs, X = _model()
    px = obs.obs_px.copy()
    first = np.flatnonzero((obs.obs_track == 5) & (obs.obs_row == 2))[0]
    px[first] += 40.0  # an outlier 40 px off in frame 2
    import dataclasses

    bad = dataclasses.replace(obs, obs_px=px)
    pts, tids = triangulate_set(bad, np.array([0, 2, 4, 6]), JudgeOptions(min_tri_angle_deg=0.5))
    k = np.flatnonzero(tids == 5)[0]
    np.testing.assert_allclose(pts[k], X[5], atol=1e-9)  # from the three good views


def test_voxel_distance_is_the_distance_to_the_nearest_box():
    rng = np.random.default_rng(1)
    pts = rng.uniform(-2, 2, (300, 3))
    occ = VoxelOccupancy(pts, 0.25)
    queries = rng.uniform(-3, 3, (200, 3))
    # Brute force over every occupied box: |max(|q − c| − h, 0)|.
    gap = np.maximum(np.abs(queries[:, None] - occ.centres[None]) - 0.125, 0.0)
    truth = np.linalg.norm(gap, axis=-1).min(1)
    np.testing.assert_allclose(occ.distance(queries), truth, atol=1e-12)
    assert np.all(occ.distance(pts) == 0.0)  # a point lies in its own voxel


def test_a_lone_point_makes_no_obstacle():
    cluster = np.random.default_rng(2).normal(0, 0.05, (20, 3))
    lone = np.array([[5.0, 5.0, 5.0]])
    occ = VoxelOccupancy(np.vstack([cluster, lone]), 0.2, min_points=2)
    assert occ.distance(lone)[0] > 6.0 and occ.distance(np.zeros((1, 3)))[0] == 0.0


def test_coverage_is_carved_along_the_rays():
    cam = np.zeros((1, 3))
    point = np.array([[10.0, 0.0, 1.0]])
    cov = carve_coverage(cam, point, 0.5)
    assert cov.contains(np.array([[1.0, 0.1], [5.0, 0.1], [10.0, 0.1]])).all()
    assert not cov.contains(np.array([[5.0, 3.0], [-3.0, 0.0], [12.0, 0.0]])).any()
    assert cov.occupied[cov.index(point)[:2]].all() and not cov.free[cov.index(point)[:2]].any()


@pytest.mark.parametrize(
    "kwargs, field",
    [({"vision_parity": 2}, "vision_parity"), ({"voxel_m": 0.0}, "voxel_m"),
     ({"min_views": 1}, "min_views"), ({"ground_margin_m": -1.0}, "ground_margin_m")],
)  # fmt: skip
def test_judge_options_name_the_field(kwargs, field):
    with pytest.raises(OptionsError) as info:
        JudgeOptions(**kwargs)
    assert info.value.field == field


def _box_scene(lo, hi, vision_extra=None):
    """A RealScene holding one solid box (corners lo, hi) in a 60 × 40 m covered, seen-free
    field: its faces sampled every 5 cm are both the vision and the judge set (the vision set
    also holds ``vision_extra`` (M, 3), points the judge does not see)."""
    from quadavoid.datasets.sequence_world import Coverage, RealScene

    axes = [np.arange(a, b + 1e-9, 0.05) for a, b in zip(lo, hi, strict=True)]
    faces = []
    for k in range(3):
        for v in (lo[k], hi[k]):
            grid = np.meshgrid(*[axes[i] if i != k else np.array([v]) for i in range(3)])
            faces.append(np.column_stack([g.ravel() for g in grid]))
    pts = np.unique(np.concatenate(faces), axis=0)
    opt = JudgeOptions()
    free = np.ones((80, 120), bool)
    cov = Coverage(np.array([-20.0, -20.0]), 0.5, free, np.zeros_like(free))
    T = np.stack([pose_matrix(np.eye(3), np.array([x, 0.0, 1.7])) for x in (-10.0, 0.0, 10.0)])
    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    occ = VoxelOccupancy(pts, opt.voxel_m, opt.min_voxel_points)
    cam = Camera(K, np.zeros(0), 640, 480)
    vis = pts if vision_extra is None else np.concatenate([pts, vision_extra])
    return RealScene("box", "", cam, np.arange(3), T, np.array([0, 2]), np.array([1]), vis, pts,
                     occ, cov, opt)  # fmt: skip


def test_mission_ends_keep_clear_of_points_only_the_vision_set_sees():
    """A goal is a place the vehicle itself sees as free: vision points the judge does not
    hold (20 on each of ~40 poles spread over the field) keep both ends of every mission
    end_vision_clearance_m away from them; the same poles 6 m above the altitude do not."""
    from quadavoid.datasets.sequence_world import MissionOptions, draw_missions

    lo, hi = (0.0, -1.0, 0.3), (2.0, 1.0, 2.5)
    rng = np.random.default_rng(0)
    poles = np.column_stack([rng.uniform(-18, 38, 40), rng.uniform(-18, 18, 40)])
    poles = poles[np.hypot(poles[:, 0] - 1.0, poles[:, 1]) > 4.0]  # off the box
    z = np.tile(np.linspace(1.2, 2.2, 20), len(poles))
    extra = np.column_stack([np.repeat(poles, 20, axis=0), z])

    def nearest_pole(missions):
        ends = np.array([p[:2] for m in missions for p in (m.start, m.goal)])
        return np.hypot(*(ends[:, None, :] - poles[None, :, :]).transpose(2, 0, 1)).min()

    o = MissionOptions(min_length_m=8.0, max_length_m=20.0)
    missions, stats = draw_missions(_box_scene(lo, hi, extra), 12, seed=3, options=o)
    assert len(missions) == 12, stats
    assert stats["end_cells_near_vision_points"] > 0
    assert nearest_pole(missions) >= o.end_vision_clearance_m - 0.01
    # Without the rule the same draw puts ends nearer than that.
    loose = MissionOptions(min_length_m=8.0, max_length_m=20.0, end_vision_clearance_m=1e-6)
    missions, _ = draw_missions(_box_scene(lo, hi, extra), 12, seed=3, options=loose)
    assert nearest_pole(missions) < o.end_vision_clearance_m
    high = extra + np.array([0.0, 0.0, 6.0])
    _, stats = draw_missions(_box_scene(lo, hi, high), 12, seed=3, options=o)
    assert stats["end_cells_near_vision_points"] == 0


def _box_distance(p, lo, hi):
    """Exact distance (N,) from points (N, 3) to the solid box."""
    gap = np.maximum(np.maximum(np.asarray(lo) - p, p - np.asarray(hi)), 0.0)
    return np.linalg.norm(gap, axis=1)


@pytest.mark.parametrize("height", [1.3, 1.7])
def test_missions_are_blocked_by_the_box_and_clear_near_both_ends(height):
    """Every drawn mission's straight line meets the true box within the vehicle radius (plus
    the judge's voxel), and runs clear of it for lead_in_m after the start and before the goal;
    both ends lie end_clearance_m from it, at the asked altitude."""
    from quadavoid.datasets.sequence_world import MissionOptions, draw_missions

    lo, hi = (0.0, -1.0, 0.3), (2.0, 1.0, 2.5)
    scene = _box_scene(lo, hi)
    o = MissionOptions(flight_height_m=height, min_length_m=8.0, max_length_m=20.0)
    missions, stats = draw_missions(scene, 12, seed=3, options=o)
    assert len(missions) == 12, stats
    assert stats["blocked_near_an_end"] > 0  # the rule refused candidates here
    for m in missions:
        assert m.start[2] == m.goal[2] == height
        s = np.linspace(0.0, 1.0, int(m.length_m / 0.01) + 1)[:, None]
        line = m.start + s * (m.goal - m.start)
        d = _box_distance(line, lo, hi)
        assert d.min() < o.radius_m + scene.options.voxel_m * np.sqrt(3)
        along = s[:, 0] * m.length_m
        ends = (along < o.lead_in_m) | (along > m.length_m - o.lead_in_m)
        assert d[ends].min() >= o.radius_m
        assert _box_distance(np.array([m.start, m.goal]), lo, hi).min() >= o.end_clearance_m - 0.01
