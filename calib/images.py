"""Reading image files: the one suffix list and the one decoder every package uses.

OpenCV decodes a truncated JPEG without complaint (libjpeg only prints "Premature end of JPEG
file" and fills the rest with grey), which would let a damaged calibration view or scene frame
through as a half-grey image. A JPEG must therefore end with its end-of-image marker (JPEG
standard ITU-T T.81, marker EOI = FF D9); PNG, TIFF and the others fail to decode on their own
when truncated or when a chunk's CRC is wrong.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from quadavoid.errors import InputError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".webp")

_JPEG_SUFFIXES = (".jpg", ".jpeg")
_JPEG_EOI = b"\xff\xd9"
# Some cameras append a few kilobytes after the EOI marker (padding, maker data); look for it
# in the file's tail rather than in its last two bytes only.
_JPEG_TAIL_BYTES = 4096


class ImageError(InputError):
    """An image file is missing, cannot be decoded, or is truncated."""


def is_image_file(path: Path) -> bool:
    """True for a file whose suffix is one of :data:`IMAGE_SUFFIXES` (any case)."""
    return path.suffix.lower() in IMAGE_SUFFIXES


def images_in(folder: Path) -> list[Path]:
    """The image files directly inside ``folder``, sorted by name."""
    return sorted(p for p in folder.iterdir() if p.is_file() and is_image_file(p))


def _jpeg_is_complete(path: Path) -> bool:
    with path.open("rb") as f:
        f.seek(0, os.SEEK_END)
        size = f.tell()
        f.seek(max(0, size - _JPEG_TAIL_BYTES))
        return _JPEG_EOI in f.read()


def read_image(path: str | os.PathLike[str], *, color: bool = False) -> np.ndarray:
    """An image file as 8-bit grayscale (H, W), or BGR (H, W, 3) with ``color``.

    Raises:
        ImageError: the file is missing, does not decode, or is a truncated JPEG; the message
            names the file.
    """
    p = Path(path)
    if not p.is_file():
        raise ImageError(f"{p} is missing")
    img = cv2.imread(os.fspath(p), cv2.IMREAD_COLOR if color else cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise ImageError(f"{p} does not decode as an image")
    if p.suffix.lower() in _JPEG_SUFFIXES and not _jpeg_is_complete(p):
        raise ImageError(f"{p} is truncated (no JPEG end-of-image marker)")
    return img
