"""quadavoid.cache: a cached result is the computed one; a broken cache only costs time."""

from __future__ import annotations

import os

import numpy as np
import pytest

from quadavoid import cache
from quadavoid.datasets import world as world_module
from quadavoid.datasets.render import Renderer
from quadavoid.datasets.world import cached_texture, load_world, procedural_texture
from quadavoid.frames import pose_matrix, rotation_from_euler, world_from_cam


@pytest.fixture
def folder(tmp_path, monkeypatch):
    path = tmp_path / "cache"
    monkeypatch.setenv(cache.ENV, str(path))
    return path


def _reference(width, height, seed):
    """The texture and the generator's next draw, computed without any cache."""
    rng = np.random.default_rng(seed)
    texture = procedural_texture(width, height, rng)
    return texture, rng.random()


def test_cached_texture_equals_the_computed_one_and_advances_the_generator_alike(
    folder, monkeypatch
):
    expected, next_draw = _reference(96, 64, 7)
    for _ in range(2):  # a miss (computed, stored), then a hit
        rng = np.random.default_rng(7)
        np.testing.assert_array_equal(cached_texture(96, 64, rng), expected)
        assert rng.random() == next_draw
        assert len(list(folder.glob("texture-*.npz"))) == 1

    def fail(*args):
        raise AssertionError("computed although cached")

    monkeypatch.setattr(world_module, "procedural_texture", fail)
    np.testing.assert_array_equal(cached_texture(96, 64, np.random.default_rng(7)), expected)
    # Another generator state or size is another key: computed.
    with pytest.raises(AssertionError, match="computed although cached"):
        cached_texture(96, 64, np.random.default_rng(8))


def test_damaged_or_foreign_files_are_recomputed(folder):
    expected, next_draw = _reference(40, 30, 3)
    cached_texture(40, 30, np.random.default_rng(3))
    (path,) = folder.glob("texture-*.npz")
    path.write_bytes(b"PK\x03\x04 truncated")
    rng = np.random.default_rng(3)
    np.testing.assert_array_equal(cached_texture(40, 30, rng), expected)
    assert rng.random() == next_draw
    assert np.load(path)["texture"].shape == (30, 40)  # rewritten whole
    np.savez(path, texture=np.zeros((5, 5), np.uint8), rng_after=np.array("{}"))
    rng = np.random.default_rng(3)
    np.testing.assert_array_equal(cached_texture(40, 30, rng), expected)
    assert rng.random() == next_draw


def test_unwritable_or_disabled_cache_still_computes(tmp_path, monkeypatch):
    expected, _ = _reference(40, 30, 5)
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    monkeypatch.setenv(cache.ENV, str(blocker / "cache"))  # mkdir fails, even for root
    np.testing.assert_array_equal(cached_texture(40, 30, np.random.default_rng(5)), expected)
    monkeypatch.setenv(cache.ENV, "")
    assert cache.cache_dir() is None
    np.testing.assert_array_equal(cached_texture(40, 30, np.random.default_rng(5)), expected)
    assert sorted(os.listdir(tmp_path)) == ["a-file"]


def test_folder_is_kept_under_its_bound_oldest_first(folder, monkeypatch):
    for seed in range(3):
        cached_texture(64, 64, np.random.default_rng(seed))
    files = sorted(folder.glob("*.npz"), key=lambda p: p.stat().st_mtime)
    for i, p in enumerate(files):
        os.utime(p, (1000 + i, 1000 + i))
    one = files[0].stat().st_size
    monkeypatch.setattr(cache, "MAX_BYTES", 3 * one + one // 2)  # room for three
    cached_texture(64, 64, np.random.default_rng(99))
    left = set(folder.glob("*.npz"))
    assert files[0] not in left and files[1] in left and len(left) == 3


def test_renderer_from_cached_maps_renders_the_same_image(folder, monkeypatch):
    world = load_world("demo")
    T = world_from_cam(pose_matrix(rotation_from_euler(0.0, 0.0, 0.3), np.array([2.0, 1, 3])))
    monkeypatch.setenv(cache.ENV, "")
    reference = Renderer(world).render(T)
    monkeypatch.setenv(cache.ENV, str(folder))
    for _ in range(2):  # computed and stored, then loaded
        got = Renderer(world).render(T)
        np.testing.assert_array_equal(got.image, reference.image)
        np.testing.assert_array_equal(got.depth, reference.depth)
    assert len(list(folder.glob("canvas-maps-*.npz"))) == 1
