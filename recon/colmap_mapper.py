"""pycolmap's own incremental mapper on a sequence: the reference a sequence model is measured
against, run the way ANCHORS.md measured it.

Its SIFT (``extract_features``, one camera for all images: PINHOLE with our intrinsics, fixed),
sequential matching (``match_sequential``, ``overlap`` neighbours), ``incremental_mapping`` with
focal length, principal point and extra parameters fixed in bundle adjustment; the largest model
is kept. Everything on the CPU with ``num_threads`` threads. ``match_vocabtree`` (loop
detection) is not used: it downloads a vocabulary tree.
"""

from __future__ import annotations

import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


@dataclass
class MapperRun:
    """What pycolmap's mapper made of the sequence."""

    T_world_from_cam: dict[int, np.ndarray]  # frame index -> (4, 4), the largest model
    num_models: int
    num_points: int
    mean_track_length: float
    reprojection_rms_px: float | None
    time_s: dict[str, float] = field(default_factory=dict)  # extract, match, map
    reconstruction: Any = field(default=None, repr=False)

    @property
    def wall_s(self) -> float:
        return float(sum(self.time_s.values()))


def run_incremental_mapper(
    image_paths: list[Path],
    camera: Any,
    *,
    first_octave: int = 0,
    overlap: int = 5,
    num_threads: int = 1,
    seed: int = 0,
    refine_distortion: bool = False,
    workdir: str | os.PathLike[str] | None = None,
) -> MapperRun:
    """Run pycolmap's SIFT → sequential matching → incremental mapping on ``image_paths``.

    The images are linked (not copied) into a working folder under names that keep their
    order, so that sequential matching pairs them in the sequence's order. ``camera``'s
    focal length and principal point are held; with ``refine_distortion`` the camera is
    OPENCV from zero distortion and COLMAP's bundle adjustments refine k1, k2, p1, p2 (as
    ``SequenceOptions.refine_distortion`` does ours), else a fixed PINHOLE.
    """
    from quadavoid.deps import import_pycolmap

    pc = import_pycolmap()
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        root = Path(tmp)
        images = root / "images"
        images.mkdir()
        names = []
        for k, p in enumerate(image_paths):
            name = f"{k:06d}{Path(p).suffix.lower()}"
            os.symlink(Path(p).resolve(), images / name)
            names.append(name)
        db = root / "database.db"
        fx, fy, cx, cy = camera.fx, camera.fy, camera.cx + 0.5, camera.cy + 0.5  # COLMAP pixels
        reader = pc.ImageReaderOptions()
        reader.camera_model = "OPENCV" if refine_distortion else "PINHOLE"
        reader.camera_params = f"{fx},{fy},{cx},{cy}" + (",0,0,0,0" if refine_distortion else "")
        ext = pc.FeatureExtractionOptions()
        ext.sift.first_octave = int(first_octave)
        ext.num_threads = num_threads
        ext.use_gpu = False
        times: dict[str, float] = {}
        tic = time.perf_counter()
        pc.extract_features(
            db,
            images,
            image_names=names,
            camera_mode=pc.CameraMode.SINGLE,
            reader_options=reader,
            extraction_options=ext,
            device=pc.Device.cpu,
        )
        times["extract"] = time.perf_counter() - tic
        mopt = pc.FeatureMatchingOptions()
        mopt.num_threads = num_threads
        mopt.use_gpu = False
        pair = pc.SequentialPairingOptions()
        pair.overlap = int(overlap)
        pair.num_threads = num_threads
        tic = time.perf_counter()
        pc.match_sequential(db, matching_options=mopt, pairing_options=pair, device=pc.Device.cpu)
        times["match"] = time.perf_counter() - tic
        inc = pc.IncrementalPipelineOptions()
        inc.num_threads = num_threads
        inc.random_seed = int(seed)
        inc.ba_refine_focal_length = False
        inc.ba_refine_principal_point = False
        inc.ba_refine_extra_params = bool(refine_distortion)
        sparse = root / "sparse"
        sparse.mkdir()
        tic = time.perf_counter()
        models = pc.incremental_mapping(db, images, sparse, options=inc)
        times["map"] = time.perf_counter() - tic
    if not models:
        return MapperRun({}, 0, 0, 0.0, None, times)
    rec = max(models.values(), key=lambda r: r.num_reg_images())
    index = {name: k for k, name in enumerate(names)}
    poses: dict[int, np.ndarray] = {}
    for image in rec.images.values():
        if not image.has_pose:
            continue
        T = np.eye(4)
        cfw = image.cam_from_world()
        R = np.asarray(cfw.rotation.matrix())
        T[:3, :3] = R.T
        T[:3, 3] = -R.T @ np.asarray(cfw.translation)
        poses[index[image.name]] = T
    return MapperRun(
        poses,
        len(models),
        rec.num_points3D(),
        float(rec.compute_mean_track_length()) if rec.num_points3D() else 0.0,
        float(rec.compute_mean_reprojection_error()) if rec.num_points3D() else None,
        times,
        rec,
    )
