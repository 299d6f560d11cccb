"""Circle and light-bulb grids (``acircles``, ``circles``) on thermal images.

``cv2.findCirclesGrid`` with a blob detector tuned for thermal frames: area limits relative
to the image size (a 320×240 frame has circles of a few pixels), low thresholds and fine
threshold steps (low contrast), permissive inertia and convexity (tilted, blurred circles).
The detector looks for *dark* blobs; bright (warm) circles are found on the inverted
preprocessing. When the blob detector fails, the frame is binarised with
``cv2.adaptiveThreshold`` (local contrast of a heated board) and the blobs are searched
again. Blob centres are then refined by a background-subtracted intensity centroid on the
original (16-bit or °C) frame, which is several times more precise than the blob detector's
threshold-contour centres.
"""

from __future__ import annotations

import cv2
import numpy as np

from thermokit.boards import BoardSpec

_CENTROID_ITERATIONS = 3
_SMOOTH_SIGMA_PX = 0.8  # pre-blur: suppresses noise blobs in low-contrast frames
_MAX_CANDIDATES_FACTOR = 8


def blob_detector(resolution_wh: tuple[int, int], *, binary: bool = False) -> cv2.Feature2D:
    """A ``cv2.SimpleBlobDetector`` for dark blobs on thermal frames of this size.

    Parameters
    ----------
    resolution_wh : (width, height) of the 8-bit image the detector will see, pixels.
    binary : tune for a binarised (0 / 255) image instead of a grey one.
    """
    w, h = resolution_wh
    area = float(w * h)
    p = cv2.SimpleBlobDetector_Params()
    # low thresholds, fine steps; a blob must persist over several of them (noise does not)
    p.minThreshold = 10.0 if not binary else 100.0
    p.maxThreshold = 245.0 if not binary else 156.0
    p.thresholdStep = 7.0 if not binary else 50.0
    p.minRepeatability = 4 if not binary else 1
    p.minDistBetweenBlobs = max(1.5, 0.006 * max(w, h))
    p.filterByColor = True
    p.blobColor = 0
    p.filterByArea = True
    p.minArea = max(4.0, 4e-5 * area)
    p.maxArea = 0.02 * area
    p.filterByCircularity = False
    p.filterByInertia = True
    p.minInertiaRatio = 0.05
    p.filterByConvexity = True
    p.minConvexity = 0.75
    return cv2.SimpleBlobDetector_create(p)


def _grid_flags(board: BoardSpec) -> int:
    return cv2.CALIB_CB_ASYMMETRIC_GRID if board.kind == "acircles" else cv2.CALIB_CB_SYMMETRIC_GRID


def grid_from_candidates(
    points: np.ndarray, pattern_size: tuple[int, int], flags: int
) -> np.ndarray | None:
    """Order candidate points into a grid with ``cv2.findCirclesGrid`` (no blob detector).

    Parameters
    ----------
    points : (M, 2) float64 candidate centres, pixels (clutter allowed).
    pattern_size : (points per row, rows).
    flags : ``CALIB_CB_SYMMETRIC_GRID`` or ``CALIB_CB_ASYMMETRIC_GRID``; the plain grid
        finder is tried first, then ``CALIB_CB_CLUSTERING`` (robust to strong perspective).

    Returns
    -------
    (cols·rows, 2) float64 in OpenCV's grid order, or None.
    """
    n = pattern_size[0] * pattern_size[1]
    if len(points) < n or len(points) > _MAX_CANDIDATES_FACTOR * n + 50:
        return None  # too few, or so much clutter that the grid finder would take forever
    cand = np.ascontiguousarray(points, dtype=np.float32).reshape(-1, 1, 2)
    params = cv2.CirclesGridFinderParameters()
    for extra in (0, cv2.CALIB_CB_CLUSTERING):
        try:
            found, grid = cv2.findCirclesGrid(cand, pattern_size, flags | extra, None, params)
        except cv2.error:
            continue
        if found and grid is not None and len(grid) == n:
            return grid.reshape(-1, 2).astype(np.float64)
    return None


