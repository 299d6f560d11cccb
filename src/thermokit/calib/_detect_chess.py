"""Heated checkerboards (``chess``): ``findChessboardCornersSB`` first, the classic detector
with ``cornerSubPix`` as the fallback.

Thermal checkerboards are small in the frame and blurred: the sector-based detector
(``CALIB_CB_EXHAUSTIVE | CALIB_CB_ACCURACY``) localises corners from the whole local
pattern and copes best; the classic quad detector needs its corners refined by
``cornerSubPix`` with a window scaled to the square size in the image.
"""

from __future__ import annotations

import cv2
import numpy as np

from thermokit.boards import BoardSpec

_SB_FLAGS = cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
_CLASSIC_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)


def _min_spacing(uv: np.ndarray, cols: int, rows: int) -> float:
    grid = uv.reshape(rows, cols, 2)
    d = [np.linalg.norm(np.diff(grid, axis=a), axis=2).min() for a in (0, 1) if grid.shape[a] > 1]
    return float(min(d))


def refine_corners(u8: np.ndarray, uv: np.ndarray, board: BoardSpec) -> np.ndarray:
    """``cv2.cornerSubPix`` with a window of ~40 % of the smallest square in the image.

    Parameters
    ----------
    u8 : (H, W) uint8
    uv : (N, 2) float64 approximate corners, pixels.

    Returns
    -------
    (N, 2) float64 refined corners.
    """
    cols, rows = board.pattern_size
    half = int(np.clip(np.floor(0.4 * _min_spacing(uv, cols, rows)), 2, 11))
    pts = uv.astype(np.float32).reshape(-1, 1, 2).copy()
    cv2.cornerSubPix(u8, pts, (half, half), (-1, -1), _SUBPIX_CRITERIA)
    return pts.reshape(-1, 2).astype(np.float64)


def find_chessboard(u8: np.ndarray, board: BoardSpec) -> tuple[np.ndarray, str] | None:
    """Find the inner corners of a checkerboard in an 8-bit image.

    Returns
    -------
    ((N, 2) float64 corner pixels in the detector's order, ``"sb"`` or ``"classic"``) or None.
    """
    size = board.pattern_size
    try:
        found, corners = cv2.findChessboardCornersSB(u8, size, flags=_SB_FLAGS)
    except cv2.error:
        found, corners = False, None
    if found and corners is not None and len(corners) == board.n_points:
        return corners.reshape(-1, 2).astype(np.float64), "sb"
    try:
        found, corners = cv2.findChessboardCorners(u8, size, flags=_CLASSIC_FLAGS)
    except cv2.error:
        found, corners = False, None
    if found and corners is not None and len(corners) == board.n_points:
        uv = corners.reshape(-1, 2).astype(np.float64)
        return refine_corners(u8, uv, board), "classic"
    return None
