"""Heated checkerboards (``chess``).

``findChessboardCornersSB`` on an upsampled frame, the classic detector with ``cornerSubPix``
as the fallback, then saddle-point refinement.

A 320×240 thermal frame shows the squares only 3–8 px wide, and blurred: the sector-based
detector needs the frame upsampled (×3 for 320-px frames, so that a square spans ≥ 10 px;
``CALIB_CB_ACCURACY`` refines the corners on a further internal upsampling) and must not
equalise the histogram (``CALIB_CB_NORMALIZE_IMAGE`` flattens a board that covers a few
percent of the frame). The classic quad detector is tried on a ×2 frame when the sector
detector fails; its corners are refined by ``cornerSubPix`` with a window scaled to the
square size. Both detectors' corners are finally refined as saddle points of the original
frame (:func:`refine_saddles`); frames without enough strong saddles skip the detectors
(:func:`strong_saddles`). On squares of ~2–3 px a detector or the refinement sometimes puts
one corner on the wrong feature; up to three such corners per view are replaced by a
measurement that agrees with their neighbours (:func:`repair_isolated_corners`).

The detectors' cost grows with the image area (the sector detector at full accuracy takes
~0.2 s on a whole ×3 frame, and most frames of a calibration recording show no whole board),
so they first see only the frame around each crowd of strong saddles that could hold the
board's corners (:func:`saddle_regions`). The sector detector's success depends on the
context a crop leaves it, so the whole frame is searched last, without
``CALIB_CB_ACCURACY`` (4× cheaper; the corners are refined as saddles either way).
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from thermokit.boards import BoardSpec
from thermokit.calib._validate import GridRejected

_SB_FLAGS = cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
#: the whole-frame fallback: ``CALIB_CB_ACCURACY`` searches a further ×2 image (4× the time)
_SB_FAST_FLAGS = cv2.CALIB_CB_EXHAUSTIVE
_CLASSIC_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH
_UPSAMPLED_WIDTH_PX = 900
SADDLE_NOISE_FACTOR = 10.0
_SADDLE_ITERATIONS = 8
_SADDLE_WINDOW_REL = 0.25  # fit window half-size / corner spacing
#: :func:`repair_isolated_corners`: at most this many corners per view, each farther than
#: this many pixels and this many times the median from its neighbours' prediction.
_REPAIR_MAX = 3
_REPAIR_MIN_PX = 0.5
_REPAIR_REL = 4.0
_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
#: Strong saddles closer than this fraction of the frame's larger side belong to one crowd
#: (neighbouring inner corners are a square apart: 3–30 px on a 320-px frame).
_SADDLE_LINK_REL = 0.1
#: A crowd's region extends this many times its median saddle spacing beyond its saddles
#: (the board's outer squares and the detectors' filter support), and at least
#: :data:`_REGION_MARGIN_MIN_PX`.
_REGION_MARGIN_SPACINGS = 3.0
_REGION_MARGIN_MIN_PX = 16


def _upsampling(width: int) -> int:
    return int(np.clip(math.ceil(_UPSAMPLED_WIDTH_PX / width), 1, 3))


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


def _x_junction(img: np.ndarray, p: np.ndarray, e1: np.ndarray, e2: np.ndarray) -> bool:
    """Whether pixel ``p`` looks like a checkerboard X-junction with local axes e1, e2.

    Diagonally opposite quadrants alike, neighbouring quadrants different.
    """
    offsets = ((-1, -1), (1, -1), (1, 1), (-1, 1))
    pts = np.array([p + 0.3 * (a * e1 + b * e2) for a, b in offsets], dtype=np.float32)
    h, w = img.shape
    if np.any(pts < 0) or np.any(pts[:, 0] > w - 1) or np.any(pts[:, 1] > h - 1):
        return False
    q = cv2.remap(img, pts.reshape(1, -1, 2), None, cv2.INTER_LINEAR).ravel().astype(float)
    alternate = abs((q[0] + q[2]) - (q[1] + q[3])) / 2
    mismatch = (abs(q[0] - q[2]) + abs(q[1] - q[3])) / 2
    return alternate - mismatch > 0.25 * max(float(q.max() - q.min()), 1.0)


def chessboard_continues(u8: np.ndarray, corners: np.ndarray, board: BoardSpec) -> str | None:
    """Whether the checkerboard has more inner corners than the spec.

    See :func:`thermokit.calib._validate.lattice_continues`: one step beyond each side of the
    corner grid there are X-junctions on a larger board, the plain margin on the right one; and
    a grid at twice the pitch has X-junctions half-way between its corners.
    """
    cols, rows = board.pattern_size
    grid = corners.reshape(rows, cols, 2)
    img = u8
    sides = []
    if cols >= 2:
        sides.append(("left", 2 * grid[:, 0] - grid[:, 1], grid[:, 1] - grid[:, 0]))
        sides.append(("right", 2 * grid[:, -1] - grid[:, -2], grid[:, -1] - grid[:, -2]))
    if rows >= 2:
        sides.append(("top", 2 * grid[0] - grid[1], grid[1] - grid[0]))
        sides.append(("bottom", 2 * grid[-1] - grid[-2], grid[-1] - grid[-2]))
    # a grid at twice the pitch (every other corner) is regular too: its edge midpoints are
    # X-junctions, those of the right grid lie on a square's edge
    if cols >= 2 and rows >= 2:
        row_step = np.gradient(grid, axis=0)
        mids = (grid[:, 1:] + grid[:, :-1]) / 2
        steps = grid[:, 1:] - grid[:, :-1]
        others = (row_step[:, 1:] + row_step[:, :-1]) / 2
        junctions = sum(
            _x_junction(img, m, e1, e2)
            for m, e1, e2 in zip(
                mids.reshape(-1, 2),
                steps.reshape(-1, 2) / 2,
                others.reshape(-1, 2) / 2,
                strict=True,
            )
        )
        if junctions > 0.5 * mids.shape[0] * mids.shape[1]:
            return (
                "the corner grid skips every other corner (a grid at twice the pitch): the "
                "board has more inner corners than the spec — check cols×rows in --board"
            )
    for side, predicted, step in sides:
        n = len(predicted)
        other = np.gradient(predicted, axis=0) if n > 1 else step[:, ::-1] * [1, -1]
        hits = sum(_x_junction(img, predicted[k], step[k], other[k]) for k in range(n))
        if hits >= max(2, int(np.ceil(0.6 * n))):
            return (
                f"the checkerboard continues beyond the {side} edge ({hits} of {n} further "
                "corners found): the board is larger than the spec — check cols×rows (inner "
                "corners) in --board"
            )
    return None


def _refined(image: np.ndarray, uv: np.ndarray, board: BoardSpec) -> np.ndarray:
    half = max(1.0, _SADDLE_WINDOW_REL * _min_spacing(uv, *board.pattern_size))
    return repair_isolated_corners(image, uv, refine_saddles(image, uv, half), board, half)


@functools.lru_cache(maxsize=16)
def _prediction_weights(rows: int, cols: int) -> np.ndarray:
    """(N, N) weights: row k predicts corner k (row-major grid) from its 5 × 5 neighbourhood.

    Row k gives the value at k of the least-squares quadratic map from grid to image
    coordinates fitted to the other corners of the neighbourhood, without k. A row of NaN: too
    few neighbours pin the quadratic.
    """
    n = rows * cols
    weights = np.full((n, n), np.nan)
    for i in range(rows):
        for j in range(cols):
            near_i = np.arange(max(0, i - 2), min(rows, i + 3))
            near_j = np.arange(max(0, j - 2), min(cols, j + 3))
            ii, jj = np.meshgrid(near_i, near_j, indexing="ij")
            keep = ~((ii == i) & (jj == j))
            a, b = (ii[keep] - i).astype(float), (jj[keep] - j).astype(float)
            if len(a) < 8 or np.ptp(a) < 2 or np.ptp(b) < 2:
                continue
            design = np.stack([np.ones_like(a), a, b, a * a, a * b, b * b], axis=1)
            row = np.zeros(n)
            row[ii[keep] * cols + jj[keep]] = np.linalg.pinv(design)[0]
            weights[i * cols + j] = row
    weights.setflags(write=False)
    return weights


def repair_isolated_corners(
    image: np.ndarray, detected: np.ndarray, refined: np.ndarray, board: BoardSpec,
    half_window_px: float,
) -> np.ndarray:  # fmt: skip
    """Fix up to :data:`_REPAIR_MAX` corners that disagree with their neighbours.

    On squares of ~2 px a detector sometimes puts one corner on the wrong image feature, or
    the saddle refinement pulls one to a neighbour's structure; one such corner makes the
    whole view fail validation. Each corner is compared with its prediction from the
    corners around it (:func:`_prediction_weights`); the worst one, when farther than
    :data:`_REPAIR_MIN_PX` and :data:`_REPAIR_REL` × the median disagreement, is replaced by
    the *measured* candidate nearest the prediction — the detector's own corner, or a saddle
    refined from the prediction — if that candidate agrees with it. Nothing is invented: a
    corner without an agreeing measurement is left, and validation judges the view.

    Parameters
    ----------
    image : the frame the corners were refined on.
    detected : (N, 2) the detector's corners; refined : (N, 2) the same after
        :func:`refine_saddles` (both in the detector's row-major order).
    half_window_px : the saddle fit's half window used for ``refined``.

    Returns
    -------
    (N, 2) float64 corners.
    """
    cols, rows = board.pattern_size
    if rows < 3 or cols < 3:
        return refined
    weights = _prediction_weights(rows, cols)
    out = np.array(refined, dtype=np.float64)
    fixed: set[int] = set()
    for _ in range(_REPAIR_MAX):
        pred = weights @ out
        miss = np.linalg.norm(out - pred, axis=1)
        if not np.isfinite(miss).any():
            break
        limit = max(_REPAIR_MIN_PX, _REPAIR_REL * float(np.nanmedian(miss)))
        k = int(np.nanargmax(miss))
        if miss[k] <= limit or k in fixed:
            break
        resaddled = refine_saddles(image, pred[k][None], half_window_px)[0]
        candidates = [detected[k]] + ([resaddled] if np.any(resaddled != pred[k]) else [])
        best = min(candidates, key=lambda c: float(np.linalg.norm(c - pred[k])))
        if np.linalg.norm(best - pred[k]) > limit:
            break
        out[k] = best
        fixed.add(k)
    return out


def _check_size(u8: np.ndarray, uv: np.ndarray, board: BoardSpec) -> None:
    reason = chessboard_continues(u8, uv, board)
    if reason is not None:
        raise GridRejected(reason)


def refine_saddles(image: np.ndarray, uv: np.ndarray, half_window_px: float) -> np.ndarray:
    """Sub-pixel X-junctions as stationary points of the image (see the module docstring).

    An X-junction of two straight edges is point-symmetric about the junction, and a
    symmetric blur keeps it so: the junction is a stationary (saddle) point of the frame.
    A quadratic surface is fitted to a window sampled *symmetrically* around the current
    estimate (bilinear samples every 0.5 px), the estimate moves to the surface's stationary
    point, and that repeats until it stops moving. Unlike ``cornerSubPix`` on squares of a
    few pixels, this is not pulled by the next corners or by the blur.

    Parameters
    ----------
    image : (H, W) the original frame (any dtype; used as float32).
    uv : (N, 2) float64 approximate corners, pixels.
    half_window_px : half the side of the fit window, pixels (≈ ¼ of the corner spacing).

    Returns
    -------
    (N, 2) float64 refined corners (a corner whose fit is not a saddle, or that moves by more
    than 1 px, keeps its input position).
    """
    img = np.asarray(image, dtype=np.float32)
    # samples every 0.5 px, symmetric about the estimate (an off-centre window moves the
    # stationary point of the fitted quadratic: a half-window of 3.22 px sampled from
    # −3.22 to +2.78 put the corners 0.05–0.1 px up and left)
    n = max(1, round(2 * half_window_px))
    grid = 0.5 * np.arange(-n, n + 1)
    dx, dy = (a.ravel() for a in np.meshgrid(grid, grid))
    design = np.stack([np.ones_like(dx), dx, dy, dx * dx, dx * dy, dy * dy], axis=1)
    pinv = np.linalg.pinv(design)
    out = uv.copy()
    for k, start in enumerate(uv):
        c = start.copy()
        for _ in range(_SADDLE_ITERATIONS):
            pts = np.stack([c[0] + dx, c[1] + dy], axis=1).astype(np.float32).reshape(1, -1, 2)
            values = cv2.remap(img, pts, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            coef = pinv @ values.ravel().astype(np.float64)
            hess = np.array([[2 * coef[3], coef[4]], [coef[4], 2 * coef[5]]])
            if np.linalg.det(hess) >= 0:  # not a saddle
                break
            step = -np.linalg.solve(hess, coef[1:3])
            if np.linalg.norm(step) > half_window_px:
                break
            c = c + step
            if np.linalg.norm(step) < 1e-3:
                break
        if np.linalg.norm(c - start) < 1.0:
            out[k] = c
    return out


def _saddle_points(image: np.ndarray) -> np.ndarray:
    """(M, 2) int (u, v) of the strong saddles counted by :func:`strong_saddles`."""
    f = np.asarray(image, dtype=np.float32)
    noise = 1.4826 * float(np.median(np.abs(np.diff(f, axis=1)))) / np.sqrt(2.0)
    g = cv2.GaussianBlur(f, (0, 0), 0.8)
    ixx = cv2.Sobel(g, cv2.CV_32F, 2, 0, ksize=3)
    iyy = cv2.Sobel(g, cv2.CV_32F, 0, 2, ksize=3)
    ixy = cv2.Sobel(g, cv2.CV_32F, 1, 1, ksize=3)
    strength = ixy * ixy - ixx * iyy
    peaks = strength == cv2.dilate(strength, np.ones((3, 3), np.uint8))
    rows, cols = np.nonzero(peaks & (strength > (SADDLE_NOISE_FACTOR * max(noise, 1e-6)) ** 2))
    return np.stack([cols, rows], axis=1)


def strong_saddles(image: np.ndarray) -> int:
    """Number of saddle points (X-junction candidates) well above the sensor noise.

    ``−det(Hessian)`` of the lightly smoothed frame, local maxima above
    ``(SADDLE_NOISE_FACTOR · σ_noise)²`` with σ_noise from the median absolute difference of
    neighbouring pixels. A checkerboard's inner corners are such saddles; a room is not.
    Costs ~2 ms on 320×240 — the gate that spares the (slow) detectors frames without a board.
    """
    return len(_saddle_points(image))


def saddle_regions(image: np.ndarray, min_saddles: int) -> list[tuple[int, int, int, int]]:
    """Where a checkerboard can be: the regions around crowds of strong saddles.

    The strong saddles (:func:`strong_saddles`) are linked when closer than
    :data:`_SADDLE_LINK_REL` × the frame's larger side; every connected crowd of at least
    ``min_saddles`` gives a region: its saddles' bounding box grown by
    :data:`_REGION_MARGIN_SPACINGS` × their median nearest-neighbour distance (at least
    :data:`_REGION_MARGIN_MIN_PX`), clipped to the frame. A board's inner corners are one
    crowd, so a board with ``min_saddles`` strong corners lies inside one region.

    Parameters
    ----------
    image : (H, W) the original frame (any dtype).
    min_saddles : smallest crowd worth searching.

    Returns
    -------
    list of (x0, y0, x1, y1) int pixel bounds (exclusive ends), largest crowd first.
    """
    return _crowd_regions(_saddle_points(image), image.shape[:2], min_saddles)


def _crowd_regions(
    pts: np.ndarray, shape_hw: tuple[int, ...], min_saddles: int
) -> list[tuple[int, int, int, int]]:
    """:func:`saddle_regions` from the strong saddles ``pts`` (M, 2) of a frame.

    The frame's shape is ``shape_hw``.
    """
    if len(pts) < max(min_saddles, 1):
        return []
    h, w = shape_hw[:2]
    xy = pts.astype(np.float64)
    tree = cKDTree(xy)
    pairs = tree.query_pairs(_SADDLE_LINK_REL * max(w, h), output_type="ndarray")
    m = len(xy)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(m, m))
    _, label = connected_components(graph, directed=False)
    sizes = np.bincount(label)
    nn = tree.query(xy, k=2)[0][:, 1] if m > 1 else np.zeros(1)
    regions = []
    for k in np.argsort(-sizes, kind="stable"):
        if sizes[k] < min_saddles:
            break
        own = label == k
        margin = max(_REGION_MARGIN_MIN_PX, _REGION_MARGIN_SPACINGS * float(np.median(nn[own])))
        lo = np.floor(xy[own].min(axis=0) - margin).astype(int)
        hi = np.ceil(xy[own].max(axis=0) + margin).astype(int) + 1
        regions.append(
            (max(int(lo[0]), 0), max(int(lo[1]), 0), min(int(hi[0]), w), min(int(hi[1]), h))
        )
    return regions


def chessboard_regions(
    image: np.ndarray, board: BoardSpec
) -> list[tuple[int, int, int, int]] | None:
    """Where :func:`find_chessboard` searches a frame first, or None.

    The :func:`saddle_regions` for half the board's corners, or None when the frame has too few
    strong saddles for the board (:func:`strong_saddles`). Depends on the original frame only,
    not its preprocessing.
    """
    pts = _saddle_points(image)
    if len(pts) < 0.5 * board.n_points:
        return None
    return _crowd_regions(pts, image.shape, int(np.ceil(0.5 * board.n_points)))


def find_chessboard(
    u8: np.ndarray,
    board: BoardSpec,
    image: np.ndarray | None = None,
    *,
    whole_frame: bool = True,
    regions: list[tuple[int, int, int, int]] | None = None,
) -> tuple[np.ndarray, str] | None:
    """Find the inner corners of a checkerboard.

    Parameters
    ----------
    u8 : (H, W) uint8 preprocessed frame.
    board : a ``chess`` board (``cols × rows`` inner corners).
    image : the original frame. When given, frames with fewer than half the board's corners
        as strong saddles (:func:`strong_saddles`) are skipped, and the detectors first search
        the region around each crowd of strong saddles (:func:`saddle_regions`) — the
        sector detector at full accuracy, then the classic one — and only then the whole
        frame with the sector detector without ``CALIB_CB_ACCURACY`` (a crop can cut the
        context the sector detector needs; its corners are refined as saddles anyway).
        Without ``image`` both detectors search the whole frame at full accuracy.
    whole_frame : with ``image``, end with the whole-frame search (a frame's other
        preprocessings need not repeat it: the sector detector sees the whole frame's
        context either way).
    regions : :func:`chessboard_regions` of ``image`` when already computed (a frame's
        preprocessings share them).

    Returns
    -------
    ((N, 2) float64 corner pixels in the detector's order, ``"sb"`` or ``"classic"``) or None.
    """
    h, w = u8.shape
    whole = (0, 0, w, h)
    if image is None:
        return _find_in_region(u8, board, None, whole, _SB_FLAGS, classic=True)
    if regions is None:
        regions = chessboard_regions(image, board)
    if regions is None:  # too few strong saddles
        return None
    for region in regions:
        found = _find_in_region(u8, board, image, region, _SB_FLAGS, classic=True)
        if found is not None:
            return found
    if not whole_frame or regions == [whole]:
        return None
    return _find_in_region(u8, board, image, whole, _SB_FAST_FLAGS, classic=False)


def _find_in_region(
    u8: np.ndarray,
    board: BoardSpec,
    image: np.ndarray | None,
    region: tuple[int, int, int, int],
    sb_flags: int,
    *,
    classic: bool,
) -> tuple[np.ndarray, str] | None:
    """Run the sector detector (``sb_flags``), then the classic one when ``classic``.

    On the part ``region`` = (x0, y0, x1, y1) of the frame; corners in frame pixels.
    """
    size = board.pattern_size
    x0, y0, x1, y1 = region
    crop = np.ascontiguousarray(u8[y0:y1, x0:x1])
    offset = np.array([x0, y0], dtype=np.float64)
    h, w = crop.shape
    s = _upsampling(u8.shape[1])
    big = cv2.resize(crop, (w * s, h * s), interpolation=cv2.INTER_CUBIC) if s > 1 else crop
    try:
        ok, corners = cv2.findChessboardCornersSB(big, size, flags=sb_flags)
    except cv2.error:
        ok, corners = False, None
    if ok and corners is not None and len(corners) == board.n_points:
        uv = (corners.reshape(-1, 2).astype(np.float64) + 0.5) / s - 0.5 + offset
        _check_size(u8, uv, board)
        return _refined(u8 if image is None else image, uv, board), "sb"
    if not classic:
        return None
    s2 = min(s, 2)
    mid = cv2.resize(crop, (w * s2, h * s2), interpolation=cv2.INTER_CUBIC) if s2 > 1 else crop
    try:
        ok, corners = cv2.findChessboardCorners(mid, size, flags=_CLASSIC_FLAGS)
    except cv2.error:
        ok, corners = False, None
    if ok and corners is not None and len(corners) == board.n_points:
        uv = refine_corners(mid, corners.reshape(-1, 2).astype(np.float64), board)
        uv = (uv + 0.5) / s2 - 0.5 + offset
        _check_size(u8, uv, board)
        return _refined(u8 if image is None else image, uv, board), "classic"
    return None