def _adaptive(u8: np.ndarray) -> np.ndarray:
    """Binarise by local contrast: dark blobs stay 0, their surroundings become 255."""
    block = max(11, (min(u8.shape) // 8) | 1)
    return cv2.adaptiveThreshold(
        u8, 255, cv2.ADAPTIVE_THRESH_GAUSSIAN_C, cv2.THRESH_BINARY, block, -2
    )


def find_circle_grid(u8: np.ndarray, board: BoardSpec) -> tuple[np.ndarray, str] | None:
    """Find the board's dark circles in an 8-bit image.

    Parameters
    ----------
    u8 : (H, W) uint8, circles dark.
    board : an ``acircles`` or ``circles`` board.

    Returns
    -------
    ((N, 2) float64 pixel centres in OpenCV's order, method name) or None.
        Method ``"blobs"`` or ``"adaptive-threshold"``.
    """
    h, w = u8.shape
    smooth = cv2.GaussianBlur(u8, (0, 0), _SMOOTH_SIGMA_PX)
    for image, binary, method in ((smooth, False, "blobs"), (None, True, "adaptive-threshold")):
        if image is None:
            image = _adaptive(smooth)
        keypoints = blob_detector((w, h), binary=binary).detect(image)
        pts = np.array([k.pt for k in keypoints], dtype=np.float64).reshape(-1, 2)
        grid = grid_from_candidates(pts, board.pattern_size, _grid_flags(board))
        if grid is not None:
            return grid, method
    return None


def _nn_distance(uv: np.ndarray) -> np.ndarray:
    d = np.linalg.norm(uv[:, None, :] - uv[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    return d.min(axis=1)


def refine_centres(
    image: np.ndarray, uv: np.ndarray, board: BoardSpec, *, bright: bool
) -> np.ndarray:
    """Background-subtracted intensity centroids of the circles around ``uv``.

    Parameters
    ----------
    image : (H, W) the original frame (any dtype; used as float).
    uv : (N, 2) float64 approximate centres, pixels.
    board : the circle board (gives the circle diameter relative to the spacing).
    bright : the circles are brighter (warmer) than the board.

    Returns
    -------
    (N, 2) float64 refined centres (a point keeps its input position when its window leaves
    the image or holds no contrast).
    """
    img = np.asarray(image, dtype=np.float64)
    h, w = img.shape
    nn_pitch = np.sqrt(2.0) if board.kind == "acircles" else 1.0
    nn = _nn_distance(uv)
    radius = nn * (board.feature_diameter_m / 2) / (nn_pitch * board.pitch_m)
    out = uv.copy()
    sign = 1.0 if bright else -1.0
    for k in range(len(uv)):
        r = radius[k]
        r_in = r + max(1.0, 0.3 * r)
        r_out = min(r_in + 1.5 + 0.4 * r, nn[k] - r - 0.5)
        if r_out <= r_in + 0.5:
            continue
        c = out[k].copy()
        for _ in range(_CENTROID_ITERATIONS):
            x0, x1 = int(np.floor(c[0] - r_out)), int(np.ceil(c[0] + r_out)) + 1
            y0, y1 = int(np.floor(c[1] - r_out)), int(np.ceil(c[1] + r_out)) + 1
            if x0 < 0 or y0 < 0 or x1 > w or y1 > h:
                break
            patch = img[y0:y1, x0:x1]
            yy, xx = np.mgrid[y0:y1, x0:x1]
            d = np.hypot(xx - c[0], yy - c[1])
            ring = (d >= r_in) & (d <= r_out)
            disk = d < r_in
            if ring.sum() < 4 or disk.sum() < 3:
                break
            weight = np.clip(sign * (patch[disk] - np.median(patch[ring])), 0.0, None)
            total = weight.sum()
            if total <= 0:
                break
            new = np.array([(weight * xx[disk]).sum(), (weight * yy[disk]).sum()]) / total
            if np.linalg.norm(new - uv[k]) > 0.5 * r + 1.0:
                break  # wandered off: keep the previous estimate
            moved = np.linalg.norm(new - c)
            c = new
            if moved < 1e-3:
                break
        out[k] = c
    return out
