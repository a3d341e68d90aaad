"""The normalized on-disk scene layout, written atomically, and its verification.

::

    scene/
      scene.json     format_version, camera file, frames (image, timestamp, T_world_from_cam,
                     sha256, optional own camera and depth), provenance, obstacles
      camera.yaml    OpenCV FileStorage camera (calib.Camera)
      images/        the frames
      depth/         synthetic scenes: per-frame true depth and obstacle index (npz)

A scene folder is built in a temporary sibling and renamed into place only when complete, so a
failure never leaves a half-written scene; an existing folder is replaced only with ``force``.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from quadavoid.calib.camera import write_camera_yaml
from quadavoid.datasets.readers import SCENE_FORMAT_VERSION, load_scene
from quadavoid.datasets.scene import DatasetError, Scene, read_frame
from quadavoid.fileio import staged_dir
from quadavoid.progress import ProgressFn, Stage


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def frame_record(
    image_rel: str,
    root: Path,
    timestamp: float | None,
    pose: np.ndarray | None,
    camera: Any = None,
    depth_rel: str | None = None,
) -> dict[str, Any]:
    """One entry of ``scene.json``'s frame list."""
    return {
        "image": image_rel,
        "sha256": sha256_of(root / image_rel),
        "timestamp": timestamp,
        "T_world_from_cam": None if pose is None else np.asarray(pose).tolist(),
        "camera": None if camera is None else camera.to_dict(),
        "depth": depth_rel,
    }


def write_scene_json(root: Path, frames: list[dict[str, Any]], **fields: Any) -> None:
    meta = {
        "format_version": SCENE_FORMAT_VERSION,
        "camera": "camera.yaml",
        "frames": frames,
        **fields,
    }
    (root / "scene.json").write_text(json.dumps(meta, indent=1, allow_nan=False) + "\n")


def import_scene(
    scene: Scene,
    out: str | os.PathLike[str],
    *,
    force: bool,
    on_frame: Callable[[str], None] | None = None,
) -> Path:
    """Write ``scene`` in the normalized layout at ``out``, every frame checked on the way.

    Images are copied byte for byte (no re-encoding) after checking that each decodes and has
    the camera's size, and their SHA-256 is recorded so ``verify`` can detect later damage.
    """
    with staged_dir(out, force=force) as tmp:
        (tmp / "images").mkdir()
        frames = []
        for i, f in enumerate(scene.frames):
            img = read_frame(f.path)
            cam = scene.camera_of(i)
            if (img.shape[1], img.shape[0]) != cam.image_size:
                raise DatasetError(
                    f"frame {f.name} is {img.shape[1]}x{img.shape[0]}, "
                    f"camera is {cam.width}x{cam.height}"
                )
            rel = f"images/{f.name}"
            shutil.copyfile(f.path, tmp / rel)
            frames.append(frame_record(rel, tmp, f.timestamp, f.T_world_from_cam, f.camera))
            if on_frame:
                on_frame(f.name)
        write_camera_yaml(tmp / "camera.yaml", scene.camera)
        extra: dict[str, Any] = {}
        if scene.points_in_world is not None:
            np.save(tmp / "points.npy", scene.points_in_world)
            extra["points"] = "points.npy"
        if scene.imu is not None:
            np.savez(
                tmp / "imu.npz",
                t=scene.imu.t,
                gyro=scene.imu.gyro,
                accel=scene.imu.accel,
                T_body_from_imu=scene.imu.T_body_from_imu,
            )
            extra["imu"] = "imu.npz"
        if scene.T_body_from_cam is not None:
            extra["T_body_from_cam"] = np.asarray(scene.T_body_from_cam).tolist()
        write_scene_json(
            tmp,
            frames,
            metric=scene.metric,
            provenance={
                **scene.provenance,
                "imported_from": str(scene.root),
                "source_format": scene.format,
            },
            **extra,
        )
    return Path(out)


def verify_scene(
    path: str | os.PathLike[str],
    format: str | None = None,
    camera: Any = None,
    progress: ProgressFn | None = None,
) -> dict[str, Any]:
    """Check a scene: every frame decodes at the camera's size, poses finite, checksums match.

    Returns a report ``{ok, frames, problems: [...], checksums_checked}``; it does not raise
    for problems found in the data, so that all of them are listed at once.
    """
    scene = load_scene(path, format, camera)
    problems: list[str] = []
    recorded: dict[str, str] = {}
    if scene.format == "quadavoid":
        meta = json.loads((scene.root / "scene.json").read_text())
        recorded = {
            Path(f["image"]).name: f.get("sha256") for f in meta["frames"] if f.get("sha256")
        }
    checked = 0
    step = Stage(progress, "verifying frames", len(scene))
    for i, f in enumerate(scene.frames):
        step()
        try:
            img = read_frame(f.path)
        except DatasetError as exc:
            problems.append(str(exc))
            continue
        cam = scene.camera_of(i)
        if (img.shape[1], img.shape[0]) != cam.image_size:
            problems.append(
                f"{f.name}: {img.shape[1]}x{img.shape[0]}, camera is {cam.width}x{cam.height}"
            )
        if f.T_world_from_cam is not None:
            T = f.T_world_from_cam
            if not np.all(np.isfinite(T)):
                problems.append(f"{f.name}: pose is not finite")
            elif abs(np.linalg.det(T[:3, :3]) - 1) > 1e-3:
                problems.append(f"{f.name}: pose rotation has det {np.linalg.det(T[:3, :3]):.4f}")
        if f.name in recorded:
            checked += 1
            if sha256_of(f.path) != recorded[f.name]:
                problems.append(f"{f.name}: checksum differs from the one recorded in scene.json")
    return {
        "path": str(scene.root),
        "format": scene.format,
        "frames": len(scene),
        "ok": not problems,
        "problems": problems,
        "checksums_checked": checked,
    }
