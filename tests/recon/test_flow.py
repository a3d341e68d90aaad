"""Tracked correspondences (recon.flow): Lucas–Kanade tracks against the renderer's geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadavoid.datasets import load_world
from quadavoid.datasets.render import Renderer, RenderOptions
from quadavoid.errors import OptionsError
from quadavoid.frames import invert_pose, world_from_cam, yaw_from_heading
from quadavoid.recon import TwoViewOptions, estimate_two_view
from quadavoid.recon.flow import (
    KLTTracker,
    TrackedFrame,
    TrackerOptions,
    correspondences_between,
)
from quadavoid.sim.vision import body_pose

GAP = 4  # frames between the two views of a pair: 0.6 m at 0.15 m per frame, as in the loop


@pytest.fixture(scope="module")
def flight_frames():
    """12 renderings of the demo along a straight, slowly turning path at 0.15 m per frame."""
    world = load_world("demo")
    renderer = Renderer(world)
    start = np.array(world.path.start, float)
    start[2] = 1.5
    goal = np.array(world.path.goal, float)
    h = math.atan2(goal[1] - start[1], goal[0] - start[0])
    rng = np.random.default_rng(0)
    frames = []
    for k in range(12):
        state = np.zeros(16)
        state[0:3] = start + 0.15 * k * np.array([math.cos(h + 0.2), math.sin(h + 0.2), 0.0])
        state[8] = yaw_from_heading(h + 0.01 * k)
        T = world_from_cam(body_pose(state))
        frames.append((T, renderer.render(T, RenderOptions(), rng)))
    return world.camera, frames


def _true_pixels(camera, T0, depth0, pixels0, T1):
    """Where the surface point seen at ``pixels0`` in view 0 (true depth) projects in view 1."""
    h, w = depth0.shape
    u = np.clip(np.rint(pixels0).astype(int), 0, [w - 1, h - 1])
    z = depth0[u[:, 1], u[:, 0]].astype(np.float64)
    rays = camera.normalized_from_pixels(pixels0)
    X0 = np.column_stack([rays, np.ones(len(rays))]) * z[:, None]
    T10 = invert_pose(T1) @ T0
    return camera.project(X0 @ T10[:3, :3].T + T10[:3, 3]), z


def test_tracks_land_where_the_true_geometry_projects(flight_frames):
    camera, frames = flight_frames
    tracker = KLTTracker()
    tracked = [tracker.step(r.image) for _, r in frames]
    assert tracked[0].detected and len(tracked[0]) >= 400
    errors = []
    for k in range(GAP, len(frames)):
        p0, p1 = correspondences_between(tracked[k - GAP], tracked[k])
        assert len(p0) >= 200
        (T0, r0), (T1, _) = frames[k - GAP], frames[k]
        expected, z = _true_pixels(camera, T0, r0.depth, p0, T1)
        ok = np.isfinite(z)
        errors.append(np.linalg.norm(p1[ok] - expected[ok], axis=1))
    e = np.concatenate(errors)
    # Measured: median 0.3 px, 95 % within 2 px (SIFT matches of the same frames: 0.33 px).
    assert np.median(e) < 0.5
    assert np.mean(e < 2.0) > 0.9


def test_tracked_pairs_give_true_depths_through_the_eight_point_chain(flight_frames):
    camera, frames = flight_frames
    tracker = KLTTracker()
    tracked = [tracker.step(r.image) for _, r in frames]
    options = TwoViewOptions(min_tri_angle_deg=0.5, check_rotation=False, refine_max_points=200)
    rel = []
    for k in range(GAP, len(frames)):
        p0, p1 = correspondences_between(tracked[k - GAP], tracked[k])
        result = estimate_two_view(p0, p1, camera, options)
        assert result.ok, result.reason
        (T0, r0), (T1, _) = frames[k - GAP], frames[k]
        baseline = np.linalg.norm(T1[:3, 3] - T0[:3, 3])
        X = result.points_in_cam1 * baseline / np.linalg.norm(result.t_cam2_from_cam1)
        _, z = _true_pixels(camera, T0, r0.depth, p0[result.point_match_index], T1)
        ok = np.isfinite(z)
        rel.append(np.abs(X[ok, 2] - z[ok]) / z[ok])
    # Measured 1.4 % (SIFT matches on every frame: 1.7 %).
    assert np.median(np.concatenate(rel)) < 0.025


def test_tracks_are_redetected_when_they_thin_out(flight_frames):
    _, frames = flight_frames
    tracker = KLTTracker(TrackerOptions(min_tracks=10_000, redetect_every=0, max_tracks=5000))
    a = tracker.step(frames[0][1].image)
    b = tracker.step(frames[1][1].image)
    assert a.detected and b.detected  # always below 10 000 tracks
    assert np.all(np.diff(b.ids) > 0)  # ascending, unique
    # New tracks never start within min_distance_px of a live one (to within the pixel the
    # exclusion mask is drawn on).
    born = b.ids > a.ids.max()
    assert born.any() and (~born).any()
    live = b.pixels[~born]
    d = np.linalg.norm(b.pixels[born][:, None] - live[None], axis=2).min(axis=1)
    assert d.min() >= TrackerOptions().min_distance_px - 1.0


def test_correspondences_are_the_common_tracks():
    a = TrackedFrame(np.array([1, 3, 4, 9]), np.array([[0, 0], [3, 3], [4, 4], [9, 9.0]]))
    b = TrackedFrame(np.array([3, 5, 9]), np.array([[30, 3], [50, 5], [90, 9.0]]))
    pa, pb = correspondences_between(a, b)
    np.testing.assert_array_equal(pa, [[3, 3], [9, 9]])
    np.testing.assert_array_equal(pb, [[30, 3], [90, 9]])


@pytest.mark.parametrize(
    "field, value",
    [("window_px", 8), ("window_px", 1), ("max_fb_error_px", 0.0), ("detector", "orb"),
     ("quality", 1.5), ("max_tracks", 3)],
)  # fmt: skip
def test_bad_tracker_options(field, value):
    with pytest.raises(OptionsError) as exc:
        TrackerOptions(**{field: value})
    assert exc.value.field == field


def _half_textured(rng):
    """A 480×640 image: strong checkered texture on the left half, faint noise on the right."""
    img = np.full((480, 640), 128, np.uint8)
    checks = ((np.indices((480, 320)) // 8).sum(axis=0) % 2) * 160 + 40
    img[:, :320] = checks.astype(np.uint8)
    img[:, 320:] = np.clip(128 + rng.normal(0, 6, (480, 320)), 0, 255).astype(np.uint8)
    return img


def test_grid_detection_keeps_tracks_where_the_image_is_faint():
    img = _half_textured(np.random.default_rng(0))
    whole = KLTTracker(TrackerOptions(max_tracks=400, grid=(1, 1))).step(img).pixels
    grid = KLTTracker(TrackerOptions(max_tracks=400, grid=(4, 3))).step(img).pixels
    # The whole image's strongest corners are all in the checkers; each cell has its own.
    assert np.mean(whole[:, 0] >= 320) < 0.05
    assert np.mean(grid[:, 0] >= 320) > 0.3
    cells = np.floor(grid[:, 0] / 160) + 4 * np.floor(grid[:, 1] / 160)
    assert np.bincount(cells.astype(int), minlength=12).max() <= 34  # ⌈400 / 12⌉ a cell


def test_grid_detection_fills_only_cells_below_their_share():
    img = _half_textured(np.random.default_rng(1))
    tracker = KLTTracker(TrackerOptions(max_tracks=120, grid=(2, 1), redetect_every=1))
    first = tracker.step(img)
    assert np.sum(first.pixels[:, 0] < 320) <= 60 and np.sum(first.pixels[:, 0] >= 320) <= 60
    again = tracker.step(img)  # the same image: the tracks survive, each cell tops up only
    assert again.detected and len(again) >= len(first)
    assert np.sum(again.pixels[:, 0] < 320) <= 60 and np.sum(again.pixels[:, 0] >= 320) <= 60


def test_grid_must_be_two_whole_numbers():
    for bad in ((0, 3), (2,), (2.0, 3), [4, 3], (True, 2)):
        with pytest.raises(OptionsError, match="grid"):
            TrackerOptions(grid=bad)
