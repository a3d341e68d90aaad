"""One call for ``quadavoid reconstruct``: a scene in, the report and the output files out.

The scene is duck-typed (``camera``, ``names``, ``image(i)``, ``image_bgr(i)``, ``poses``,
``metric``), which ``quadavoid.datasets.Scene`` provides; nothing here imports ``datasets``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from quadavoid.fileio import check_writable
from quadavoid.recon.errors import ReconstructionError
from quadavoid.recon.features import FeatureOptions
from quadavoid.recon.sequence import PairReport, pairs_from_spec, reconstruct_sequence
from quadavoid.recon.twoview import TwoViewOptions


def parse_triple(text: str | None, name: str) -> np.ndarray | None:
    """'a,b,c' -> (3,) floats; None passes through."""
    if text is None:
        return None
    parts = [p for p in text.replace(" ", "").split(",") if p]
    try:
        values = np.array([float(p) for p in parts])
    except ValueError:
        values = np.zeros(0)
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise ReconstructionError(f"{name} must be three comma-separated numbers, got {text!r}")
    return values


def reconstruct_scene(
    scene: Any,
    *,
    pairs: str = "consecutive",
    step: int = 1,
    options: TwoViewOptions | None = None,
    feature_options: FeatureOptions | None = None,
    baseline_m: float | None = None,
    attitude_deg: np.ndarray | None = None,
    position_m: np.ndarray | None = None,
    check_pycolmap: bool = False,
    out_dir: str | os.PathLike[str] | None = None,
    rerun_path: str | os.PathLike[str] | None = None,
    force: bool = False,
    on_pair: Callable[[PairReport], None] | None = None,
) -> dict[str, Any]:
    """Reconstruct the scene's pairs and write the outputs; returns the ``--json`` document.

    Attitude is given in degrees (the CLI's unit) and converted to radians here.
    """
    if out_dir is not None:
        check_writable(Path(out_dir) / "reconstruction.json", force=force)
    if rerun_path is not None:
        check_writable(rerun_path, force=force)
    frame_pairs = pairs_from_spec(pairs, len(scene), step)
    poses = scene.poses
    attitude = None if attitude_deg is None else np.radians(attitude_deg)
    report = reconstruct_sequence(
        scene.image,
        list(scene.names),
        scene.camera,
        frame_pairs,
        options=options,
        feature_options=feature_options,
        T_world_from_cam=poses,
        baseline_m=baseline_m,
        attitude=attitude,
        position=position_m,
        check_pycolmap=check_pycolmap,
        on_pair=on_pair,
    )
    if poses is not None and not getattr(scene, "metric", True):
        for rep in report.pairs:
            rep.scale_source = "ground truth (scene units, not metres)"
    doc = report.to_dict()
    doc["scene"] = {
        "root": str(getattr(scene, "root", "")),
        "format": getattr(scene, "format", ""),
        "frames": len(scene),
        "camera": scene.camera.to_dict(),
        "ground_truth": poses is not None,
    }
    opt = options or TwoViewOptions()
    fopt = feature_options or FeatureOptions()
    doc["options"] = {
        "max_features": fopt.max_features,
        "contrast_threshold": fopt.contrast_threshold,
        "first_octave": fopt.first_octave,
        "method": opt.method,
        "estimator": opt.estimator,
        "max_error_px": opt.max_error_px,
        "seed": opt.seed,
        "pairs": pairs,
        "step": step,
        "baseline_m": baseline_m,
        "attitude_deg": None if attitude_deg is None else list(map(float, attitude_deg)),
        "position_m": None if position_m is None else list(map(float, position_m)),
    }
    doc = _finite(doc)
    if rerun_path is not None:
        from quadavoid.recon.export import write_rerun

        write_rerun(
            rerun_path, report.pairs, scene.camera, report.features, scene.image_bgr, force=force
        )
        doc["rerun"] = str(rerun_path)
    if out_dir is not None:
        from quadavoid.recon.export import write_outputs

        doc["files"] = write_outputs(
            out_dir, report, scene.camera, scene.image_bgr, doc, force=force
        )
    return doc


def _finite(obj: Any) -> Any:
    """Replace NaN/inf (never valid JSON) by None, recursively."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj
