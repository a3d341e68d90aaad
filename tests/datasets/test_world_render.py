"""Synthetic worlds: scene files, true geometry, and a renderer whose depth is exact."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from quadavoid.calib import Camera
from quadavoid.datasets import (
    DatasetError,
    Renderer,
    RenderOptions,
    builtin_scenes,
    load_world,
    path_poses,
    points_from_depth,
    world_from_spec,
)
from quadavoid.frames import pose_matrix


@pytest.fixture(scope="module")
def demo():
    return load_world("demo")


def test_builtin_scenes_include_demo_and_empty():
    assert {"demo", "empty"} <= set(builtin_scenes())


def test_demo_is_the_papers_fig10_layout(demo):
    np.testing.assert_array_equal(demo.path.start, [0, 0, 3])
    np.testing.assert_array_equal(demo.path.goal, [20, 20, 3])
    (box,) = demo.obstacles
    # The box stands on the straight line A → D, so flying straight would hit it.
    line = demo.path.start + np.linspace(0, 1, 201)[:, None] * (demo.path.goal - demo.path.start)
    assert demo.clearance(line).min() == 0.0
    assert box.z_min == 0.0 and box.z_max == 4.0


def test_obstacle_signed_distance_known_points(demo):
    (box,) = demo.obstacles  # 2 × 2 × 4 m at (10, 10), turned 45°: corners √2 from the centre
    d = box.signed_distance(np.array([[10, 10, 2.0], [10, 10, 5.0], [13, 10, 2.0], [10, 10, 0.5]]))
    np.testing.assert_allclose(d, [-1.0, 1.0, 3 - np.sqrt(2), -0.5], atol=1e-12)


@pytest.mark.parametrize("frame", [0, 8, 14])
def test_depth_gives_points_on_the_true_box_faces(demo, frame):
    T = path_poses(demo)[frame]
    out = Renderer(demo).render(T)
    interior = cv2.erode((out.obstacle == 0).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    assert interior.sum() > 1000
    pts = points_from_depth(out.depth, demo.camera, T, interior)
    assert np.abs(demo.obstacles[0].signed_distance(pts)).max() < 1e-5  # metres


@pytest.mark.parametrize("frame", [0, 8])
def test_image_only_rendering_reads_the_true_depth_at_pixels(demo, frame):
    T = path_poses(demo)[frame]
    renderer = Renderer(demo)
    full = renderer.render(T, rng=np.random.default_rng(1))
    lean = renderer.render(
        T, RenderOptions(depth=False, obstacle=False), rng=np.random.default_rng(1)
    )
    assert lean.depth is None and lean.obstacle is None
    np.testing.assert_array_equal(lean.image, full.image)
    interior = cv2.erode((full.obstacle == 0).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    v, u = np.nonzero(interior)
    depth = np.full(interior.shape, np.inf, np.float32)
    depth[v, u] = lean.depth_at(u, v)
    # The rays of those pixels at the depth read land on the box's true faces.
    pts = points_from_depth(depth, demo.camera, T, interior)
    assert np.abs(demo.obstacles[0].signed_distance(pts)).max() < 1e-5  # metres
    np.testing.assert_array_equal(depth[v, u], full.depth[v, u])


def test_projected_box_corner_lands_where_opencv_projects_it(demo):
    T = path_poses(demo)[8]
    out = Renderer(demo).render(T, RenderOptions(noise_sigma=0))
    # A point in the middle of the box's face nearest the camera (face normal points at A).
    face_point = np.array([10 - np.sqrt(0.5), 10 - np.sqrt(0.5), 2.0]) - 0.01 * np.array([1, 1, 0])
    T_cw = np.linalg.inv(T)
    pc = T_cw[:3, :3] @ face_point + T_cw[:3, 3]
    uv, _ = cv2.projectPoints(
        pc.reshape(1, 1, 3), np.zeros(3), np.zeros(3), demo.camera.K, demo.camera.dist
    )
    u, v = np.rint(uv.ravel()).astype(int)
    assert out.obstacle[v, u] == 0
    assert out.depth[v, u] == pytest.approx(pc[2], abs=0.02)


def test_walls_fill_the_view_and_give_sift_features(demo):
    out = Renderer(demo).render(path_poses(demo)[0])
    assert np.isfinite(out.depth).all()  # inside a closed corridor every ray hits something
    assert len(cv2.SIFT_create().detect(out.image, None)) > 800


def test_render_without_distortion_matches_pinhole_depth():
    spec = {
        "camera": {"width": 320, "height": 240, "fx": 200.0, "fy": 200.0, "cx": 159.5, "cy": 119.5},
        "path": {"start": [0, 0, 1], "goal": [1, 0, 1]},
        "box": [{"center": [0.0, 0.0, 0.0], "size": [4.0, 4.0, 1.0]}],
    }
    world = world_from_spec(spec)
    # Camera 3 m above the box's top (z = 0.5) looking straight down.
    R = np.diag([1.0, -1.0, -1.0])
    out = Renderer(world).render(pose_matrix(R, [0, 0, 3.5]), RenderOptions(noise_sigma=0))
    np.testing.assert_allclose(out.depth[100:140, 140:180], 3.0, atol=1e-5)
    lean = Renderer(world).render(pose_matrix(R, [0, 0, 3.5]), RenderOptions(depth=False))
    v, u = np.mgrid[100:140, 140:180]
    np.testing.assert_allclose(lean.depth_at(u.ravel(), v.ravel()), 3.0, atol=1e-5)
    assert isinstance(world.camera, Camera) and not world.camera.has_distortion


def test_render_is_deterministic_for_a_seed(demo):
    r = Renderer(demo)
    T = path_poses(demo)[3]
    a = r.render(T, rng=np.random.default_rng(5)).image
    b = r.render(T, rng=np.random.default_rng(5)).image
    np.testing.assert_array_equal(a, b)


def test_banded_texture_warp_equals_one_warp_of_each_face(demo, monkeypatch):
    # The reference: each face's texture warped over its whole box in one call (one band).
    from quadavoid.datasets import render as render_module

    r = Renderer(demo)
    poses = path_poses(demo)
    options = RenderOptions(noise_sigma=0.0)
    banded = [r.render(T, options) for T in poses[::8]]
    monkeypatch.setattr(render_module, "_BAND_ROWS", 10**6)
    for T, got in zip(poses[::8], banded, strict=True):
        whole = r.render(T, options)
        np.testing.assert_array_equal(got.image, whole.image)
        np.testing.assert_array_equal(got.depth, whole.depth)
        np.testing.assert_array_equal(got.obstacle, whole.obstacle)
        assert (got.image > 0).mean() > 0.9  # the corridor fills the view


def test_scene_file_errors(tmp_path):
    with pytest.raises(DatasetError, match="unknown scene 'nowhere'; built-in scenes: demo"):
        load_world("nowhere")
    bad = tmp_path / "bad.toml"
    bad.write_text(
        "[camera]\nwidth = 64\nheight = 48\nfx = 50.0\nfy = 50.0\ncx = 32.0\ncy = 24.0\n"
        "[path]\nstart = [0, 0, 1]\ngoal = [1, 0, 1]\n"
        "[[box]]\ncentre = [0, 0, 0]\nsize = [1, 1, 1]\n"
    )
    with pytest.raises(DatasetError, match="unknown key\\(s\\) centre; allowed: center"):
        load_world(bad)
    with pytest.raises(DatasetError, match="missing \\[path\\]"):
        world_from_spec({"camera": {}})


def test_noise_saturates_and_has_the_asked_sigma(demo):
    r = Renderer(demo)
    T = path_poses(demo)[0]
    clean = r.render(T, RenderOptions(noise_sigma=0)).image.astype(float)
    noisy = r.render(T, RenderOptions(noise_sigma=3.0), np.random.default_rng(1)).image.astype(
        float
    )
    mid = (clean > 20) & (clean < 235)
    assert np.std(noisy[mid] - clean[mid]) == pytest.approx(3.0, rel=0.05)
    dark = r.render(T, RenderOptions(noise_sigma=3.0, background=0)).image
    assert dark.min() >= 0 and dark.dtype == np.uint8
