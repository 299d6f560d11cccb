"""Circle and light-bulb grids (``acircles``, ``circles``) on thermal images.

``cv2.findCirclesGrid`` with a blob detector tuned for thermal frames: area limits relative
to the image size (a 320×240 frame shows circles of 2–10 px), low thresholds and fine
threshold steps (low contrast; a blob must persist over 3 of them, which noise does not),
permissive inertia and convexity (tilted, blurred circles). The detector looks for *dark*
blobs; bright (warm) circles are found on the inverted preprocessing. Isolated blobs are
dropped before the grid search (:func:`crowded_candidates`), which keeps it fast and less
confused by clutter; when more than :func:`max_candidates` remain (a textured scene, not a
board in front of it), only the separate crowds of plausible size are searched
(:func:`candidate_groups`): the grid finder's cost grows with the square of the candidates
and it does not find a board among that much clutter anyway. The searched blobs are
recentred on their own dark blob first (:func:`recentre_blobs`) — the blob detector pulls
the centre of a small circle crowded by its neighbours towards them — and the circles it
missed altogether are added (:func:`missed_blobs`; both happen to the small, crowded,
foreshortened circles of a board oblique at the edge of a wide lens). When the grid finder
fails on them (strong perspective and distortion, a few clutter blobs next to the board),
the candidates' lattice is walked instead (:func:`walk_lattice`), and the circles the walk
misses where the step changes fast (the near corner of a close board in an image corner) are
added from local homographies (:func:`_complete`). When the blob detector
fails, the frame is binarised with ``cv2.adaptiveThreshold`` (local contrast of a heated
board) and the blobs are searched again. A grid that continues beyond the spec's size is rejected
(:func:`~thermokit.calib._validate.lattice_continues`).

Sub-pixel centres (:func:`refine_centres`) come from the original 16-bit / °C frame:
background-subtracted intensity centroids for circles of ≥ 2 px radius, Gaussian-spot fits
with the neighbours subtracted for smaller, crowded ones. The caller keeps the refined or
the blob detector's centres, whichever is locally more consistent with the board geometry.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from typing import Any

import cv2
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from thermokit.boards import BoardSpec
from thermokit.calib._validate import GridRejected, lattice_continues

_JACOBI_ROUNDS = 3
_CENTROID_ITERATIONS = 3
SPOT_RADIUS_PX = 2.0  # below: Gaussian spot fits; above: intensity centroids
BLUR_MARGIN_PX = 1.5  # the lens blur's reach beyond a circle's edge, pixels
_AREA_LEVEL = 0.5  # × the circle's peak contrast: from there on a pixel is wholly inside…
_FLOOR_LEVEL = 0.1  # …below this it is background (noise in the window weighs nothing)
_SIZE_SLACK = 0.35  # the centroid window reaches this much beyond the predicted circle
AREA_MIN_RADIUS_PX = 4.0  # circles this large (image radius) get soft-area weights
_LM_ITERATIONS = 15
_MAX_SHIFT_PX = 0.75  # blob-detector centres are good to ~0.3 px: a larger move is a bad fit…
_MAX_SHIFT_REL = 0.5  # …except on large oblique circles: up to this × their image radius
_SMOOTH_SIGMA_PX = 0.5  # pre-blur: removes pixel-noise blobs, keeps 2-px circles apart
#: The grid search sees at most ``_MAX_CANDIDATES_FACTOR · n + _MAX_CANDIDATES_EXTRA``
#: candidates for an n-point board (see :func:`max_candidates`).
_MAX_CANDIDATES_FACTOR = 2
_MAX_CANDIDATES_EXTRA = 20
_CROWD_DIAMETERS = 4.0
_RECENTRE_ITERATIONS = 4
_RECENTRE_NN = 0.5  # window radius, × the distance to the nearest other blob
_RECENTRE_MIN_PX = 1.2
_RECENTRE_MAX_PX = 8.0
_DUPLICATE_NN = 0.3  # two blobs recentred closer than this × their scale are one circle
#: A dark peak the blob detector missed is added when it lies between these multiples of the
#: nearest blob's scale (:func:`_lattice_scale`) from it and has this fraction of the blobs'
#: median contrast.
_MISSED_NN = (0.5, 1.5)
_MISSED_CONTRAST = 0.5
_RING_NN = (0.45, 0.75)  # background ring for a peak's contrast, × the median scale
#: A crowd a few circles short of the board is still searched (the missed ones are added).
_MISSING_ALLOWED = 0.1
_WALK_NEIGHBOURS = 10
_WALK_TOLERANCE = 0.35  # × the lattice step: how far a neighbour may be from its prediction
_WALK_SEEDS = 4
_COMPLETE_SUPPORT = 8  # labelled sites whose homography predicts a site the walk missed
_COMPLETE_TOLERANCE = 0.5  # × the local step: how far a candidate may be from that prediction
_STEPS = ((1, 0), (-1, 0), (0, 1), (0, -1))  # walk-lattice moves the completion tries first…
_DIAGONALS = ((1, 1), (1, -1), (-1, 1), (-1, -1))  # …and then


def blob_detector(resolution_wh: tuple[int, int], *, binary: bool = False) -> cv2.Feature2D:
    """A ``cv2.SimpleBlobDetector`` for dark blobs on thermal frames of this size.

    Parameters
    ----------
    resolution_wh : (width, height) of the 8-bit image the detector will see, pixels.
    binary : tune for a binarised (0 / 255) image instead of a grey one.
    """
    w, h = resolution_wh
    area = float(w * h)
    p = cv2.SimpleBlobDetector.Params()
    # low thresholds, fine steps; a blob must persist over several of them (noise does not)
    p.minThreshold = 5.0 if not binary else 100.0
    p.maxThreshold = 250.0 if not binary else 156.0
    p.thresholdStep = 8.0 if not binary else 50.0
    p.minRepeatability = 3 if not binary else 1
    p.minDistBetweenBlobs = max(1.0, 0.003 * max(w, h))
    p.filterByColor = True
    p.blobColor = 0
    p.filterByArea = True
    p.minArea = max(1.0, 1e-5 * area)
    p.maxArea = 0.02 * area
    p.filterByCircularity = False
    p.filterByInertia = True
    p.minInertiaRatio = 0.1
    p.filterByConvexity = True
    p.minConvexity = 0.7
    return cv2.SimpleBlobDetector.create(p)


def _grid_flags(board: BoardSpec) -> int:
    return cv2.CALIB_CB_ASYMMETRIC_GRID if board.kind == "acircles" else cv2.CALIB_CB_SYMMETRIC_GRID


def max_candidates(n_points: int) -> int:
    """Most candidates one grid search may see for a board of ``n_points`` points.

    On the simulated PanoTherm recordings every grid the detectors found came from at most
    1.6 n candidates (crowded blobs of a board in view: the board's features, a few
    partial circles at its edge, a little clutter); no grid was found among more than 80,
    while the search took 20–170 ms there (its cost grows with the square of the number of
    candidates). A textured scene without a board gives 150–300.
    """
    return _MAX_CANDIDATES_FACTOR * n_points + _MAX_CANDIDATES_EXTRA


def candidate_groups(
    points: np.ndarray, radius_px: np.ndarray, n_points: int, *, min_points: int | None = None
) -> list[np.ndarray]:
    """The candidate sets a grid search should look at.

    All candidates when there are at most :func:`max_candidates`; otherwise each crowd —
    a connected component of the graph linking two candidates closer than the larger of
    their ``radius_px`` — that holds between ``n_points`` and :func:`max_candidates` of
    them, largest first. A board's features are one crowd (neighbouring features are
    closer than a few feature diameters); a textured region is a crowd too large to search.

    Parameters
    ----------
    points : (M, 2) float64 candidate centres, pixels.
    radius_px : (M,) float64 linking radius of each candidate, pixels.
    n_points : points on the board.
    min_points : smallest crowd worth searching (default ``n_points``; fewer when the
        circles the blob detector missed will be added, :func:`missed_blobs`).

    Returns
    -------
    list of (K,) int index arrays into ``points`` (empty: nothing worth searching).
    """
    m = len(points)
    cap = max_candidates(n_points)
    least = n_points if min_points is None else min_points
    if m < least:
        return []
    if m <= cap:
        return [np.arange(m)]
    pairs = cKDTree(points).query_pairs(float(radius_px.max()), output_type="ndarray")
    d = np.linalg.norm(points[pairs[:, 0]] - points[pairs[:, 1]], axis=1)
    pairs = pairs[d <= np.maximum(radius_px[pairs[:, 0]], radius_px[pairs[:, 1]])]
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(m, m))
    _, label = connected_components(graph, directed=False)
    sizes = np.bincount(label)
    keep = [k for k in np.argsort(-sizes, kind="stable") if least <= sizes[k] <= cap]
    return [np.nonzero(label == k)[0] for k in keep]


def grid_from_candidates(
    points: np.ndarray,
    pattern_size: tuple[int, int],
    flags: int,
    *,
    radius_px: np.ndarray | None = None,
) -> np.ndarray | None:
    """Order candidate points into a grid with ``cv2.findCirclesGrid`` (no blob detector).

    Parameters
    ----------
    points : (M, 2) float64 candidate centres, pixels (clutter allowed).
    pattern_size : (points per row, rows).
    flags : ``CALIB_CB_SYMMETRIC_GRID`` or ``CALIB_CB_ASYMMETRIC_GRID``; the plain grid
        finder is tried first, then ``CALIB_CB_CLUSTERING`` (robust to strong perspective).
    radius_px : (M,) float64 linking radius of each candidate, pixels: with more than
        :func:`max_candidates` candidates, only their crowds of plausible size are searched
        (:func:`candidate_groups`); without it, such a frame is not searched.

    Returns
    -------
    (cols·rows, 2) float64 in OpenCV's grid order, or None (also when OpenCV's grid holds
    a candidate twice).
    """
    n = pattern_size[0] * pattern_size[1]
    if len(points) > max_candidates(n) and radius_px is None:
        return None  # so much clutter that the grid finder would take long and find nothing
    radius = np.zeros(len(points)) if radius_px is None else radius_px
    params = cv2.CirclesGridFinderParameters()
    for group in candidate_groups(points, radius, n):
        cand = np.ascontiguousarray(points[group], dtype=np.float32).reshape(-1, 1, 2)
        for extra in (0, cv2.CALIB_CB_CLUSTERING):
            try:
                # blobDetector=None: the candidates are the points (the stubs lack this form)
                found, grid = cv2.findCirclesGrid(  # type: ignore[call-overload]
                    cand, pattern_size, flags | extra, None, params
                )
            except cv2.error:
                continue
            if found and grid is not None and len(grid) == n:
                grid = grid.reshape(-1, 2).astype(np.float64)
                # found=True with one candidate in several places: a wrong grid (seen on
                # close circle boards in the image corners), try the next way
                if len(np.unique(grid, axis=0)) == n:
                    return grid
    return None


@lru_cache(maxsize=16)
def _board_lattice(board: BoardSpec) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """The board's points in integer pitch units (N, 2), and every short-step basis of its lattice.

    The bases are every (2, 2) integer matrix whose columns are two shortest-step vectors
    forming a basis of the board's lattice.
    """
    grid = np.rint(board.object_points()[:, :2] / board.pitch_m).astype(int)
    if board.kind == "acircles":  # points (x, y) with x + y even: steps (±1, ±1), (±2, 0)…
        steps, det = [(1, 1), (1, -1), (-1, 1), (-1, -1), (2, 0), (-2, 0), (0, 2), (0, -2)], 2
    else:
        steps, det = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)], 1
    bases = tuple(
        np.array([a, b]).T for a in steps for b in steps if abs(a[0] * b[1] - a[1] * b[0]) == det
    )
    return grid, bases


def _walk(points: np.ndarray, seed: int, knn: np.ndarray) -> dict[tuple[int, int], int]:
    """Label candidates with integer lattice coordinates, walking out from ``seed``.

    The lattice steps at the seed are its two shortest neighbour offsets that are not
    parallel (Lagrange–Gauss reduced); each further point is the candidate nearest to its
    prediction — linear extrapolation from the two previous points along the step when they
    are known, else the parent's step — within :data:`_WALK_TOLERANCE` × the step. The steps
    are carried along, so perspective and lens distortion may change them slowly.
    """
    offsets = points[knn[seed, 1:]] - points[seed]
    lengths = np.linalg.norm(offsets, axis=1)
    e1 = offsets[0]
    cos = np.abs(offsets @ e1) / np.maximum(lengths * lengths[0], 1e-12)
    other = np.nonzero(cos < 0.8)[0]
    if len(other) == 0:
        return {}
    e2 = offsets[other[0]]
    for _ in range(4):  # Lagrange–Gauss reduction: the two shortest independent steps
        if e2 @ e2 < e1 @ e1:
            e1, e2 = e2, e1
        k = np.rint((e1 @ e2) / (e1 @ e1))
        if k == 0:
            break
        e2 = e2 - k * e1
    label: dict[tuple[int, int], int] = {(0, 0): seed}
    taken = {seed: (0, 0)}
    steps = {seed: (e1, e2)}
    queue = [seed]
    while queue:
        i = queue.pop(0)
        a, b = taken[i]
        for da, db in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            target = (a + da, b + db)
            if target in label:
                continue
            back = label.get((a - da, b - db))
            axis = 0 if da else 1
            step = steps[i][axis] * (da + db)
            if back is not None:
                step = points[i] - points[back]
            pred = points[i] + step
            near = knn[i, 1:]
            dist = np.linalg.norm(points[near] - pred, axis=1)
            j = int(near[np.argmin(dist)])
            if dist.min() > _WALK_TOLERANCE * np.linalg.norm(step) or j in taken:
                continue
            label[target] = j
            taken[j] = target
            new = list(steps[i])
            new[axis] = (points[j] - points[i]) * (da + db)
            steps[j] = (new[0], new[1])
            queue.append(j)
    return label


def _complete(points: np.ndarray, label: dict[tuple[int, int], int]) -> dict[tuple[int, int], int]:
    """Extend a walk's labels with the candidates its step prediction missed.

    The walk predicts a point by repeating the last step, which fails where the step changes
    fast: the near corner of a board at the edge of a wide lens (perspective and distortion
    together), where a circle can sit 0.4 steps from the repeated step's prediction, or is
    joined to the rest only diagonally in the walk's basis. Here each free lattice site next
    to the labelled ones is predicted by the homography from lattice to image through its
    :data:`_COMPLETE_SUPPORT` nearest labelled sites, which follows the change of step, and
    takes the nearest free candidate within :data:`_COMPLETE_TOLERANCE` × the local step (the
    distance from the prediction to the point of the nearest labelled site). Sites next to a
    labelled one along a step are filled first; diagonal sites only when no such site gains
    a point; until none does.
    """
    if len(label) < _COMPLETE_SUPPORT:
        return label
    label = dict(label)
    free = set(range(len(points))) - set(label.values())
    predictions: dict[tuple, np.ndarray | None] = {}
    while free:
        added = False
        for moves in (_STEPS, _DIAGONALS):
            added = _complete_once(points, label, free, moves, predictions)
            if added:
                break
        if not added:
            break
    return label


def _complete_once(
    points: np.ndarray,
    label: dict[tuple[int, int], int],
    free: set[int],
    moves: tuple[tuple[int, int], ...],
    predictions: dict[tuple, np.ndarray | None] | None = None,
) -> bool:
    """One round of :func:`_complete` over the free sites one of ``moves`` from a labelled site.

    ``label`` and ``free`` are updated in place. True if a site was filled. ``predictions``
    keeps the homography of each support (labelled sites and their points) across the
    sites and rounds: most supports recur, and the same support gives the same homography.
    """
    predictions = {} if predictions is None else predictions
    sites = np.array(list(label.keys()), dtype=np.float64)
    index = np.array(list(label.values()))
    known = set(label)
    targets = {(a + da, b + db) for a, b in known for da, db in moves} - known
    added = False
    for target in sorted(targets):
        if not free:
            break
        t = np.array(target, dtype=np.float64)
        near = np.argsort(np.linalg.norm(sites - t, axis=1))[:_COMPLETE_SUPPORT]
        key = (*sites[near].ravel().tolist(), *index[near].tolist())
        if key not in predictions:
            predictions[key] = _support_homography(sites[near], points[index[near]])
        hom = predictions[key]
        if hom is None:
            continue
        q = hom @ np.r_[t, 1.0]
        if abs(q[2]) < 1e-12:
            continue
        pred = q[:2] / q[2]
        step = float(np.linalg.norm(pred - points[index[near[0]]]))  # to the nearest site's point
        free_idx = np.array(sorted(free))
        dist = np.linalg.norm(points[free_idx] - pred, axis=1)
        j = int(np.argmin(dist))
        if dist[j] <= _COMPLETE_TOLERANCE * step:
            label[target] = int(free_idx[j])
            free.discard(int(free_idx[j]))
            added = True
    return added


def _support_homography(src: np.ndarray, dst: np.ndarray) -> np.ndarray | None:
    """The homography lattice sites ``src`` → image points ``dst``, or None (sites on a line)."""
    if np.linalg.matrix_rank(src - src.mean(axis=0)) < 2:
        return None  # neighbours on one line: no homography
    hom, _ = cv2.findHomography(src, dst, 0)
    return hom


def walk_lattice(points: np.ndarray, board: BoardSpec) -> np.ndarray | None:
    """Order candidate points into the board's grid by walking their lattice.

    The fallback when ``cv2.findCirclesGrid`` fails: under strong perspective and lens
    distortion (a board oblique at the edge of a wide lens) its ordering breaks, and so it
    does with a few clutter candidates next to the board. From a few seeds near the middle
    of the candidates the lattice is walked (:func:`_walk`); the labelled points are then
    matched with the board's point lattice under every basis of shortest steps and every
    translation; the first placement that covers every board point wins.

    Parameters
    ----------
    points : (M, 2) float64 candidate centres, pixels (clutter allowed).
    board : an ``acircles`` or ``circles`` board.

    Returns
    -------
    (N, 2) float64 in the board's point order (up to a board symmetry), or None.
    """
    n = board.n_points
    if len(points) < n:
        return None
    grid, bases = _board_lattice(board)
    k = min(_WALK_NEIGHBOURS + 1, len(points))
    knn = cKDTree(points).query(points, k=k)[1]
    centre = np.median(points, axis=0)
    seeds = np.argsort(np.linalg.norm(points - centre, axis=1))[:_WALK_SEEDS]
    for seed in seeds:
        label = _walk(points, int(seed), knn)
        if len(label) < n:
            label = _complete(points, label)
        if len(label) < n:
            continue
        coords = np.array(list(label.keys()))
        index = np.array(list(label.values()))
        for basis in bases:
            mapped = coords @ basis.T  # board lattice coordinates, up to a translation
            span = 4 * (int(np.abs(mapped).max()) + int(np.abs(grid).max())) + 3  # unique keys
            keys = mapped[:, 0] * span + mapped[:, 1]
            lookup = dict(zip(keys.tolist(), index.tolist(), strict=True))
            # translations that put board point 0 on a labelled point
            shifts = mapped - grid[0]
            board_keys = (grid[None, :, 0] + shifts[:, None, 0]) * span + (
                grid[None, :, 1] + shifts[:, None, 1]
            )
            full = np.isin(board_keys, keys).all(axis=1)
            if full.any():
                row = board_keys[np.argmax(full)]
                return points[[lookup[int(q)] for q in row]].astype(np.float64)
    return None


def _adaptive(u8: np.ndarray) -> np.ndarray:
    """Binarise by local contrast: dark blobs stay 0, their surroundings become 255."""
    block = max(11, (min(u8.shape) // 8) | 1)
    return cv2.adaptiveThreshold(
        u8, 255, cv2.ADAPTIVE_THRESH_GAUSSIAN_C, cv2.THRESH_BINARY, block, -2
    )


def crowd_radius_px(sizes: np.ndarray) -> np.ndarray:
    """(M,) float64: the reach of each blob's grid neighbours, pixels.

    The distance within which a blob of diameter ``sizes`` (M,) px has its grid neighbours:
    :data:`_CROWD_DIAMETERS` diameters (at least 2 px).
    """
    return _CROWD_DIAMETERS * np.maximum(sizes, 2.0)


def crowded_candidates(points: np.ndarray, sizes: np.ndarray, *, k: int = 3) -> np.ndarray:
    """Keep blobs with ``k`` neighbours within a few blob diameters (a grid is crowded).

    Every point of a circle grid, corners included, has 3 other points within ~2.5 circle
    diameters; sensor-noise and clutter blobs are scattered. Dropping isolated blobs keeps the grid
    finder fast (its cost grows steeply with the number of candidates) and less confused.

    Parameters
    ----------
    points : (M, 2) float64 blob centres, pixels; sizes : (M,) blob diameters, pixels.

    Returns
    -------
    (M', 2) float64 the crowded candidates.
    """
    return points[_crowded(points, sizes, k)]


def _crowded(points: np.ndarray, sizes: np.ndarray, k: int = 3) -> np.ndarray:
    """(M,) bool: the blob has ``k`` neighbours within :func:`crowd_radius_px`."""
    if len(points) <= k:
        return np.ones(len(points), dtype=bool)
    kth = cKDTree(points).query(points, k=k + 1)[0][:, k]  # column 0 is the point itself
    return kth <= crowd_radius_px(sizes)


def recentre_blobs(u8: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Move blob-detector centres to the centroid of their dark blob (a few mean-shift steps).

    ``cv2.SimpleBlobDetector`` averages a blob's centre over every threshold at which it is
    seen, including the higher thresholds at which it has merged with a neighbour (small,
    crowded circles of a distant or foreshortened board, a circle next to the board's edge):
    such a centre is pulled up to half the spacing towards the neighbour, which breaks the
    grid search or the validation. Each centre is moved to the background-subtracted
    darkness centroid within :data:`_RECENTRE_NN` × the distance to its nearest other blob
    (which holds the circle but not its neighbours), a few times over.

    Parameters
    ----------
    u8 : (H, W) uint8, blobs dark (the image the blob detector saw).
    points : (M, 2) float64 blob centres, pixels (M ≥ 2).

    Returns
    -------
    (M, 2) float64 centres; a centre whose window holds no dark blob stays where it was.
    """
    m = len(points)
    if m < 2:
        return points.copy()
    nn = cKDTree(points).query(points, k=2)[0][:, 1]
    radius = np.clip(_RECENTRE_NN * nn, _RECENTRE_MIN_PX, _RECENTRE_MAX_PX)
    pad = int(np.ceil(_RECENTRE_MAX_PX)) + 3
    dark = np.pad(255.0 - u8.astype(np.float64), pad, constant_values=np.nan)
    out = points.copy()
    for lo, hi in ((0.0, 2.0), (2.0, 4.0), (4.0, np.inf)):  # windows of similar size at once
        sel = (radius > lo) & (radius <= hi)
        if sel.any():
            out[sel] = _mean_shift(dark, pad, points[sel], radius[sel])
    return out


def _mean_shift(dark: np.ndarray, pad: int, points: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """:func:`recentre_blobs` for blobs with windows of similar size.

    ``dark`` is padded by ``pad`` NaN pixels.
    """
    m = len(points)
    half = int(np.ceil(radius.max())) + 2
    offs = np.arange(-half, half + 1)
    dy, dx = (a.ravel() for a in np.meshgrid(offs, offs, indexing="ij"))
    out = points.copy()
    bg = np.zeros(m)
    valid = np.zeros(m, dtype=bool)
    for it in range(_RECENTRE_ITERATIONS):
        base = np.rint(out).astype(int)
        xx = base[:, :1] + dx[None]  # (M, P) pixel coordinates
        yy = base[:, 1:] + dy[None]
        values = dark[yy + pad, xx + pad]
        d = np.hypot(xx - out[:, :1], yy - out[:, 1:])
        disk = (d <= radius[:, None]) & np.isfinite(values)
        if it == 0:  # the local background: median over a ring around the window
            ring = (d > radius[:, None]) & (d <= radius[:, None] + 2.0) & np.isfinite(values)
            n_ring = ring.sum(axis=1)
            ranked = np.sort(np.where(ring, values, np.inf), axis=1)
            bg = ranked[np.arange(m), np.maximum(n_ring - 1, 0) // 2]
            valid = n_ring >= 3
        weight = np.where(disk, np.clip(values - bg[:, None], 0.0, None), 0.0)
        total = weight.sum(axis=1)
        ok = valid & (total > 0) & (disk.sum(axis=1) >= 3)
        new = np.stack([(weight * xx).sum(axis=1), (weight * yy).sum(axis=1)], axis=1)
        new[ok] /= total[ok, None]
        moved = np.where(ok, np.linalg.norm(new - out, axis=1), 0.0)
        out[ok] = new[ok]
        if moved.max() < 1e-2:
            break
    return out


def _ring_offsets(r_in: float, r_out: float) -> tuple[np.ndarray, np.ndarray, int]:
    """The ring ``r_in`` … ``r_out`` as pixel offsets (dy, dx), row-major, and its half-width."""
    half = int(np.ceil(r_out))
    offs = np.arange(-half, half + 1)
    dy, dx = (a.ravel() for a in np.meshgrid(offs, offs, indexing="ij"))
    r = np.hypot(dy, dx)
    sel = (r >= r_in) & (r <= r_out)
    return dy[sel], dx[sel], half


def _ring_contrast(dark: np.ndarray, rc: np.ndarray, r_in: float, r_out: float) -> np.ndarray:
    """(M,) float64 blob contrast: ``dark`` at ``rc`` minus the upper quartile of its ring.

    ``dark`` at integer pixels ``rc`` (M, 2) (row, col) minus the upper quartile of ``dark``
    over the ring ``r_in`` … ``r_out`` around them (pixels outside the image ignored): high for
    a blob, low for a point on the edge of a larger dark region.
    """
    dy, dx, half = _ring_offsets(r_in, r_out)
    # outside the image: +inf, which ranks after every pixel inside
    padded = np.pad(dark, half, constant_values=np.inf)
    ring = padded[rc[:, :1] + half + dy[None], rc[:, 1:] + half + dx[None]]
    n = np.isfinite(ring).sum(axis=1)
    rank = (3 * np.maximum(n - 1, 0)) // 4
    bg = np.empty(len(rc))
    for k in np.unique(rank):  # rows with as many pixels inside: one selection each
        rows = rank == k
        bg[rows] = np.partition(ring[rows], k, axis=1)[:, k]
    return np.where(n >= 3, dark[rc[:, 0], rc[:, 1]] - bg, 0.0)


def missed_blobs(u8: np.ndarray, points: np.ndarray, spacing: np.ndarray) -> np.ndarray:
    """Dark peaks among crowded blobs that the blob detector did not report.

    ``cv2.SimpleBlobDetector`` groups a blob's contours over the thresholds by distance; a
    small circle next to one whose contour has merged with it at the higher thresholds is
    taken for part of that blob and disappears. Its pixel is still a local darkness peak:
    every 3×3 peak within :data:`_MISSED_NN` × the nearest blob's scale of a blob, with at
    least :data:`_MISSED_CONTRAST` × the blobs' median contrast against a ring around it
    (:data:`_RING_NN`, the board between the circles; :func:`_ring_contrast`), is returned —
    unless it is nearer the image border than the ring (a circle cut by the border).

    Parameters
    ----------
    u8 : (H, W) uint8, blobs dark; points : (M, 2) float64 blob centres (recentred), pixels;
    spacing : (M,) float64 each blob's scale (:func:`_lattice_scale`), pixels.

    Returns
    -------
    (K, 2) float64 pixel centres of the peaks (to be recentred, :func:`recentre_blobs`).
    """
    h, w = u8.shape
    dark = 255.0 - u8.astype(np.float64)
    s = float(np.median(spacing))
    r_in, r_out = _RING_NN[0] * s, max(_RING_NN[1] * s, _RING_NN[0] * s + 1.0)
    border = int(np.ceil(r_in))  # a peak nearer the border may be a circle cut by it
    reach = _MISSED_NN[1] * float(spacing.max()) + 1.0  # only around the blobs
    x0, y0 = (max(int(v), border) for v in np.floor(points.min(axis=0) - reach))
    x1, y1 = np.ceil(points.max(axis=0) + reach).astype(int) + 1
    x1, y1 = min(int(x1), w - border), min(int(y1), h - border)
    if x1 <= x0 or y1 <= y0:
        return np.zeros((0, 2))
    box = dark[y0 - 1 : y1 + 1, x0 - 1 : x1 + 1]  # with a 1-px margin for the 3×3 peaks
    peak = (box >= cv2.dilate(box, np.ones((3, 3), np.uint8)))[1:-1, 1:-1]
    rows, cols = np.nonzero(peak)
    if len(rows) == 0:
        return np.zeros((0, 2))
    rows, cols = rows + y0, cols + x0
    xy = np.stack([cols, rows], axis=1).astype(np.float64)
    d, j = cKDTree(points).query(xy)
    near = (d > _MISSED_NN[0] * spacing[j]) & (d < _MISSED_NN[1] * spacing[j])
    if not near.any():
        return np.zeros((0, 2))
    own = np.clip(np.rint(points[:, ::-1]).astype(int), 0, [h - 1, w - 1])
    ref = float(np.median(_ring_contrast(dark, own, r_in, r_out)))
    least = _MISSED_CONTRAST * max(ref, 1.0)
    rc = np.stack([rows[near], cols[near]], axis=1)
    # the ring's upper quartile is at least the darkness minimum over the ring's bounding
    # square (pixels inside the image): peaks whose contrast over that minimum is already too
    # low (board noise, the most) are dropped before the ring is ranked
    half = _ring_offsets(r_in, r_out)[2]
    lightest = 255.0 - cv2.dilate(u8, np.ones((2 * half + 1, 2 * half + 1), np.uint8),
                                  borderType=cv2.BORDER_CONSTANT, borderValue=0)  # fmt: skip
    peak_dark = dark[rc[:, 0], rc[:, 1]]
    maybe = peak_dark - lightest[rc[:, 0], rc[:, 1]] >= least
    contrast = _ring_contrast(dark, rc[maybe], r_in, r_out)
    return xy[near][maybe][contrast >= least]


def _lattice_scale(points: np.ndarray) -> np.ndarray:
    """(M,) float64 distance of each point to its third nearest other point, pixels.

    1 … 1.4 lattice steps for every point of a grid, corners included, and not fooled by a blob
    reported twice.
    """
    k = min(3, len(points) - 1)
    return cKDTree(points).query(points, k=k + 1)[0][:, k]


def _unique(points: np.ndarray, spacing: np.ndarray) -> np.ndarray:
    """(M,) bool: the first of each cluster of duplicate points (one circle found twice).

    A cluster is points chained closer than :data:`_DUPLICATE_NN` × ``spacing``.
    """
    pairs = cKDTree(points).query_pairs(float(_DUPLICATE_NN * spacing.max()), output_type="ndarray")
    d = np.linalg.norm(points[pairs[:, 0]] - points[pairs[:, 1]], axis=1)
    close = d < _DUPLICATE_NN * np.minimum(spacing[pairs[:, 0]], spacing[pairs[:, 1]])
    m = len(points)
    graph = coo_matrix((np.ones(int(close.sum())), tuple(pairs[close].T)), shape=(m, m))
    label = connected_components(graph, directed=False)[1]
    keep = np.zeros(m, dtype=bool)
    keep[np.unique(label, return_index=True)[1]] = True
    return keep


def _fewest_blobs(n_points: int) -> int:
    """Fewest blobs worth a search for a board of ``n_points`` (some may have been missed)."""
    return n_points - int(_MISSING_ALLOWED * n_points)


def search_candidates(
    smooth: np.ndarray, keypoints: Sequence[cv2.KeyPoint], n_points: int, *, missed: bool = True
) -> tuple[np.ndarray, np.ndarray] | None:
    """The blobs worth a grid search, recentred, with the circles the detector missed.

    Crowded blobs (:func:`crowded_candidates`) in crowds of searchable size
    (:func:`candidate_groups`), recentred (:func:`recentre_blobs`), plus the dark peaks
    among them the blob detector missed (:func:`missed_blobs`), without duplicates.

    Parameters
    ----------
    smooth : (H, W) uint8, blobs dark (the blob detector's grey image).
    keypoints : the blob detector's keypoints.
    n_points : points on the board.
    missed : add the circles the blob detector missed (``False``: the fast path of
        :func:`find_circle_grid`, whose crowds must then hold the whole board).

    Returns
    -------
    ((M, 2) float64 centres, (M,) float64 blob diameters), pixels, or None (nothing to
    search).
    """
    pts = np.array([k.pt for k in keypoints], dtype=np.float64).reshape(-1, 2)
    sizes = np.array([k.size for k in keypoints], dtype=np.float64)
    crowded = _crowded(pts, sizes)
    pts, sizes = pts[crowded], sizes[crowded]
    groups = candidate_groups(
        pts, crowd_radius_px(sizes), n_points,
        min_points=_fewest_blobs(n_points) if missed else n_points,
    )  # fmt: skip
    if not groups:
        return None
    searched = np.unique(np.concatenate(groups))  # recentre only what will be searched
    pts, sizes = pts[searched], sizes[searched]
    spacing = _lattice_scale(pts)
    pts = recentre_blobs(smooth, pts)
    extra = missed_blobs(smooth, pts, spacing) if missed else np.zeros((0, 2))
    if len(extra):
        nearest = cKDTree(pts).query(extra)[1]
        pts = recentre_blobs(smooth, np.vstack([pts, extra]))  # the windows change too
        sizes = np.r_[sizes, sizes[nearest]]
        spacing = np.r_[spacing, spacing[nearest]]
    keep = _unique(pts, spacing)
    return pts[keep], sizes[keep]


def find_circle_grid(
    u8: np.ndarray,
    board: BoardSpec,
    *,
    fast: bool = False,
    memo: dict[str, object] | None = None,
    key: str = "",
) -> tuple[np.ndarray, str] | None:
    """Find the board's dark circles in an 8-bit image.

    The fast path (``fast=True``) searches the blob detector's blobs only: no missed-circle
    search (:func:`missed_blobs`) and no adaptive-threshold pass. Where it finds a grid it is
    the grid the full search finds when the detector missed none of the circles (peaks the
    missed-circle search adds next to the board change the recentring windows: on the
    simulated ``acircles`` recording 19 of 93 views moved by up to 0.0034 px);
    :func:`detect_board` runs it on both polarities before the full search, which is then
    needed only for the frames it fails on (small crowded circles the detector merges,
    clutter, no board). A full search whose candidates are the fast one's takes its outcome.

    Parameters
    ----------
    u8 : (H, W) uint8, circles dark.
    board : an ``acircles`` or ``circles`` board.
    fast : the fast path only.
    memo, key : a dict shared by the passes over one frame and a key for ``u8`` in it (e.g.
        the preprocessing's name): the smoothed image and its blobs are kept there, so that
        the full search after a fast one does not detect them again.

    Returns
    -------
    ((N, 2) float64 pixel centres in OpenCV's order, method name) or None.
        Method ``"blobs"`` or ``"adaptive-threshold"``.

    Raises
    ------
    GridRejected
        The grid found is part of a larger pattern (see :func:`lattice_continues`).
    """
    h, w = u8.shape
    cache: dict[str, Any] = memo if memo is not None and key else {}
    if f"circles:{key}" not in cache:
        blurred = cv2.GaussianBlur(u8, (0, 0), _SMOOTH_SIGMA_PX)
        cache[f"circles:{key}"] = blurred, blob_detector((w, h)).detect(blurred)
    smooth: np.ndarray = cache[f"circles:{key}"][0]
    blobs: Sequence[cv2.KeyPoint] = cache[f"circles:{key}"][1]
    passes = ((smooth, False, "blobs"),) if fast else (
        (smooth, False, "blobs"), (None, True, "adaptive-threshold"))  # fmt: skip
    for image, binary, method in passes:
        if image is None:
            keypoints = blob_detector((w, h), binary=binary).detect(_adaptive(smooth))
        else:
            keypoints = blobs
        if len(keypoints) < _fewest_blobs(board.n_points):
            continue  # too few blobs for the board: nothing to search
        found = search_candidates(smooth, keypoints, board.n_points, missed=not fast)
        if found is None:
            continue
        pts, sizes = found
        # the same candidates give the same grid: a full search after a fast one whose
        # missed-circle search added none takes the fast one's outcome
        done = cache.get(f"circles-searched:{key}") if image is not None else None
        if done is not None and np.array_equal(done[0], pts) and np.array_equal(done[1], sizes):
            outcome = done[2]
        else:
            outcome = _grid_outcome(pts, sizes, board)
            if image is not None:
                cache[f"circles-searched:{key}"] = (pts, sizes, outcome)
        if isinstance(outcome, str):
            raise GridRejected(outcome)
        if outcome is not None:
            return outcome, method
    return None


def _grid_outcome(pts: np.ndarray, sizes: np.ndarray, board: BoardSpec) -> np.ndarray | str | None:
    """The grid ordered from candidates (OpenCV's grid finder, else the lattice walk).

    (N, 2) float64 pixels in OpenCV's order; a str: why the grid found was rejected (it
    continues beyond the board, :func:`lattice_continues`); None: no grid.
    """
    grid = grid_from_candidates(
        pts, board.pattern_size, _grid_flags(board), radius_px=crowd_radius_px(sizes)
    )
    if grid is None and len(pts) <= max_candidates(board.n_points):
        grid = walk_lattice(pts, board)
    if grid is None:
        return None
    cols, rows = board.pattern_size
    others = pts[np.linalg.norm(pts[:, None] - grid[None], axis=2).min(axis=1) > 0.5]
    return (
        lattice_continues(grid.reshape(rows, cols, 2), others, asymmetric=board.kind == "acircles")
        or grid
    )


def _gaussian(xy: np.ndarray, centre: np.ndarray, amp: np.ndarray, log_s: np.ndarray):
    """Gaussian spots: values (M,), the exponential g (M,) and d² (M,) at pixels ``xy``."""
    d2 = ((xy - centre) ** 2).sum(axis=-1)
    g = np.exp(-0.5 * d2 * np.exp(-2 * log_s))
    return amp * g, g, d2


def _windows(
    shape: tuple[int, int], uv: np.ndarray, radius: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixel centres near each circle, their owners, and the start of each circle's run.

    Pixel centres (M, 2) within ``radius[k]`` of ``uv[k]``, their owner k (M,), and the start
    of each circle's run in the concatenation (K,).
    """
    h, w = shape
    pix, owner = [], []
    for k, (c, r) in enumerate(zip(uv, radius, strict=True)):
        x0, x1 = max(int(np.floor(c[0] - r)), 0), min(int(np.ceil(c[0] + r)), w - 1)
        y0, y1 = max(int(np.floor(c[1] - r)), 0), min(int(np.ceil(c[1] + r)), h - 1)
        yy, xx = np.mgrid[y0 : y1 + 1, x0 : x1 + 1]
        xy = np.stack([xx.ravel(), yy.ravel()], axis=1).astype(np.float64)
        xy = xy[np.linalg.norm(xy - c, axis=1) <= r]
        pix.append(xy)
        owner.append(np.full(len(xy), k))
    starts = np.r_[0, np.cumsum([len(p) for p in pix])[:-1]].astype(int)
    return np.concatenate(pix), np.concatenate(owner), starts


def local_affines(uv: np.ndarray, board: BoardSpec, k: int = 8) -> np.ndarray:
    """Each point's local board → image map, linearised at the point: (N, 2, 2) pixels per metre.

    A homography is fitted to the point and its ``k`` nearest board neighbours and
    differentiated at the point, so that a point on the pattern's border, whose neighbours are
    all on one side, gets its own scale and not its neighbours' average (``uv`` in board
    order).
    """
    obj = board.object_points()[:, :2]
    k = min(k, len(obj) - 1)
    idx = cKDTree(obj).query(obj, k + 1)[1]  # the point itself first
    out = np.full((len(obj), 2, 2), np.nan)
    for i, nb in enumerate(idx):
        h, _ = cv2.findHomography(obj[nb], uv[nb], 0)
        if h is None:
            continue
        x, y = obj[i]
        p = h @ np.array([x, y, 1.0])
        # d(p_xy / p_w) / d(x, y)
        out[i] = (h[:2, :2] * p[2] - np.outer(p[:2], h[2, :2])) / p[2] ** 2
    return out


def _centroids(
    img: np.ndarray, uv: np.ndarray, board: BoardSpec, affines: np.ndarray | None = None
) -> np.ndarray:
    """Area centroids of the circles over windows shaped like each circle's image.

    For circles ≥ 2 px in radius at detection: the disk and the background ring are laid out on
    the board and mapped through the point's local affine map, so an oblique circle's elongated
    image is covered whole (its area centroid is what :mod:`._circle_bias` predicts) and the
    ring stays clear of the neighbours. On circles of :data:`AREA_MIN_RADIUS_PX` or more each
    pixel weighs its contrast over the ring's median relative to the circle's peak, mapped
    linearly from :data:`_FLOOR_LEVEL` (0) to :data:`_AREA_LEVEL` (1) and clipped: an
    intensity-weighted centroid would follow a bulb's warm middle or the lens's shading instead
    of the circle's shape. Smaller circles are all blurred edge: their contrast is the weight.
    ``affines`` (N, 2, 2): the local maps when they are known (:func:`remeasure_centres`).
    All circles are measured at once, over windows padded to the largest one.
    """
    out = uv.copy()
    h, w = img.shape
    affines = local_affines(uv, board) if affines is None else affines
    obj = board.object_points()[:, :2]
    d = np.linalg.norm(obj[:, None] - obj[None], axis=2)
    np.fill_diagonal(d, np.inf)
    gap = d.min(axis=1)  # board distance to the nearest other circle's centre, metres
    rad = board.feature_diameter_m / 2
    finite = np.all(np.isfinite(affines.reshape(len(uv), -1)), axis=1)
    det = np.zeros(len(uv))
    det[finite] = np.linalg.det(affines[finite])
    idx = np.nonzero(finite & (np.abs(det) >= 1e-9))[0]
    if len(idx) == 0:
        return out
    a, gap = affines[idx], gap[idx]
    a_inv = np.linalg.inv(a)
    per_px = np.linalg.norm(a_inv, 2, axis=(1, 2))  # metres per pixel, worst direction
    r_img = rad * np.sqrt(np.abs(det[idx]))  # the circle's image radius, pixels
    large = r_img >= AREA_MIN_RADIUS_PX
    inner = np.where(large, rad * (1 + _SIZE_SLACK), rad)  # the map can misjudge the size
    reach = inner + np.maximum(0.4 * rad, 3 * BLUR_MARGIN_PX * per_px)  # the ring's outer edge
    extent = np.abs(a).sum(axis=2)  # (K, 2) pixels per metre along x, y
    half = extent * np.minimum(reach + BLUR_MARGIN_PX * per_px, gap)[:, None]
    half_disk = extent * (rad + BLUR_MARGIN_PX * per_px)[:, None]
    c = uv[idx].astype(np.float64)
    active = np.ones(len(idx), dtype=bool)
    limit = np.array([w - 1, h - 1], dtype=np.float64)
    for _ in range(_CENTROID_ITERATIONS):
        # the circle itself reaches the image border (a clipped ring is fine): stop there
        active &= np.all(c - half_disk >= 0, axis=1) & np.all(c + half_disk <= limit, axis=1)
        if not active.any():
            break
        sel = np.nonzero(active)[0]
        lo = np.maximum(np.floor(c[sel] - half[sel]).astype(int), 0)
        hi = np.minimum(np.ceil(c[sel] + half[sel]).astype(int) + 1, [w, h])
        # windows of similar size at once (padding small ones to the largest costs more)
        area = np.prod(hi - lo, axis=1)
        order = np.argsort(area, kind="stable")
        first = 0
        while first < len(order):
            last = first + int(np.searchsorted(area[order[first:]], 2 * area[order[first]],
                                               side="right"))  # fmt: skip
            part = order[first:last]
            first = last
            k = sel[part]
            new, enough = _centroid_step(img, c[k], lo[part], hi[part], a_inv[k], inner[k],
                                         reach[k], gap[k], rad, large[k])  # fmt: skip
            moved = np.linalg.norm(new - c[k], axis=1)
            c[k[enough]] = new[enough]
            active[k[~enough]] = False
            active[k[enough & (moved < 1e-3)]] = False
    # a move beyond a fraction of the circle's own image size is a failed fit
    keep = np.linalg.norm(c - uv[idx], axis=1) <= np.maximum(_MAX_SHIFT_PX, _MAX_SHIFT_REL * r_img)
    out[idx[keep]] = c[keep]
    return out


def _centroid_step(
    img: np.ndarray,
    cs: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    a_inv: np.ndarray,
    inner: np.ndarray,
    reach: np.ndarray,
    gap: np.ndarray,
    rad: float,
    large: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """One :func:`_centroids` iteration for S circles: the new centres and which had one.

    ``cs`` (S, 2) current centres, ``lo`` / ``hi`` (S, 2) their windows' pixel bounds (x, y;
    ``hi`` exclusive), ``a_inv`` (S, 2, 2) image → board maps, the disk's and ring's board
    radii ``inner`` / ``reach`` (S,), the distance to the nearest other circle ``gap`` (S,)
    and the circle radius ``rad``, metres; ``large`` (S,) soft-area weights.
    """
    h, w = img.shape
    n = len(cs)
    size = (hi - lo).max(axis=0)
    xx = lo[:, :1, None] + np.arange(size[0])[None, None, :]  # (S, 1, X)
    yy = lo[:, 1:, None] + np.arange(size[1])[None, :, None]  # (S, Y, 1)
    valid = (xx < hi[:, :1, None]) & (yy < hi[:, 1:, None])
    patch = img[np.minimum(yy, h - 1), np.minimum(xx, w - 1)]  # (S, Y, X)
    ox, oy = xx - cs[:, :1, None], yy - cs[:, 1:, None]
    qx = a_inv[:, :1, :1] * ox + a_inv[:, :1, 1:] * oy
    qy = a_inv[:, 1:, :1] * ox + a_inv[:, 1:, 1:] * oy
    rho = np.hypot(qx, qy)  # board distance from the centre, metres
    # the blur margin is fixed in pixels: in board units it depends on the direction
    margin = BLUR_MARGIN_PX * rho / np.maximum(np.hypot(ox, oy), 1e-9)
    disk = valid & (rho < inner[:, None, None] + margin)
    outer = np.minimum(reach[:, None, None] + margin, gap[:, None, None] - rad - margin)
    ring = valid & ~disk & (rho <= outer)
    n_ring, n_disk = ring.sum(axis=(1, 2)), disk.sum(axis=(1, 2))
    enough = (n_ring >= 4) & (n_disk >= 3)
    flat, disk = patch.reshape(n, -1), disk.reshape(n, -1)
    contrast = flat - _masked_median(flat, ring.reshape(n, -1), n_ring)[:, None]
    # soft area: the circle's inside counts fully whatever its level (a bulb's warmer
    # middle, shading), the blurred edge in proportion
    peak = _masked_percentile(contrast, disk, n_disk, 95.0)
    enough &= peak > 0
    peak = np.where(enough, peak, 1.0)[:, None]
    soft = np.clip((contrast - _FLOOR_LEVEL * peak) / ((_AREA_LEVEL - _FLOOR_LEVEL) * peak),
                   0.0, 1.0)  # fmt: skip
    # blur-dominated circles: no plateau to saturate, the intensities are the shape
    weight = np.where(large[:, None], soft, np.clip(contrast, 0.0, None))
    weight = np.where(disk, weight, 0.0)
    gx = np.broadcast_to(xx, patch.shape).reshape(n, -1)
    gy = np.broadcast_to(yy, patch.shape).reshape(n, -1)
    with np.errstate(invalid="ignore", divide="ignore"):
        new = np.stack([(weight * gx).sum(axis=1), (weight * gy).sum(axis=1)], axis=1)
        new /= weight.sum(axis=1)[:, None]
    return new, enough


def _masked_median(values: np.ndarray, mask: np.ndarray, count: np.ndarray) -> np.ndarray:
    """(S,) the median of each row of ``values`` (S, P) over ``mask`` (``count`` > 0 each)."""
    ranked = np.sort(np.where(mask, values, np.inf), axis=1)
    rows = np.arange(len(values))
    hi_i = np.minimum(count // 2, values.shape[1] - 1)
    lo_i = np.maximum(count - 1, 0) // 2
    return np.where(count > 0, (ranked[rows, lo_i] + ranked[rows, hi_i]) / 2, np.nan)


def _masked_percentile(
    values: np.ndarray, mask: np.ndarray, count: np.ndarray, pct: float
) -> np.ndarray:
    """(S,) ``np.percentile(row[mask], pct)`` (linear) of each row of ``values`` (S, P)."""
    ranked = np.sort(np.where(mask, values, np.inf), axis=1)
    rows = np.arange(len(values))
    pos = pct / 100.0 * np.maximum(count - 1, 0)
    below = np.floor(pos).astype(int)
    above = np.minimum(below + 1, np.maximum(count - 1, 0))
    frac = pos - below
    a, b = ranked[rows, below], ranked[rows, above]
    with np.errstate(invalid="ignore"):
        out = np.where(frac >= 0.5, b - (b - a) * (1 - frac), a + (b - a) * frac)
    return np.where(count > 0, out, np.nan)


def _spot_fits(img: np.ndarray, uv: np.ndarray, radius: np.ndarray, nn: np.ndarray) -> np.ndarray:
    """Gaussian-spot fits for small, crowded circles (all at once, neighbours subtracted)."""
    n = len(uv)
    dist = np.linalg.norm(uv[:, None, :] - uv[None, :, :], axis=2)
    np.fill_diagonal(dist, np.inf)
    win = np.maximum(np.minimum(0.6 * nn, radius + 2.0), 1.5)
    xy, own, starts = _windows(img.shape, uv, win)
    counts = np.diff(np.r_[starts, len(xy)])
    if np.any(counts < 6):
        return uv.copy()
    values = img[xy[:, 1].astype(int), xy[:, 0].astype(int)]
    near = [np.nonzero(dist[k] < 2.5 * nn[k])[0] for k in range(n)]

    def per_circle(x: np.ndarray) -> np.ndarray:
        return np.add.reduceat(x, starts, axis=0)

    lo = np.minimum.reduceat(values, starts)
    hi = np.maximum.reduceat(values, starts)
    log_s_range = (np.log(0.3), np.log(2 * radius + 2.0)[own])
    params = np.c_[uv, hi - lo, np.log(np.maximum(0.5 * radius, 0.6)), lo]
    # every (pixel of circle k's window, neighbour j of k) pair, pixel-block by pixel-block
    pair_k = np.repeat(np.arange(n), [len(a) for a in near])
    pair_j = np.concatenate(near) if n else np.zeros(0, dtype=int)
    windows = [np.arange(starts[k], starts[k] + counts[k]) for k in pair_k]
    pix = np.concatenate(windows).astype(int) if windows else np.zeros(0, dtype=int)
    nb = np.repeat(pair_j, counts[pair_k])
    for _ in range(_JACOBI_ROUNDS):
        spots = _gaussian(xy[pix], params[nb, :2], params[nb, 2], params[nb, 3])[0]
        others = np.bincount(pix, weights=spots, minlength=len(xy))
        target = values - others

        def model(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            blob, g, d2 = _gaussian(xy, p[own, :2], p[own, 2], p[own, 3])
            return blob + p[own, 4], g, d2

        pred, g, d2 = model(params)
        cost = per_circle((pred - target) ** 2)
        lam = np.full(n, 1e-3)
        for _ in range(_LM_ITERATIONS):
            inv_s2 = np.exp(-2 * params[own, 3])
            amp = params[own, 2]
            jac = np.empty((len(xy), 5))
            jac[:, 0] = amp * g * (xy[:, 0] - params[own, 0]) * inv_s2
            jac[:, 1] = amp * g * (xy[:, 1] - params[own, 1]) * inv_s2
            jac[:, 2] = g
            jac[:, 3] = amp * g * d2 * inv_s2
            jac[:, 4] = 1.0
            jtj = per_circle(jac[:, :, None] * jac[:, None, :])
            jtr = per_circle(jac * (pred - target)[:, None])
            diag = np.einsum("kii->ki", jtj)
            damped = jtj + (lam[:, None] * np.maximum(diag, 1e-12))[:, :, None] * np.eye(5)
            try:
                step = -np.linalg.solve(damped, jtr[..., None])[..., 0]
            except np.linalg.LinAlgError:
                break
            trial = params + step
            trial[:, 3] = np.clip(trial[:, 3], log_s_range[0], np.log(2 * radius + 2.0))
            t_pred = model(trial)[0]
            t_cost = per_circle((t_pred - target) ** 2)
            better = t_cost < cost
            params = np.where(better[:, None], trial, params)
            cost = np.where(better, t_cost, cost)
            lam = np.where(better, lam / 3, lam * 4)
            pred, g, d2 = model(params)
            if np.all(np.abs(step[:, :2]).max(axis=1) < 1e-4):
                break
    out = params[:, :2].copy()
    bad = ~np.all(np.isfinite(params), axis=1) | (params[:, 2] <= 0)
    out[bad] = uv[bad]
    return out


def circle_radii_px(uv: np.ndarray, board: BoardSpec) -> tuple[np.ndarray, np.ndarray]:
    """Each circle's approximate image radius and its nearest-neighbour distance, pixels.

    From the spacing of the centres ``uv`` (N, 2) and the board's diameter / pitch.
    """
    dist = np.linalg.norm(uv[:, None, :] - uv[None, :, :], axis=2)
    np.fill_diagonal(dist, np.inf)
    nn = dist.min(axis=1)
    nn_pitch = np.sqrt(2.0) if board.kind == "acircles" else 1.0
    return nn * (board.feature_diameter_m / 2) / (nn_pitch * board.pitch_m), nn


def refine_centres(
    image: np.ndarray, uv: np.ndarray, board: BoardSpec, *, bright: bool
) -> np.ndarray:
    """Sub-pixel circle centres.

    Circles of 2 px radius or more get a background-subtracted centroid over a window shaped
    like the circle's image (the board's local map, see :func:`_centroids`): the area
    centroid of the whole blurred image of the circle (soft-area weights on circles of
    :data:`AREA_MIN_RADIUS_PX` or more, the contrast itself on smaller ones). Smaller
    ones — a board far away, or at the edge of a wide lens, packs its circles 2–4 px apart
    and the lens blurs them into overlapping near-Gaussian spots — get a Gaussian spot plus a
    local background fitted (Levenberg–Marquardt, all circles at once), with the neighbours'
    current spots subtracted, over three Jacobi rounds. Both estimators are symmetric, so a
    symmetric spot is not biased.

    Parameters
    ----------
    image : (H, W) the original frame (any dtype; used as float).
    uv : (N, 2) float64 approximate centres (blob detector), pixels.
    board : the circle board (the circle diameter relative to the spacing sets the windows).
    bright : the circles are brighter (warmer) than the board.

    Returns
    -------
    (N, 2) float64 refined centres; a circle whose estimate moves more than
    :data:`_MAX_SHIFT_PX` (or :data:`_MAX_SHIFT_REL` × its image radius, when larger) from the
    blob detector's keeps the blob detector's.
    """
    img = np.asarray(image, dtype=np.float64) * (1.0 if bright else -1.0)
    radius, nn = circle_radii_px(uv, board)
    small = np.median(radius) < SPOT_RADIUS_PX
    if not small:
        return _centroids(img, uv, board)
    out = _spot_fits(img, uv, radius, nn)
    far = np.linalg.norm(out - uv, axis=1) > _MAX_SHIFT_PX
    out[far] = uv[far]
    return out


def remeasure_centres(
    image: np.ndarray, uv: np.ndarray, board: BoardSpec, affines: np.ndarray, *, bright: bool
) -> np.ndarray:
    """The centroids of :func:`refine_centres` again, over windows shaped by known local maps.

    The maps are board → image maps ``affines`` (N, 2, 2) pixels per metre (e.g. from a
    calibration: the derivative of the projection at each circle), used instead of maps fitted
    to the neighbouring centres. A homography through a circle's neighbours misjudges the image
    of a circle at the grid's corner near the image corner, where the distortion changes
    fastest (its long axis by up to a quarter), and a window that cuts the circle's image holds
    the centroid near where it started. Also for circles under :data:`SPOT_RADIUS_PX` when
    there is room between them (see :mod:`._remeasure`): with a known map their window fits the
    circle and its blur. ``uv`` (N, 2) in board order, starting points.
    """
    img = np.asarray(image, dtype=np.float64) * (1.0 if bright else -1.0)
    return _centroids(img, uv, board, affines)
