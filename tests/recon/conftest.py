"""Synthetic two-view scenes with exact geometry, shared by the recon tests."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from quadavoid.calib import Camera
from quadavoid.recon.pose import rotation_from_vector

KITTI_LIKE = Camera(
    np.array([[707.0912, 0.0, 601.8873], [0.0, 707.0912, 183.1104], [0.0, 0.0, 1.0]]),
    np.zeros(0),
    1226,
    370,
)


@dataclass
class Scene:
    camera: Camera
    R: np.ndarray  # (3, 3) R_cam2_from_cam1
    t: np.ndarray  # (3,) t_cam2_from_cam1, metres
    points_in_cam1: np.ndarray  # (N, 3)
    pixels1: np.ndarray  # (N, 2) observed (noisy, with outliers)
    pixels2: np.ndarray  # (N, 2)
    clean1: np.ndarray  # (N, 2) exact projections
    clean2: np.ndarray
    outlier: np.ndarray  # (N,) bool


def make_scene(
    n: int = 600,
    noise_px: float = 0.0,
    outlier_ratio: float = 0.0,
    seed: int = 0,
    camera: Camera = KITTI_LIKE,
    rotvec: tuple[float, float, float] = (0.02, -0.08, 0.01),
    t: tuple[float, float, float] = (0.3, -0.05, 1.0),
    depth: tuple[float, float] = (4.0, 30.0),
) -> Scene:
    """Points spread over camera 1's image at random depths, seen from a moved camera 2."""
    rng = np.random.default_rng(seed)
    R = rotation_from_vector(np.asarray(rotvec, dtype=float))
    tv = np.asarray(t, dtype=float)
    pts, p1, p2 = [], [], []
    while sum(len(p) for p in pts) < n:
        uv = rng.uniform([0, 0], [camera.width, camera.height], (2 * n, 2))
        z = rng.uniform(*depth, 2 * n)
        X = (
            np.column_stack([(uv - camera.K[:2, 2]) / np.diag(camera.K)[:2], np.ones(2 * n)])
            * z[:, None]
        )
        X2 = X @ R.T + tv
        ok = X2[:, 2] > 0.5
        q2 = camera.project(X2[ok])
        inside = np.all((q2 >= 0) & (q2 < [camera.width, camera.height]), axis=1)
        pts.append(X[ok][inside])
        p1.append(camera.project(X[ok][inside]))
        p2.append(q2[inside])
    X = np.concatenate(pts)[:n]
    c1 = np.concatenate(p1)[:n]
    c2 = np.concatenate(p2)[:n]
    o1 = c1 + rng.normal(0, noise_px, c1.shape) if noise_px else c1.copy()
    o2 = c2 + rng.normal(0, noise_px, c2.shape) if noise_px else c2.copy()
    outlier = np.zeros(n, bool)
    k = round(outlier_ratio * n)
    if k:
        outlier[rng.choice(n, k, replace=False)] = True
        o2[outlier] = rng.uniform([0, 0], [camera.width, camera.height], (k, 2))
    return Scene(camera, R, tv, X, o1, o2, c1, c2, outlier)


@pytest.fixture
def scene_factory():
    return make_scene


@pytest.fixture(scope="session")
def short_demo(tmp_path_factory):
    """The first 2.9 m of the demo corridor's path, 5 rendered frames 0.73 m apart (the demo's
    own spacing): exact poses, metric, cheap enough for the fast suite."""
    import tomllib

    from quadavoid import datasets

    spec = tomllib.loads(datasets.world.scene_file("demo").read_text())
    spec["path"]["goal"] = [2.05, 2.05, 3.0]
    spec["path"]["frames"] = 5
    world = datasets.world_from_spec(spec, source="demo (first 2.9 m)")
    folder = tmp_path_factory.mktemp("short_demo") / "scene"
    datasets.synthesize(world, folder)
    return folder
