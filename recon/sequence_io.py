"""Outputs of a sequence model, each written atomically (:mod:`quadavoid.fileio`):

* ``sparse/``: the largest segment as one COLMAP model, text and binary side by side
  (``pycolmap.Reconstruction(path)`` reads it, COLMAP's GUI imports it); further segments in
  ``segments/K/sparse/``;
* ``points.ply``: its points coloured from the images (open3d), in the frame of the segment's
  first camera; ``points_base.ply`` after Eq. 6 when the body's attitude and position at that
  frame are given;
* ``trajectory.tum``: its camera-to-world poses (``evo_ape tum`` reads them);
* ``trajectory_cov.txt``: beside it, each pose's uncertainty from the bundle adjustment
  (:func:`uncertainty_text`);
* ``sequence.json``: the report;
* ``sequence.rrd`` (optional): a rerun recording, the model growing frame by frame.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from quadavoid.fileio import check_writable, write_text_atomic, write_with_atomic
from quadavoid.frames import points_in_base_from_cam
from quadavoid.recon.export import write_ply
from quadavoid.recon.trajectory_io import write_tum

OUTPUT_NAMES = ("sparse", "points.ply", "trajectory.tum", "trajectory_cov.txt", "sequence.json")


def check_outputs(out_dir: str | os.PathLike[str], *, force: bool) -> Path:
    """Fail before any work when an output exists and ``force`` is False."""
    out = Path(out_dir)
    for name in OUTPUT_NAMES:
        check_writable(out / name, force=force)
    return out


def write_colmap_model(folder: str | os.PathLike[str], reconstruction: Any, *, force: bool) -> Path:
    """Write a pycolmap reconstruction as text and binary into ``folder`` (replaced whole)."""
    target = check_writable(folder, force=force)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        reconstruction.write_text(os.fspath(tmp))
        reconstruction.write_binary(os.fspath(tmp))
        if target.exists():
            shutil.rmtree(target)
        os.replace(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return target


def uncertainty_text(timestamps: np.ndarray, cameras: list[Any]) -> str:
    """The side file of ``trajectory.tum``: one line per pose, in the same order.

    ``timestamp pos_sigma rot_sigma_deg pxx pxy pxz pyy pyz pzz rxx rxy rxz ryy ryz rzz``:
    σ = √trace (RMS error), the camera centre's covariance p·· in the trajectory's world frame
    (model units², m² when metric), the rotation's r·· on the camera's axes (°²).
    """
    lines = [
        "# timestamp pos_sigma rot_sigma_deg pxx pxy pxz pyy pyz pzz rxx rxy rxz ryy ryz rzz "
        "(camera centre: world frame, model units; rotation: camera axes, degrees)"
    ]
    iu = np.triu_indices(3)
    for c in cameras:
        vals = (
            c.position_sigma_m,
            c.rotation_sigma_deg,
            *c.position_cov_m2[iu],
            *c.rotation_cov_deg2[iu],
        )
        lines.append(f"{timestamps[c.frame]:.9f} " + " ".join(f"{v:.6g}" for v in vals))
    return "\n".join(lines) + "\n"


def write_sequence_outputs(
    out_dir: str | os.PathLike[str],
    report: Any,
    *,
    attitude_rad: tuple[float, float, float] | None = None,
    position_m: tuple[float, float, float] | None = None,
    rerun: bool | str | os.PathLike[str] = False,
    camera: Any = None,
    image_bgr: Any = None,
    force: bool,
) -> dict[str, str]:
    """Write the files listed in the module docstring; returns name -> path. The report's
    ``files`` is filled in and ``sequence.json`` written last. ``rerun``: True writes
    ``sequence.rrd`` in the folder, a path writes the recording there."""
    out = check_outputs(out_dir, force=force)
    files: dict[str, str] = {}
    main = report.main
    if main is not None:
        files["sparse"] = str(write_colmap_model(out / "sparse", main.reconstruction, force=force))
        for seg in report.segments:
            if seg is not main:
                p = out / "segments" / str(seg.index) / "sparse"
                files[f"segment_{seg.index}_sparse"] = str(
                    write_colmap_model(p, seg.reconstruction, force=force)
                )
        files["points"] = str(write_ply(out / "points.ply", main.points, main.colors, force=force))
        if attitude_rad is not None and position_m is not None:
            base = points_in_base_from_cam(
                main.points, np.asarray(attitude_rad), np.asarray(position_m)
            )
            files["points_base"] = str(
                write_ply(out / "points_base.ply", base, main.colors, force=force)
            )
        ts = report.timestamps[main.frames]
        files["trajectory"] = str(
            write_tum(out / "trajectory.tum", ts, main.T_world_from_cam, force=force)
        )
        cov = getattr(report, "covariance", None)
        if cov is not None and cov.cameras:
            files["trajectory_cov"] = str(
                write_text_atomic(
                    out / "trajectory_cov.txt",
                    uncertainty_text(report.timestamps, cov.cameras),
                    force=force,
                )
            )
        if rerun is not False:
            path = out / "sequence.rrd" if rerun is True else Path(rerun)
            files["rerun"] = str(write_sequence_rerun(path, report, camera, image_bgr, force=force))
    files["report"] = str(out / "sequence.json")
    report.files = files
    doc = report.to_dict()
    # Paths inside the folder are written relative to it: the folder may be published elsewhere.
    doc["files"] = {
        k: str(Path(v).relative_to(out)) if Path(v).is_relative_to(out) else v
        for k, v in files.items()
    }
    write_text_atomic(
        out / "sequence.json", json.dumps(doc, indent=2, allow_nan=False) + "\n", force=force
    )
    return files


def write_sequence_rerun(
    path: str | os.PathLike[str], report: Any, camera: Any, image_bgr: Any, *, force: bool
) -> Path:
    """A rerun recording of the largest segment on the timeline ``frame``: per registered
    frame its camera (frustum and image), the trajectory so far and the points triangulated
    so far (at their final positions)."""
    from quadavoid.deps import import_rerun
    from quadavoid.recording import jpeg_image, sequence_blueprint

    rr = import_rerun()
    seg = report.main

    def writer(tmp: Path) -> None:
        rec = rr.RecordingStream("quadavoid_sequence")
        rec.save(os.fspath(tmp), default_blueprint=sequence_blueprint())
        rec.log("world", rr.ViewCoordinates.RDF, static=True)  # OpenCV camera axes
        centres = seg.T_world_from_cam[:, :3, 3]
        for k, f in enumerate(seg.frames):
            rec.set_time("frame", sequence=int(f))
            T = seg.T_world_from_cam[k]
            rec.log("world/camera", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
            if camera is not None:
                rec.log(
                    "world/camera/image",
                    rr.Pinhole(
                        image_from_camera=camera.K, resolution=[camera.width, camera.height]
                    ),
                )
            img = image_bgr(f) if image_bgr is not None else None
            if img is not None:
                rec.log("world/camera/image", jpeg_image(rr, img))
            rec.log("world/trajectory", rr.LineStrips3D([centres[: k + 1]]))
            seen = seg.point_first_frame <= f
            rec.log(
                "world/points",
                rr.Points3D(seg.points[seen], colors=seg.colors[seen], radii=0.02),
            )
        rec.flush()
        rec.disconnect()

    return write_with_atomic(path, writer, force=force)
