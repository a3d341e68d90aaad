"""Chessboard geometry and corner detection."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from quadavoid.errors import OptionsError


@dataclass(frozen=True)
class Board:
    """A planar chessboard target.

    ``cols`` × ``rows`` count *inner* corners (OpenCV's ``patternSize``), so a board of
    10 × 7 squares is ``Board(9, 6, ...)``.
    """

    cols: int  # inner corners along the board's x axis
    rows: int  # inner corners along the board's y axis
    square: float  # side of one square, metres (sets the unit of the extrinsics only)

    def __post_init__(self) -> None:
        for name in ("cols", "rows"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise OptionsError(
                    name, f"must be an integer count of inner corners, got {value!r}"
                )
        if self.cols < 2 or self.rows < 2:
            raise OptionsError(
                "cols" if self.cols < 2 else "rows",
                f"must be >= 2 (a board needs at least 2x2 inner corners), got "
                f"{self.cols}x{self.rows}",
            )
        if self.cols == self.rows:
            # A square grid has a 90° ambiguity: corner order can rotate between views.
            raise OptionsError(
                "rows", f"must differ from cols: a {self.cols}x{self.rows} board is symmetric"
            )
        if isinstance(self.square, bool) or not isinstance(self.square, int | float):
            raise OptionsError("square", f"must be a number of metres, got {self.square!r}")
        if not (np.isfinite(self.square) and self.square > 0):
            raise OptionsError("square", f"must be a positive number of metres, got {self.square}")

    @property
    def pattern_size(self) -> tuple[int, int]:
        return (self.cols, self.rows)

    @property
    def num_corners(self) -> int:
        return self.cols * self.rows

    def object_points(self) -> np.ndarray:
        """(cols·rows, 3) float64 corner positions in the board frame (z = 0), row-major as
        OpenCV orders detected corners: x varies fastest."""
        grid = np.mgrid[0 : self.cols, 0 : self.rows].T.reshape(-1, 2)
        return np.column_stack([grid * self.square, np.zeros(len(grid))])

    def to_dict(self) -> dict[str, float | int]:
        return {"cols": self.cols, "rows": self.rows, "square_m": self.square}


_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01)


def find_corners(gray: np.ndarray, board: Board) -> tuple[np.ndarray | None, str]:
    """Detect the inner corners of ``board`` in an 8-bit grayscale image.

    The classic detector plus an 11×11 ``cornerSubPix`` refinement comes first: it is what
    OpenCV's calibration sample uses (our reference), and on OpenCV's sample boards it finds
    every view where the sector-based ``findChessboardCornersSB`` misses two. SB is the fallback
    for views the classic detector cannot find (blur, low contrast).

    Returns:
        ((cols·rows, 2) float64 corners or None, the detector that found them or why none did).
    """
    if gray.ndim != 2 or gray.dtype != np.uint8:
        raise ValueError(f"expected an 8-bit grayscale image, got {gray.dtype} {gray.shape}")
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(gray, board.pattern_size, flags=flags)
    if found:
        corners = cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1), _SUBPIX_CRITERIA)
        return corners.reshape(-1, 2).astype(np.float64), "classic"
    sb_flags = cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
    found, corners = cv2.findChessboardCornersSB(gray, board.pattern_size, flags=sb_flags)
    if found:
        return corners.reshape(-1, 2).astype(np.float64), "sb"
    return None, "no board found"
