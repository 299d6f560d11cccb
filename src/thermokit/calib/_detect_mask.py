"""Mask boards (``mask``): a plate with ``cols × rows`` square holes in front of a warm (or
cold) background — the board thermal cameras see best, because the holes need no heating.

1. ``cv2.MSER_create`` finds stable bright regions (holes bright in the 8-bit image; cold
   holes are found on the inverted preprocessing).
2. Each region's convex hull must be filled, convex and fit a quadrilateral
   (``cv2.approxPolyDP``); nested MSER duplicates are merged.
3. The quadrilaterals' centres are ordered into the ``cols × rows`` hole grid by
   ``cv2.findCirclesGrid`` on the centre points (symmetric grid, no blob detector).
4. The four vertices of hole ``(a, b)`` become corners ``(2b, 2a)``, ``(2b, 2a+1)``,
   ``(2b+1, 2a+1)``, ``(2b+1, 2a)`` of the ``2·cols × 2·rows`` corner grid (row-major).
5. Sub-pixel corners: along the middle 60 % of every side the edge is located at the 50 %
   level between hole and plate (a symmetric blur does not move it), a line is fitted to
   those edge points, and each corner is the intersection of its two side lines.
"""

from __future__ import annotations

import cv2
import numpy as np

from thermokit.boards import BoardSpec
from thermokit.calib._detect_circles import grid_from_candidates

_FILL_MIN = 0.8
_MERGE_FRACTION = 0.35


def _quad(hull: np.ndarray) -> np.ndarray | None:
    """4 vertices (4, 2) of a convex hull (approxPolyDP with growing tolerance), or None."""
    perimeter = cv2.arcLength(hull, True)
    for frac in (0.02, 0.04, 0.06, 0.08, 0.1, 0.13, 0.16):
        poly = cv2.approxPolyDP(hull, frac * perimeter, True)
        if len(poly) == 4:
            return poly.reshape(4, 2).astype(np.float64)
        if len(poly) < 4:
            return None
    return None


def _candidates(u8: np.ndarray) -> list[np.ndarray]:
    """Quadrilaterals (4, 2) of bright, filled, convex MSER regions (duplicates merged)."""
    h, w = u8.shape
    area = float(w * h)
    mser = cv2.MSER_create(delta=4, min_area=max(6, int(2e-5 * area)), max_area=int(0.02 * area))
    regions, _ = mser.detectRegions(u8)
    quads: list[tuple[np.ndarray, np.ndarray, float]] = []
    mean_all = float(u8.mean())
    for pts in regions:
        hull = cv2.convexHull(pts.reshape(-1, 1, 2))
        hull_area = cv2.contourArea(hull)
        if hull_area < 4 or len(pts) < _FILL_MIN * hull_area:
            continue
        x, y, bw, bh = cv2.boundingRect(hull)
        x0, y0 = max(x - 2, 0), max(y - 2, 0)
        x1, y1 = min(x + bw + 2, w), min(y + bh + 2, h)
        inside = float(u8[pts[:, 1], pts[:, 0]].mean())
        box = u8[y0:y1, x0:x1].astype(np.float64)
        outside = (box.sum() - inside * len(pts)) / max(box.size - len(pts), 1)
        if inside <= outside or inside < mean_all * 0.5:
            continue
        quad = _quad(hull)
        if quad is None or cv2.contourArea(quad.astype(np.float32)) < 0.6 * hull_area:
            continue
        quads.append((quad, quad.mean(axis=0), hull_area))
    merged: list[tuple[np.ndarray, np.ndarray, float]] = []
    for quad, centre, a in sorted(quads, key=lambda q: -q[2]):
        # nested MSER levels of one hole: keep the largest (closest to the plate's edge)
        if all(np.linalg.norm(centre - c2) >= _MERGE_FRACTION * np.sqrt(a2) for _, c2, a2 in merged):
            merged.append((quad, centre, a))
    return [q for q, _, _ in merged]


def _order_holes(quads: list[np.ndarray], board: BoardSpec) -> list[np.ndarray] | None:
    if len(quads) < board.cols * board.rows:
        return None
    centres = np.array([q.mean(axis=0) for q in quads])
    grid = grid_from_candidates(centres, (board.cols, board.rows), cv2.CALIB_CB_SYMMETRIC_GRID)
    if grid is None:
        return None
    idx = [int(np.argmin(np.linalg.norm(centres - g, axis=1))) for g in grid]
    if len(set(idx)) != len(idx):
        return None
    return [quads[i] for i in idx]


