"""Outputs of a reconstruction: PLY point clouds (open3d), a COLMAP text model, a rerun .rrd.

Every writer goes through :mod:`quadavoid.fileio`, so a file appears whole or not at all and an
existing one is replaced only with ``force=True``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from quadavoid.fileio import check_writable, write_text_atomic, write_with_atomic


def colors_at(image_bgr: np.ndarray | None, pixels: np.ndarray) -> np.ndarray:
    """(P, 3) uint8 RGB sampled at the nearest pixel of ``pixels`` (P, 2); gray without image."""
    if image_bgr is None or len(pixels) == 0:
        return np.full((len(pixels), 3), 200, np.uint8)
    img = image_bgr if image_bgr.ndim == 3 else np.repeat(image_bgr[..., None], 3, axis=2)
    h, w = img.shape[:2]
    xy = np.clip(np.rint(pixels).astype(int), 0, [w - 1, h - 1])
    return img[xy[:, 1], xy[:, 0], ::-1].copy()


def write_ply(
    path: str | os.PathLike[str], points: np.ndarray, colors: np.ndarray, *, force: bool
) -> Path:
    """Write points (P, 3) with RGB colours (P, 3) uint8 as a binary PLY through open3d."""
    from quadavoid.deps import import_open3d

    o3d = import_open3d()
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, np.float64)))
    pcd.colors = o3d.utility.Vector3dVector(np.asarray(colors, np.float64) / 255.0)

    def writer(tmp: Path) -> None:
        if not o3d.io.write_point_cloud(os.fspath(tmp), pcd, write_ascii=False):
            raise OSError(f"open3d could not write {tmp}")

    return write_with_atomic(path, writer, force=force)


def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return np.array([w, x, y, z])


def write_colmap_text(
    folder: str | os.PathLike[str],
    camera: Any,
    names: tuple[str, str],
    R_cam2_from_cam1: np.ndarray,
    t_cam2_from_cam1: np.ndarray,
    points_in_cam1: np.ndarray,
    pixels1: np.ndarray,
    pixels2: np.ndarray,
    colors: np.ndarray,
    *,
    force: bool,
) -> Path:
    """A two-image COLMAP text model (``cameras.txt``, ``images.txt``, ``points3D.txt``).

    World frame = camera 1. ``pixels1/2`` (P, 2) are the observations of the P points in OpenCV's
    pixel convention; COLMAP puts the centre of the top-left pixel at (0.5, 0.5), so both the
    principal point and the observations are shifted by +0.5 here.
    """
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    cam = camera.to_pycolmap()
    params = np.asarray(cam.params, dtype=np.float64).copy()
    # principal point index: PINHOLE/OPENCV/FULL_OPENCV all store fx, fy, cx, cy first
    params[2:4] += 0.5
    cameras = (
        "# Camera list with one line of data per camera:\n"
        "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
        f"1 {cam.model.name} {camera.width} {camera.height} "
        + " ".join(f"{v:.12g}" for v in params)
        + "\n"
    )
    P = len(points_in_cam1)
    lines = [
        "# Image list with two lines of data per image:",
        "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME",
        "#   POINTS2D[] as (X, Y, POINT3D_ID)",
    ]
    for image_id, (R, t, px) in enumerate(
        ((np.eye(3), np.zeros(3), pixels1), (R_cam2_from_cam1, t_cam2_from_cam1, pixels2)),
        start=1,
    ):
        q = _quat_wxyz(R)
        lines.append(
            f"{image_id} " + " ".join(f"{v:.12g}" for v in (*q, *t)) + f" 1 {names[image_id - 1]}"
        )
        lines.append(
            " ".join(f"{x + 0.5:.6f} {y + 0.5:.6f} {k + 1}" for k, (x, y) in enumerate(px))
        )
    images = "\n".join(lines) + "\n"
    X2 = points_in_cam1 @ R_cam2_from_cam1.T + t_cam2_from_cam1
    err = (
        0.5
        * (
            np.linalg.norm(camera.project(points_in_cam1) - pixels1, axis=1)
            + np.linalg.norm(camera.project(X2) - pixels2, axis=1)
        )
        if P
        else np.zeros(0)
    )
    pts = [
        "# 3D point list with one line of data per point:",
        "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)",
    ]
    for k in range(P):
        x, y, z = points_in_cam1[k]
        r, g, b = (int(c) for c in colors[k])
        pts.append(f"{k + 1} {x:.9g} {y:.9g} {z:.9g} {r} {g} {b} {err[k]:.6g} 1 {k} 2 {k}")
    for name in ("cameras.txt", "images.txt", "points3D.txt"):
        check_writable(out / name, force=force)
    write_text_atomic(out / "cameras.txt", cameras, force=force)
    write_text_atomic(out / "images.txt", images, force=force)
    write_text_atomic(out / "points3D.txt", "\n".join(pts) + "\n", force=force)
    return out


def write_rerun(
    path: str | os.PathLike[str],
    pairs: list[Any],
    camera: Any,
    features: dict[int, Any],
    image_bgr: Any,
    *,
    force: bool,
) -> Path:
    """An .rrd recording: per pair (timeline ``pair``) both images (JPEG), keypoints, matches,
    the two camera frusta (Pinhole + Transform3D, camera 1 = world) and the point cloud coloured
    from image 1, with a default layout (:func:`quadavoid.recording.pairs_blueprint`).

    Saved to file through rerun's ``RecordingStream.save``; no viewer is spawned.
    """
    from quadavoid.deps import import_rerun
    from quadavoid.recording import jpeg_image, pairs_blueprint

    rr = import_rerun()

    def writer(tmp: Path) -> None:
        rec = rr.RecordingStream("quadavoid_reconstruct")
        rec.save(os.fspath(tmp), default_blueprint=pairs_blueprint())
        rec.log("world", rr.ViewCoordinates.RDF, static=True)  # OpenCV camera axes
        for k, rep in enumerate(pairs):
            rec.set_time("pair", sequence=k)
            res = rep.result
            R = res.R_cam2_from_cam1 if res.has_pose else np.eye(3)
            t = res.t_cam2_from_cam1 * (rep.scale_m or 1.0) if res.has_pose else np.zeros(3)
            for tag, idx, Rc, tc in (
                ("cam1", rep.i, np.eye(3), np.zeros(3)),
                ("cam2", rep.j, R, t),
            ):
                # Transform3D places the camera in the world: world_from_cam = (Rᵀ, −Rᵀ t).
                rec.log(f"world/{tag}", rr.Transform3D(translation=-Rc.T @ tc, mat3x3=Rc.T))
                rec.log(
                    f"world/{tag}/image",
                    rr.Pinhole(
                        image_from_camera=camera.K, resolution=[camera.width, camera.height]
                    ),
                )
                img = image_bgr(idx)
                if img is not None:
                    rec.log(f"world/{tag}/image", jpeg_image(rr, img))
                kp = features[idx].keypoints
                rec.log(f"world/{tag}/image/keypoints", rr.Points2D(kp, radii=1.0))
            m = rep.matches
            if len(m):
                f1, f2 = features[rep.i].keypoints, features[rep.j].keypoints
                inl = res.inlier_mask if len(res.inlier_mask) == len(m) else np.zeros(len(m), bool)
                strips = np.stack([f1[m[:, 0]], f2[m[:, 1]]], axis=1)  # (M, 2, 2) flow in image 2
                colors = np.where(inl[:, None], [[0, 200, 0]], [[220, 40, 40]]).astype(np.uint8)
                rec.log("world/cam2/image/matches", rr.LineStrips2D(strips, colors=colors))
            if res.has_pose and len(rep.points_in_cam1):
                px1 = features[rep.i].keypoints[rep.matches[res.point_match_index][:, 0]]
                colors = colors_at(image_bgr(rep.i), px1)
                rec.log("world/points", rr.Points3D(rep.points_in_cam1, colors=colors, radii=0.02))
            else:
                rec.log("world/points", rr.Clear(recursive=False))
        rec.flush()
        rec.disconnect()

    return write_with_atomic(path, writer, force=force)


def pair_folder_name(i: int, j: int) -> str:
    return f"{i:04d}_{j:04d}"


def write_outputs(
    out_dir: str | os.PathLike[str],
    report: Any,
    camera: Any,
    image_bgr: Any,
    document: dict[str, Any],
    *,
    force: bool,
    published_as: str | os.PathLike[str] | None = None,
) -> dict[str, Any]:
    """Write ``reconstruction.json`` (``document`` plus the file list) and, for every pair that
    succeeded, ``pairs/IIII_JJJJ/points.ply`` (camera 1), ``points_base.ply`` (Eq. 6, when
    computed) and a COLMAP text model in ``pairs/IIII_JJJJ/colmap/``. Returns the file list.

    ``published_as``: where ``out_dir`` will be once renamed into place (a temporary folder
    published whole); the file list names the files there.
    """
    import json

    out = Path(out_dir)
    shown = Path(published_as) if published_as is not None else out

    def named(path: Path) -> str:
        return str(shown / path.relative_to(out))

    check_writable(out / "reconstruction.json", force=force)  # before any work
    files: dict[str, Any] = {"reconstruction": named(out / "reconstruction.json"), "pairs": {}}
    for rep in report.pairs:
        if not rep.result.has_pose or len(rep.points_in_cam1) == 0:
            continue
        folder = out / "pairs" / pair_folder_name(rep.i, rep.j)
        res = rep.result
        idx = rep.matches[res.point_match_index]
        px1 = report.features[rep.i].keypoints[idx[:, 0]]
        px2 = report.features[rep.j].keypoints[idx[:, 1]]
        colors = colors_at(image_bgr(rep.i), px1)
        entry = {
            "points": named(
                write_ply(folder / "points.ply", rep.points_in_cam1, colors, force=force)
            )
        }
        if rep.points_in_base is not None:
            entry["points_base"] = named(
                write_ply(folder / "points_base.ply", rep.points_in_base, colors, force=force)
            )
        t = res.t_cam2_from_cam1 * (rep.scale_m or 1.0)
        entry["colmap"] = named(
            write_colmap_text(
                folder / "colmap",
                camera,
                (rep.image1, rep.image2),
                res.R_cam2_from_cam1,
                t,
                rep.points_in_cam1,
                px1,
                px2,
                colors,
                force=force,
            )
        )
        files["pairs"][pair_folder_name(rep.i, rep.j)] = entry
    doc = {**document, "files": files}
    write_text_atomic(
        out / "reconstruction.json",
        json.dumps(doc, indent=2, allow_nan=False) + "\n",
        force=force,
    )
    return files
