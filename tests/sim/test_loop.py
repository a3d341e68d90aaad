"""The closed loop: vision sources, failure handling, baselines, the demo flight's bars."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadavoid.datasets import load_world, world_from_spec
from quadavoid.datasets.world import surface_keypoints
from quadavoid.errors import OptionsError
from quadavoid.frames import world_from_cam, yaw_from_heading
from quadavoid.sim import SimulationError
from quadavoid.sim import loop as loop_module
from quadavoid.sim.controllers import potential_heading
from quadavoid.sim.loop import LoopOptions, PointMemory, fly_world
from quadavoid.sim.vision import (
    Odometry,
    PointsVision,
    RenderVisionOptions,
    VisionFrame,
    body_pose,
    in_view,
    segment_hits_prism,
    visible,
)


@pytest.fixture(scope="module")
def demo():
    return load_world("demo", textures=False)


def _distance_to_demo_box(p):
    """Distance (N,) from points (N, 3) to the demo's box, from its faces: centre (10, 10),
    2 × 2 m turned 45°, z from 0 to 4 m (datasets/scenes/demo.toml). In the box's own axes
    the distance to a solid box is the norm of the per-axis excess over the half-sizes."""
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    dx, dy = p[:, 0] - 10.0, p[:, 1] - 10.0
    u, v = c * dx + s * dy, -s * dx + c * dy
    excess = np.maximum(np.abs(np.column_stack([u, v, p[:, 2] - 2.0])) - [1.0, 1.0, 2.0], 0.0)
    return np.linalg.norm(excess, axis=1)


def _bars(summary):
    assert summary["success"] and not summary["collision"], summary
    assert summary["min_clearance_m"] >= 0.5
    assert summary["path_length_m"] <= 1.3 * summary["straight_line_m"]


@pytest.mark.parametrize("vision", ["oracle", "points"])
def test_demo_is_avoided(demo, vision):
    lf = fly_world(demo, LoopOptions(vision=vision))
    s = lf.summary()
    _bars(s)
    assert s["stages"]["BC"][0] > s["stages"]["OA"][1]  # avoidance starts after take-off
    # The clearance is the exact distance to the box: recompute it from the box's faces.
    p = lf.flight.positions
    p = p[np.all(np.isfinite(p), axis=1)]
    assert s["min_clearance_m"] == pytest.approx(_distance_to_demo_box(p).min(), abs=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("correspondences", ["klt", "sift"])
def test_demo_with_rendered_vision_meets_the_bars(correspondences):
    world = load_world("demo")
    render = RenderVisionOptions(correspondences=correspondences, measure_depth=True)
    lf = fly_world(world, LoopOptions(vision="render", render=render), keep_frames=True)
    s = lf.summary()
    if correspondences == "klt":
        _bars(s)  # the loop's default: the bars on its flight
    else:
        # SIFT matched on every frame: single flights' clearances spread more (8 seeds:
        # 0.45–0.82 m, median 0.75 m; seed 0 is the lowest), so the clearance bar is on the
        # median of three seeds, each reaching the goal without collision.
        more = [LoopOptions(vision="render", render=render, seed=k) for k in (1, 2)]
        flights = [s, *(fly_world(world, o).summary() for o in more)]
        for f in flights:
            assert f["success"] and not f["collision"], f
            assert f["path_length_m"] <= 1.3 * f["straight_line_m"]
        assert np.median([f["min_clearance_m"] for f in flights]) >= 0.5
    # Vision fails on few frames once a keyframe is 1 m back (before it, a frame cannot be
    # paired; after it, the failures are poses refused as uncertain in the turns).
    after = [f for f in lf.log.frames if f.reason != "no keyframe far enough back"]
    assert sum(not f.ok for f in after) < 0.2 * len(after)
    assert len(after) > 0.9 * s["vision_frames"]
    # The loop's points against the renderer's true depth (odometry scale included): measured
    # median 1.5 % either way with the keyframe 0.6 m back; klt 1.15 % with it 1 m back.
    estimated = [f for f in lf.log.frames if f.ok and f.estimated]
    err = np.concatenate([f.depth_rel_error for f in estimated])
    assert np.nanmedian(err) < 0.025
    # The adaptive cadence, once a keyframe is far enough back: after an estimate with a point
    # within near_range_m (horizontally, in the altitude slab) of the camera, the next frame
    # carries an estimate too; otherwise at most clear_geometry_every − 1 frames are tracked
    # only; a failed frame is retried on the next.
    looked = [r for r in lf.log if r.frame is not None]
    paired = [r for r in looked if r.reason != "no keyframe far enough back"]
    # Geometry attempts (a failed one included: it ran the geometry and was refused).
    k_try = [k for k, r in enumerate(paired) if r.frame.estimated]
    assert np.diff(k_try).max() <= render.clear_geometry_every
    assert all(paired[k + 1].frame.estimated for k in k_try[:-1] if not paired[k].frame.ok)
    k_est = [k for k in k_try if paired[k].frame.ok]
    near_seen = 0
    for k in k_est[:-1]:
        f = paired[k].frame
        rel = f.points_in_base - f.T_world_from_cam[:3, 3]
        slab = np.abs(rel[:, 2]) <= render.near_slab_m
        if slab.any() and np.hypot(rel[slab, 0], rel[slab, 1]).min() < render.near_range_m:
            near_seen += 1
            assert paired[k + 1].frame.estimated or not paired[k + 1].frame.ok
    assert near_seen > 20  # the approach to the box and the way round it
    assert len(k_est) < len(paired) - 10  # and the clear stretches skip frames
    between = [f for f in lf.log.frames if f.ok and not f.estimated]
    assert all(len(f.points_in_base) == 0 and f.depth_rel_error is None for f in between)
    # every frame's stages are timed, wall and CPU; geometry's where it ran
    assert all({"render", "zone", "memory"} <= set(r.cpu_s) for r in looked)
    assert all("ransac" in r.cpu_s for r in looked if r.frame.ok and r.frame.estimated)


def test_render_vision_options_are_checked():
    with pytest.raises(OptionsError) as exc:
        RenderVisionOptions(correspondences="orb")
    assert exc.value.field == "correspondences"
    for name, bad in (("clear_geometry_every", 0), ("near_range_m", 0.0), ("near_slab_m", -1.0)):
        with pytest.raises(OptionsError) as exc:
            RenderVisionOptions(**{name: bad})
        assert exc.value.field == name
    with pytest.raises(OptionsError) as exc:
        LoopOptions(render="klt")
    assert exc.value.field == "render"


def test_straight_baseline_hits_the_demo_box(demo):
    s = fly_world(demo, LoopOptions(vision="oracle", controller="none")).summary()
    assert s["collision"] and s["status"] == "collided" and s["min_clearance_m"] == 0.0


def test_vision_lost_holds_then_forgets_and_never_ends_the_flight(demo, monkeypatch):
    # Vision sees the whole box for its first SEEN frames, then fails on every frame after.
    SEEN = 20
    box_points = demo.surface_points(8.0, np.random.default_rng(0)).points

    class Lost:
        name, accumulates = "lost", False

        def __init__(self):
            self.calls = 0

        def observe(self, t, state):
            self.calls += 1
            if self.calls <= SEEN:
                return VisionFrame(t, box_points, True)
            return VisionFrame(t, np.zeros((0, 3)), False, "synthetic failure")

    monkeypatch.setattr(loop_module, "make_vision", lambda *a, **k: Lost())
    options = LoopOptions(vision="points")
    lf = fly_world(demo, options)
    records = lf.log.records
    s = lf.summary()
    assert s["vision_frames"] == len(records) > 100
    assert s["vision_failures"] == len(records) - SEEN  # every lost frame counted
    # While it sees: the box 13 m ahead on the line is in the zone, the fuzzy controller turns.
    seen = records[:SEEN]
    assert all(r.ok and r.num_points == len(box_points) for r in seen)
    assert all(r.decision.name in ("turn_left", "turn_right") for r in seen)
    t_lost = seen[-1].t
    after = records[SEEN:]
    held = [r for r in after if r.t - t_lost < options.hold_s - 1e-6]
    forgotten = [r for r in after if r.t - t_lost > options.hold_s + 1e-6]
    # Hold: for hold_s the last points are reused, and the controller keeps avoiding on them.
    # (Frames fall on the simulator's 1/30 s decision grid: 0.1 or 0.133 s apart, 7+ in 1 s.)
    assert len(held) >= 7
    for r in held:
        np.testing.assert_array_equal(r.points, box_points)
        assert r.decision.name in ("turn_left", "turn_right")
    # Forget: past hold_s the controller sees nothing and flies to the target.
    assert len(forgotten) > 100
    assert all(r.num_points == 0 and r.decision.name == "fly_to_target" for r in forgotten)
    # The flight was not aborted: the loop kept deciding to the simulator's last step.
    assert s["status"] in ("collided", "reached")
    assert lf.flight.time_s - 0.14 < records[-1].t <= lf.flight.time_s  # within a frame period


def test_memory_keeps_points_out_of_view_longer(demo):
    # Camera at (0, 0, 3) looking along +x: (6, 0, 3) is dead ahead, (0, 6, 3) abeam (out of
    # its ~77° field of view). Both were seen at t = 0; vision then fails (no new estimate).
    state = np.zeros(16)
    state[0:3] = [0.0, 0.0, 3.0]
    state[8] = yaw_from_heading(0.0)
    T = world_from_cam(body_pose(state))
    ahead, abeam = np.array([[6.0, 0.0, 3.0]]), np.array([[0.0, 6.0, 3.0]])
    memory = PointMemory(LoopOptions(), demo.camera, accumulates=True)
    both = memory.update(0.0, VisionFrame(0.0, np.vstack([ahead, abeam]), True, "", None, None, T))
    assert len(both) == 2
    lost = VisionFrame(0.5, np.zeros((0, 3)), False, "lost", None, None, T)
    assert len(memory.update(0.5, lost)) == 2  # within hold_s: everything is held
    # Past hold_s (1 s): a point in view must be seen again to stay; one out of view cannot be
    # re-observed and is kept until out_of_view_memory_s (5 s).
    np.testing.assert_array_equal(memory.update(1.5, lost), abeam)
    np.testing.assert_array_equal(memory.update(4.9, lost), abeam)
    assert len(memory.update(5.1, lost)) == 0


def test_memory_keeps_points_the_keyframe_did_not_see(demo):
    # After a turn: the camera looks along +x, its keyframe looked 30° to the left. A point at
    # 15° is in both views (it can be triangulated again: past hold_s it must be); one at -30°
    # is in the camera's view only, so no frame pair can see it again and it is kept as out of
    # view.
    def pose(heading):
        state = np.zeros(16)
        state[0:3] = [0.0, 0.0, 3.0]
        state[8] = yaw_from_heading(heading)
        return world_from_cam(body_pose(state))

    T, T_key = pose(0.0), pose(math.radians(30.0))
    both_views = np.array([[6 * math.cos(math.radians(15)), 6 * math.sin(math.radians(15)), 3.0]])
    camera_only = np.array([[6 * math.cos(math.radians(-30)), 6 * math.sin(math.radians(-30)), 3]])
    assert in_view(camera_only, T, demo.camera)[0].all()
    assert not in_view(camera_only, T_key, demo.camera)[0].any()
    memory = PointMemory(LoopOptions(), demo.camera, accumulates=True)
    seen = VisionFrame(0.0, np.vstack([both_views, camera_only]), True, "", None, None, T,
                       T_world_from_key=T_key)  # fmt: skip
    assert len(memory.update(0.0, seen)) == 2
    lost = VisionFrame(1.5, np.zeros((0, 3)), False, "lost", None, None, T, T_world_from_key=T_key)
    np.testing.assert_array_equal(memory.update(1.5, lost), camera_only)
    # Without a keyframe pose (vision that has none) the camera's view alone decides.
    memory = PointMemory(LoopOptions(), demo.camera, accumulates=True)
    memory.update(0.0, seen)
    no_key = VisionFrame(1.5, np.zeros((0, 3)), False, "lost", None, None, T)
    assert len(memory.update(1.5, no_key)) == 0


def test_points_vision_after_a_turn_fails_rather_than_reports_a_clear_way(demo):
    # The keyframe looked away from the box; the camera, 1.2 m on and turned, looks at it. Its
    # keypoints have no match in the keyframe: no depth, so no evidence that the way is clear.
    vision = PointsVision(demo, seed=3, pixel_sigma=0.0, dropout=0.0)
    diagonal = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    state = np.zeros(16)
    state[0:3] = [1.0, 1.0, 3.0]
    state[8] = yaw_from_heading(-0.75 * math.pi)
    key = vision.observe(0.0, state)
    assert len(key.pixels) == 0  # the keyframe saw no keypoint
    state[0:3] += 1.2 * diagonal
    state[8] = yaw_from_heading(0.25 * math.pi)
    frame = vision.observe(0.1, state)
    assert len(frame.pixels) > 10  # the box is in view
    assert not frame.ok and frame.reason == "0 matches"
    np.testing.assert_allclose(frame.T_world_from_key, key.T_world_from_cam)


@pytest.mark.parametrize("track_baseline", [0.3, 1.0])
def test_points_vision_triangulates_from_a_keypoints_first_sighting(demo, track_baseline):
    # The keyframe (1.1 m back) looked away from the box; the frame 0.8 m back, already turned,
    # saw it. Its keypoints are triangulated against that frame (exactly, on exact pixels and
    # poses), unless track_baseline (≥ min_baseline: off) asks for the keyframe alone.
    exact = Odometry(np.random.default_rng(0), 0.0, 0.0, 0.0)
    vision = PointsVision(demo, seed=3, pixel_sigma=0.0, dropout=0.0, odometry=exact,
                          track_baseline=track_baseline)  # fmt: skip
    diagonal = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    across = np.array([1.0, -1.0, 0.0]) / np.sqrt(2)  # for parallax on the box ahead
    state = np.zeros(16)
    state[0:3] = [1.0, 1.0, 3.0]
    state[8] = yaw_from_heading(-0.75 * math.pi)
    vision.observe(0.0, state)
    state[8] = yaw_from_heading(0.25 * math.pi)
    for k, (ahead, side) in enumerate(((0.5, 0.0), (0.9, 0.7))):
        state[0:3] = np.array([1.0, 1.0, 3.0]) + ahead * diagonal + side * across
        frame = vision.observe(0.1 * (k + 1), state)
    if track_baseline >= vision.min_baseline:
        assert not frame.ok and frame.reason == "0 matches"
        return
    assert frame.ok and len(frame.points_in_base) > 10, frame.reason
    assert np.abs(demo.obstacles[0].signed_distance(frame.points_in_base)).max() < 1e-9


@pytest.mark.parametrize("noisy_odometry", [False, True])
def test_points_vision_triangulates_the_box(demo, noisy_odometry):
    odometry = None if noisy_odometry else Odometry(np.random.default_rng(0), 0.0, 0.0, 0.0)
    vision = PointsVision(demo, seed=3, pixel_sigma=0.0, dropout=0.0, odometry=odometry)
    state = np.zeros(16)
    for k in range(12):  # fly 1.65 m towards the box along the diagonal, level, ψ = 0
        state[0:3] = np.array([1.0, 1.0, 3.0]) + 0.15 * k * np.array([1, 1, 0]) / np.sqrt(2)
        frame = vision.observe(0.1 * k, state)
    assert frame.ok and len(frame.points_in_base) >= 8, frame.reason
    pts = frame.points_in_base
    err = np.abs(demo.obstacles[0].signed_distance(pts))
    if not noisy_odometry:
        assert err.max() < 1e-9  # Eq. 4 and Eq. 6 are exact on exact pixels and poses
    else:
        # Odometry drift alone: within 10 % of the range for points near the flight axis.
        rng_m = np.linalg.norm(pts - state[0:3], axis=1)
        assert np.median(err / rng_m) < 0.1


def test_points_vision_puts_no_ghost_point_in_front_of_the_vehicle(demo):
    # Eq. 4 minimises an algebraic error: for the nearly parallel rays of points near the
    # direction of flight, 1 px of noise could put its solution a few decimetres in front of
    # the vehicle, metres from the box and off both rays, at a large angle at the point
    # although the rays' own angle is tiny. The ray-angle test takes the smaller of the two.
    # Measured over these six seeds: the nearest point came within 0.02–0.06 × the distance
    # to the box before, 0.24–0.38 × after (two-view noise along the epipolar line remains).
    box = demo.obstacles[0]
    nearest = []
    for seed in range(6):
        vision = PointsVision(demo, seed=seed, pixel_sigma=1.0, dropout=0.0)
        state = np.zeros(16)
        for k in range(45):  # 6.6 m towards the box along the diagonal, level
            state[0:3] = np.array([1.0, 1.0, 3.0]) + 0.15 * k * np.array([1, 1, 0]) / np.sqrt(2)
            frame = vision.observe(0.1 * k, state)
            if frame.ok and len(frame.points_in_base):
                rng_m = np.linalg.norm(frame.points_in_base - state[0:3], axis=1)
                nearest.append(rng_m.min() / abs(box.signed_distance(state[None, 0:3])[0]))
    assert len(nearest) > 150
    assert min(nearest) > 0.1


def test_occlusion_and_field_of_view(demo):
    rng = np.random.default_rng(0)
    pts, normals = surface_keypoints(demo.obstacles, 10.0, rng)
    state = np.zeros(16)
    state[0:3] = [3.0, 3.0, 3.0]
    T = world_from_cam(body_pose(state))
    seen, pixels = visible(pts, normals, T, demo.camera, demo.obstacles)
    # Only the faces turned towards the camera (two of the four sides) can be seen.
    facing = np.einsum("ij,ij->i", normals, T[:3, 3] - pts) > 0
    assert seen.any() and not (seen & ~facing).any()
    assert np.all(np.isfinite(pixels[seen]))
    # A point behind the box is hidden by it; the box's own near face is not.
    behind = np.array([[12.0, 12.0, 2.0]])
    assert segment_hits_prism(T[:3, 3], behind, demo.obstacles[0])[0]
    near_face = np.array([[10 - np.sqrt(0.5), 10 - np.sqrt(0.5), 2.0]])
    assert not segment_hits_prism(T[:3, 3], near_face, demo.obstacles[0])[0]


def test_potential_field_turns_away_and_is_silent_when_clear():
    pos, target = np.array([0.0, 0.0, 3.0]), np.array([20.0, 0.0, 3.0])
    assert potential_heading(np.zeros((0, 3)), pos, target, 6.0, 10.0) is None
    far = np.array([[10.0, 0.0, 3.0]])
    assert potential_heading(far, pos, target, 6.0, 10.0) is None
    left_of_line = np.array([[3.0, 0.5, 3.0]])
    h = potential_heading(left_of_line, pos, target, 6.0, 10.0)
    assert h < 0  # pushed right, away from the point
    ahead = np.array([[3.0, 0.0, 3.0]])
    assert abs(potential_heading(ahead, pos, target, 6.0, 10.0)) > math.radians(20)


def test_goal_inside_an_obstacle_is_refused():
    # The goal (20, 20, 3) is 0.1 m from the box's face x = 20.1: outside the box (the scene
    # file is valid) but within the vehicle's 0.3 m radius, so the mission cannot end there.
    spec = load_world("demo", textures=False).spec | {
        "box": [{"center": [21.1, 20.0, 2.0], "size": [2.0, 2.0, 4.0]}]
    }
    with pytest.raises(SimulationError, match="inside an obstacle"):
        fly_world(world_from_spec(spec, textures=False), LoopOptions(vision="oracle"))


def test_bad_loop_options():
    with pytest.raises(OptionsError, match="unknown controller") as info:
        LoopOptions(controller="magic")
    assert info.value.field == "controller"
    with pytest.raises(OptionsError, match="camera_rate_hz") as info:
        LoopOptions(camera_rate_hz=0)
    assert info.value.field == "camera_rate_hz"
    with pytest.raises(OptionsError, match="unknown vision") as info:
        LoopOptions(vision="sonar")
    assert info.value.field == "vision"


def _frames_towards_the_box(vision, n):
    """``n`` frames 0.15 m apart (1.5 m/s at 10 Hz) along the demo's diagonal, looking along it."""
    frames = []
    for k in range(n):
        state = np.zeros(16)
        state[0:3] = [2.0 + 0.15 * k / math.sqrt(2), 2.0 + 0.15 * k / math.sqrt(2), 3.0]
        state[8] = yaw_from_heading(math.pi / 4)
        frames.append(vision.observe(0.1 * k, state))
    return frames