def _assign_corners(holes: list[np.ndarray], board: BoardSpec) -> np.ndarray | None:
    """(2·rows, 2·cols, 2) corner grid from holes in grid order (row-major, ``a`` fastest).

    A hole's vertices are expressed in the local grid axes (towards the next hole in its row
    and in its column); the top-left corner maximises ``−α − β``, the top-right ``α − β``, and
    so on. None when a hole's vertices do not map one-to-one onto its four corners.
    """
    cols, rows = board.cols, board.rows
    centres = np.array([q.mean(axis=0) for q in holes]).reshape(rows, cols, 2)
    corners = np.empty((2 * rows, 2 * cols, 2))
    slots = ((0, 0, (-1, -1)), (0, 1, (1, -1)), (1, 1, (1, 1)), (1, 0, (-1, 1)))
    for b in range(rows):
        for a in range(cols):
            quad = holes[b * cols + a]
            c = centres[b, a]
            ex = centres[b, min(a + 1, cols - 1)] - centres[b, max(a - 1, 0)]
            ey = centres[min(b + 1, rows - 1), a] - centres[max(b - 1, 0), a]
            if cols == 1 or rows == 1:  # a single row / column: complete the frame
                ortho = np.array([[0.0, -1.0], [1.0, 0.0]])
                ex = ex if cols > 1 else -ortho @ ey if rows > 1 else quad[1] - quad[0]
                ey = ey if rows > 1 else ortho @ ex
            frame = np.stack([ex, ey], axis=1)
            if abs(np.linalg.det(frame)) < 1e-9:
                return None
            ab = np.linalg.solve(frame, (quad - c).T).T  # (4, 2) vertex coords (α, β)
            chosen = [int(np.argmax(ab @ np.array(w, dtype=float))) for _, _, w in slots]
            if len(set(chosen)) != 4:
                return None
            for (di, dj, _), v in zip(slots, chosen, strict=True):
                corners[2 * b + di, 2 * a + dj] = quad[v]
    return corners


def _sample(image: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Bilinear samples of ``image`` at (A, B, 2) pixel positions: (A, B) float64."""
    maps = np.ascontiguousarray(xy, dtype=np.float32)
    out = cv2.remap(image, maps, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.astype(np.float64)


def _edge_line(image: np.ndarray, p: np.ndarray, q: np.ndarray, centre: np.ndarray):
    """Fit the straight edge between approximate corners p and q: (point, direction) or None."""
    side = q - p
    length = float(np.linalg.norm(side))
    if length < 2.0:
        return None
    d = side / length
    n = np.array([-d[1], d[0]])
    if np.dot(n, (p + q) / 2 - centre) < 0:
        n = -n  # outward
    reach = max(1.5, 0.4 * length)
    offsets = np.arange(-reach, reach + 1e-9, 0.25)
    ts = np.linspace(0.2, 0.8, max(3, int(length * 0.6) + 1))
    base = p[None, :] + ts[:, None] * side[None, :]
    pos = base[:, None, :] + offsets[None, :, None] * n[None, None, :]
    prof = _sample(image, pos)
    m = max(2, len(offsets) // 6)
    inside, outside = prof[:, :m].mean(axis=1), prof[:, -m:].mean(axis=1)
    pts = []
    for k in range(len(ts)):
        if abs(inside[k] - outside[k]) < 1e-6:
            continue
        f = (prof[k] - outside[k]) / (inside[k] - outside[k]) - 0.5  # > 0 inside the hole
        cross = np.nonzero((f[:-1] > 0) & (f[1:] <= 0))[0]
        if len(cross) == 0:
            continue
        j = cross[np.argmin(np.abs(offsets[cross]))]
        s = offsets[j] + (offsets[j + 1] - offsets[j]) * f[j] / (f[j] - f[j + 1])
        pts.append(base[k] + s * n)
    if len(pts) < 2:
        return None
    pts = np.array(pts)
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c)
    return c, vt[0]


def _intersect(l1, l2) -> np.ndarray | None:
    (c1, d1), (c2, d2) = l1, l2
    a = np.array([d1, -d2]).T
    if abs(np.linalg.det(a)) < 1e-6:
        return None
    s = np.linalg.solve(a, c2 - c1)
    return c1 + s[0] * d1


def refine_hole_corners(image: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Sub-pixel corners of each hole from fitted edge lines.

    Parameters
    ----------
    image : (H, W) the original frame (any dtype; used as float32).
    corners : (2·rows, 2·cols, 2) approximate corner grid, pixels.

    Returns
    -------
    (2·rows, 2·cols, 2) float64 refined corners (a corner keeps its approximate position when
    an edge cannot be fitted).
    """
    img = np.asarray(image, dtype=np.float32)
    out = corners.copy()
    for b in range(corners.shape[0] // 2):
        for a in range(corners.shape[1] // 2):
            quad = [
                corners[2 * b, 2 * a],
                corners[2 * b, 2 * a + 1],
                corners[2 * b + 1, 2 * a + 1],
                corners[2 * b + 1, 2 * a],
            ]
            centre = np.mean(quad, axis=0)
            lines = [_edge_line(img, quad[k], quad[(k + 1) % 4], centre) for k in range(4)]
            slots = [(2 * b, 2 * a), (2 * b, 2 * a + 1), (2 * b + 1, 2 * a + 1), (2 * b + 1, 2 * a)]
            for k, (i, j) in enumerate(slots):
                prev, nxt = lines[(k - 1) % 4], lines[k]
                if prev is None or nxt is None:
                    continue
                x = _intersect(prev, nxt)
                if x is not None and np.linalg.norm(x - corners[i, j]) < 3.0:
                    out[i, j] = x
    return out


def find_mask_corners(
    u8: np.ndarray, image: np.ndarray, board: BoardSpec
) -> tuple[np.ndarray, str] | None:
    """Find the hole corners of a mask board whose holes are bright in ``u8``.

    Parameters
    ----------
    u8 : (H, W) uint8, holes bright.
    image : (H, W) the original frame, for the sub-pixel edges.
    board : a ``mask`` board.

    Returns
    -------
    ((N, 2) float64 corner pixels, row-major over the 2·cols × 2·rows grid, ``"mser"``) or None.
    """
    holes = _order_holes(_candidates(u8), board)
    if holes is None:
        return None
    corners = _assign_corners(holes, board)
    if corners is None:
        return None
    return refine_hole_corners(image, corners).reshape(-1, 2), "mser"
