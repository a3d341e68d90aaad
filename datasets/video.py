"""A video file as a scene: frames decoded by OpenCV's FFmpeg backend.

Any file ``cv2.VideoCapture(path, cv2.CAP_FFMPEG)`` opens is a scene; the frames chosen by
:class:`VideoFrames` (``start``, ``end``, ``every``, in the video's frame numbers) are decoded
once and written losslessly (PNG) into a temporary folder that lives as long as the process, so
every stage reads them like a folder of images. A frame's timestamp is its presentation time,
in seconds from the start of the video. A video carries no calibration: the camera must be
given, and it must have the video's frame size.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from quadavoid import checks
from quadavoid.calib import Camera
from quadavoid.datasets.scene import DatasetError, Frame, Scene
from quadavoid.errors import OptionsError


@dataclass(frozen=True)
class VideoFrames:
    """Which frames make the scene: ``start``, ``start + every``, … before ``end``.

    Frame numbers of a video file, or positions in a folder scene's frame order.
    """

    start: int = 0  # first frame number (0-based)
    end: int | None = None  # stop before this frame number; None: the end of the video
    every: int = 1  # keep one frame in ``every``

    def __post_init__(self) -> None:
        checks.integer(self, "start", minimum=0)
        checks.integer(self, "every", minimum=1)
        if self.end is not None:
            checks.integer(self, "end", minimum=1)
            if self.end <= self.start:
                raise OptionsError("end", f"must be > start ({self.start}), got {self.end}")

    @property
    def is_default(self) -> bool:
        return self == VideoFrames()

    def keeps(self, index: int) -> bool:
        return index >= self.start and (index - self.start) % self.every == 0


_TEMP_DIRS: list[str] = []


def _cleanup() -> None:
    for d in _TEMP_DIRS:
        shutil.rmtree(d, ignore_errors=True)


atexit.register(_cleanup)


def _frames_dir() -> Path:
    d = tempfile.mkdtemp(prefix="quadavoid-video-")
    _TEMP_DIRS.append(d)
    return Path(d)


def open_video(path: Path) -> cv2.VideoCapture:
    """``path`` opened by OpenCV's FFmpeg backend, or a DatasetError saying why not."""
    if not path.is_file():
        raise DatasetError(f"video not found: {path}")
    if path.stat().st_size == 0:
        raise DatasetError(f"{path} is empty (0 bytes): not a video")
    cap = cv2.VideoCapture(os.fspath(path), cv2.CAP_FFMPEG)
    if not cap.isOpened():
        raise DatasetError(
            f"{path} is neither a scene folder nor a video OpenCV's FFmpeg backend can open"
        )
    return cap


def read_video(
    path: str | os.PathLike[str],
    camera: Camera | None,
    selection: VideoFrames | None = None,
    frames_dir: str | os.PathLike[str] | None = None,
) -> Scene:
    """The frames of the video at ``path`` chosen by ``selection``, as a scene.

    Args:
        path: a video file.
        camera: the camera that filmed it (required: a video holds no calibration).
        selection: which frames; None: all of them.
        frames_dir: where to write the decoded frames (default: a temporary folder removed
            when the process exits).
    Raises:
        DatasetError: no camera, not a video, a frame that does not decode, no frame chosen,
            frames of another size than the camera's.
    """
    p = Path(path)
    sel = selection or VideoFrames()
    if camera is None:
        raise DatasetError(f"{p} is a video: give its camera (the camera option, a camera file)")
    cap = open_video(p)
    out = Path(frames_dir) if frames_dir is not None else _frames_dir()
    out.mkdir(parents=True, exist_ok=True)
    fps = cap.get(cv2.CAP_PROP_FPS)
    frames: list[Frame] = []
    index = 0
    try:
        while sel.end is None or index < sel.end:
            if not cap.grab():
                break
            if sel.keeps(index):
                ok, img = cap.retrieve()
                if not ok or img is None or img.size == 0:
                    raise DatasetError(f"{p}: frame {index} does not decode")
                msec = cap.get(cv2.CAP_PROP_POS_MSEC)
                t = msec / 1000.0 if np.isfinite(msec) and msec >= 0 else None
                if t is None and fps > 0:
                    t = index / fps
                if (img.shape[1], img.shape[0]) != camera.image_size:
                    raise DatasetError(
                        f"{p}: frames are {img.shape[1]}x{img.shape[0]} but the camera is "
                        f"{camera.width}x{camera.height}"
                    )
                name = f"frame_{index:06d}.png"
                if not cv2.imwrite(os.fspath(out / name), img, [cv2.IMWRITE_PNG_COMPRESSION, 1]):
                    raise DatasetError(f"cannot write the decoded frame {out / name}")
                frames.append(Frame(name, out / name, t))
            index += 1
    except cv2.error as exc:
        raise DatasetError(f"{p}: frame {index} does not decode: {exc.err}") from exc
    finally:
        cap.release()
    if index == 0:
        raise DatasetError(f"{p}: no frame decodes (an empty, truncated or corrupt video)")
    if not frames:
        raise DatasetError(
            f"{p} has {index} frames; start {sel.start}, end {sel.end}, every {sel.every} "
            "chose none"
        )
    return Scene(
        p,
        "video",
        camera,
        tuple(frames),
        metric=False,
        provenance={
            "source": "video",
            "video": str(p),
            "fps": float(fps) if np.isfinite(fps) and fps > 0 else None,
            "start": sel.start,
            "end": sel.end,
            "every": sel.every,
        },
    )