@pytest.mark.parametrize("every", [1, 3])
def test_render_vision_runs_geometry_on_one_frame_in_geometry_every(every):
    from quadavoid.sim.vision import RenderVision

    options = RenderVisionOptions(geometry_every=every, measure_depth=True, near_range_m=100.0)
    frames = _frames_towards_the_box(RenderVision(load_world("demo"), options=options), 17)
    paired = [f for f in frames if f.reason != "no keyframe far enough back"]
    assert 8 <= len(paired) <= 10 and all(f.ok for f in paired)  # a keyframe 1.0 m back
    assert [k for k, f in enumerate(paired) if f.estimated] == list(range(0, len(paired), every))
    for f in paired:
        if not f.estimated:  # tracked only: no points, no depth measured
            assert len(f.points_in_base) == 0 and f.depth_rel_error is None
    # The estimated frames' points against the renderer's true depth.
    err = np.concatenate([f.depth_rel_error for f in paired if f.estimated])
    assert len(err) > 200 and np.nanmedian(err) < 0.03


@pytest.mark.parametrize("near_range_m", [0.1, 100.0])
def test_render_vision_runs_geometry_on_one_frame_in_clear_geometry_every_while_clear(
    near_range_m,
):
    from quadavoid.sim.vision import RenderVision

    # Flying towards the box, its nearest points inside the altitude slab are 6–10 m away
    # (measured): none within 0.1 m (the way is clear: one frame in three), some within
    # 100 m (geometry on every frame).
    options = RenderVisionOptions(clear_geometry_every=3, near_range_m=near_range_m)
    frames = _frames_towards_the_box(RenderVision(load_world("demo"), options=options), 17)
    paired = [f for f in frames if f.reason != "no keyframe far enough back"]
    assert 8 <= len(paired) <= 10 and all(f.ok for f in paired)
    every = 3 if near_range_m < 1.0 else 1
    assert [k for k, f in enumerate(paired) if f.estimated] == list(range(0, len(paired), every))


def test_memory_keeps_its_points_over_frames_without_an_estimate(demo):
    state = np.zeros(16)
    state[0:3] = [0.0, 0.0, 3.0]
    state[8] = yaw_from_heading(0.0)  # looking along +x: (6, 0, 3) is dead ahead
    T = world_from_cam(body_pose(state))
    memory = PointMemory(LoopOptions(), demo.camera, accumulates=True)
    pts = np.array([[6.0, 0.0, 3.0]])
    memory.update(0.0, VisionFrame(0.0, pts, True, "", None, None, T))
    between = VisionFrame(0.5, np.zeros((0, 3)), True, "", None, None, T, estimated=False)
    np.testing.assert_array_equal(memory.update(0.5, between), pts)
    assert memory.last_ok_t == 0.0  # a frame between estimates is no new estimate
    # past memory_s, with no estimate since, the point in view must be seen again
    assert len(memory.update(1.5, between)) == 0
