"""What every rerun recording shares: JPEG-encoded images and the default layouts.

Images go into a recording as JPEG (``rr.EncodedImage``, OpenCV's encoder) instead of raw
pixels: a 1226×370 KITTI frame is 450 kB raw and ~60 kB at quality 90. Each recording carries a
default blueprint, so that rerun opens it with the 3-D scene beside the camera images.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

JPEG_QUALITY = 90  # OpenCV's IMWRITE_JPEG_QUALITY (0–100); 90 shows no artefact at 1:1


def jpeg_image(rr: Any, image: np.ndarray, quality: int = JPEG_QUALITY) -> Any:
    """An ``rr.EncodedImage`` of an 8-bit gray (H, W) or BGR (H, W, 3) image, JPEG-encoded."""
    img = np.ascontiguousarray(image)
    if img.dtype != np.uint8:
        raise ValueError(f"images must be 8-bit, got {img.dtype}")
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError(f"OpenCV cannot JPEG-encode an image of shape {img.shape}")
    return rr.EncodedImage(contents=buf.tobytes(), media_type="image/jpeg")


def pairs_blueprint() -> Any:
    """reconstruct (pairs): the 3-D view of the pair beside its two images."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="pair in 3-D"),
            rrb.Vertical(
                rrb.Spatial2DView(origin="world/cam1/image", name="image 1"),
                rrb.Spatial2DView(origin="world/cam2/image", name="image 2 (matches)"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def sequence_blueprint() -> Any:
    """reconstruct (sequence): the model and trajectory beside the current frame."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="model"),
            rrb.Spatial2DView(origin="world/camera/image", name="frame"),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def flight_blueprint() -> Any:
    """fly: the world and the flight beside the camera and the controller's signals."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="flight"),
            rrb.Vertical(
                rrb.Spatial2DView(origin="camera", name="camera"),
                rrb.TimeSeriesView(origin="commands", name="heading command, d"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )
