"""Synthetic sequences with exact ground truth, written in the normalized layout.

The camera flies the world's straight path from A to D with the body level at the path's yaw,
mounted as Eq. 6 says; every frame records its exact ``T_world_from_cam``, and the true depth and
obstacle index of every pixel (so the true 3-D point of every obstacle pixel is known).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from quadavoid.calib.camera import write_camera_yaml
from quadavoid.datasets.layout import frame_record, write_scene_json
from quadavoid.datasets.render import Renderer, RenderOptions
from quadavoid.datasets.world import World
from quadavoid.fileio import staged_dir
from quadavoid.frames import pose_matrix, rotation_from_euler, world_from_cam

SYNTH_SPEED_M_S = 1.5  # timestamps as if flown at this speed (the paper's cruise is ~1-2 m/s)


def path_poses(world: World, frames: int | None = None) -> np.ndarray:
    """(N, 4, 4) ``T_world_from_cam`` along the world's path, evenly spaced from A to D."""
    n = world.path.frames if frames is None else frames
    s = np.linspace(0.0, 1.0, n)
    positions = world.path.start + s[:, None] * (world.path.goal - world.path.start)
    R_world_from_body = rotation_from_euler(0.0, 0.0, world.path.yaw)
    T_body = pose_matrix(np.broadcast_to(R_world_from_body, (n, 3, 3)), positions)
    return world_from_cam(T_body)


def synthesize(
    world: World,
    out: str | os.PathLike[str],
    *,
    frames: int | None = None,
    options: RenderOptions | None = None,
    seed: int = 0,
    force: bool = False,
    on_frame: Callable[[str], None] | None = None,
) -> Path:
    """Render the world's path into a normalized scene folder at ``out``."""
    poses = path_poses(world, frames)
    renderer = Renderer(world)
    rng = np.random.default_rng(seed)
    length = float(np.linalg.norm(world.path.goal - world.path.start))
    dt = length / max(len(poses) - 1, 1) / SYNTH_SPEED_M_S
    with staged_dir(out, force=force) as tmp:
        (tmp / "images").mkdir()
        (tmp / "depth").mkdir()
        records = []
        for i, T in enumerate(poses):
            r = renderer.render(T, options, rng)
            name = f"frame_{i:04d}"
            cv2.imwrite(str(tmp / "images" / f"{name}.png"), r.image)
            np.savez_compressed(tmp / "depth" / f"{name}.npz", depth=r.depth, obstacle=r.obstacle)
            records.append(
                frame_record(f"images/{name}.png", tmp, i * dt, T, depth_rel=f"depth/{name}.npz")
            )
            if on_frame:
                on_frame(name)
        write_camera_yaml(tmp / "camera.yaml", world.camera)
        write_scene_json(
            tmp,
            records,
            metric=True,
            T_body_from_cam=world_from_cam(np.eye(4)).tolist(),
            obstacles=[o.to_dict() for o in world.obstacles],
            provenance={
                "source": "quadavoid synthetic",
                "world": world.name,
                "scene_file": world.source,
                "seed": seed,
                "render": {} if options is None else vars(options),
            },
        )
    return Path(out)
