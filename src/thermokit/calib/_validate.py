"""Geometric validation of a board detection: ``found=True`` is never trusted.

A 105° lens with k1 = −0.4 bends the board's straight rows a lot, so one global
board → image homography leaves pixels of residual even for a perfect detection. The checks
are therefore *local* and *scale-free*:

local homographies
    For every board point, the board points within two pitches (its 3×3 neighbourhood; the
    8 nearest for an asymmetric grid) are fitted with a board → image homography. Lens
    distortion is smooth, so over such a patch a homography fits a correct detection to a
    small fraction of the point spacing; a swapped, missing or foreign point (a clutter blob
    taken for a circle, a row shifted by one) leaves a residual of the order of the spacing.
spacing regularity
    Along every board row and column, the second difference of consecutive image points
    relative to their spacing: perspective and distortion change the spacing slowly, a
    wrong grid changes it abruptly.
orientation
    All local homographies must have the same handedness (no fold in the grid).
size
    Points closer than :data:`MIN_SPACING_PX` cannot be located reliably (checkerboard
    saddles: :data:`MIN_SPACING_PX_BY_KIND`).

The global homography residual is reported (it measures how distorted the view is) but not
used to reject.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from thermokit.boards import BoardSpec

#: A local-homography residual above this fraction of the local point spacing rejects a view…
MAX_LOCAL_RESIDUAL_REL = 0.12
#: …unless it is below this absolute floor (pixel noise of a small, blurred board).
LOCAL_RESIDUAL_FLOOR_PX = 0.5
#: Up to this local score a rejected grid may be correct: on the simulated PanoTherm
#: recordings, close boards in the image corners, found right (0.1–0.9 px from the truth),
#: reach 1.0–1.34 (the lens bends a neighbourhood that spans 20–40 px more than a
#: homography follows); one point a third of the spacing off scores from 1.3, two swapped
#: points or a shifted row from 10. Above it the message says the grid is wrong.
MARGINAL_LOCAL_SCORE = 1.5
#: Largest relative second difference of consecutive points along a board row / column.
MAX_SPACING_IRREGULARITY = 0.6
#: Points closer than this cannot be located to sub-pixel accuracy…
MIN_SPACING_PX = 2.0
#: …except checkerboard corners, fitted as saddle points: at 1.8–2 px apart they are found
#: to 0.08–0.10 px RMS on the simulated PanoTherm recordings, as at 2.0–2.3 px (0.05–0.11),
#: and a 9 × 6 board in the 15° overlap of two PanoTherm cameras is that small.
MIN_SPACING_PX_BY_KIND = {"chess": 1.5}
_MIN_FIT_POINTS = 6
_CONTINUE_TOLERANCE = 0.3  # × point spacing
_CONTINUE_FRACTION = 0.6  # of a side's extrapolated positions


@dataclass(frozen=True)
class ValidationScores:
    """How well a detection fits the board's geometry (all in pixels unless stated).

    Attributes
    ----------
    local_residual_px : largest residual of a local (3×3-neighbourhood) homography fit.
    local_score : largest local residual divided by its limit, ``max(LOCAL_RESIDUAL_FLOOR_PX,
        MAX_LOCAL_RESIDUAL_REL · local spacing)`` (dimensionless; the view passes at ≤ 1).
    local_rms_px : RMS residual over all local fits.
    spacing_irregularity : largest relative second difference along rows / columns.
    min_spacing_px : smallest distance between neighbouring board points.
    global_residual_px : RMS residual of one board → image homography (reported only: lens
        distortion makes it large for correct detections).
    folded : the grid changes handedness somewhere (points out of order).
    spacing_limit_px : the smallest ``min_spacing_px`` accepted for this board kind
        (:data:`MIN_SPACING_PX`, :data:`MIN_SPACING_PX_BY_KIND`).
    """

    local_residual_px: float
    local_score: float
    local_rms_px: float
    spacing_irregularity: float
    min_spacing_px: float
    global_residual_px: float
    folded: bool
    spacing_limit_px: float = MIN_SPACING_PX

    def problem(self) -> str | None:
        """Why the detection is rejected, or ``None`` when it passes."""
        if self.folded:
            return "the detected grid folds over itself (points out of order)"
        if self.min_spacing_px < self.spacing_limit_px:
            return (
                f"board points are only {self.min_spacing_px:.1f} px apart (need ≥ "
                f"{self.spacing_limit_px:g}): bring the board closer"
            )
        if not self.local_score <= 1.0:
            why = (
                "a wrong grid, or a close board bent by the lens where its distortion is "
                "strongest: if the board was whole and near an image corner, take it a "
                "little farther away"
                if self.local_score <= MARGINAL_LOCAL_SCORE
                else "a wrong or mis-ordered grid"
            )
            return (
                f"grid fails the local-homography check: residual {self.local_residual_px:.2f} "
                f"px, {self.local_score:.2f}× the limit ({why})"
            )
        if self.spacing_irregularity > MAX_SPACING_IRREGULARITY:
            return (
                f"irregular spacing along the board rows/columns "
                f"({self.spacing_irregularity:.2f} > {MAX_SPACING_IRREGULARITY:g}): a wrong grid"
            )
        return None

    def as_dict(self) -> dict[str, float | bool]:
        return {
            "local_residual_px": self.local_residual_px,
            "local_score": self.local_score,
            "local_rms_px": self.local_rms_px,
            "spacing_irregularity": self.spacing_irregularity,
            "min_spacing_px": self.min_spacing_px,
            "global_residual_px": self.global_residual_px,
            "folded": self.folded,
        }


# ------------------------------------------------------------------------------ lattice
@dataclass(frozen=True)
class _Lattice:
    neighbourhoods: tuple[np.ndarray, ...]  # indices of each local fit (centre first)
    triples: np.ndarray  # (T, 3) indices (prev, centre, next) along rows / columns
    pairs: np.ndarray  # (P, 2) nearest-neighbour index pairs
    # the neighbourhoods stacked by size, for fitting all local homographies at once
    stacks: tuple[np.ndarray, ...] = ()  # (K, L) index arrays, one per neighbourhood size


def _stacks(hoods: list[np.ndarray]) -> tuple[np.ndarray, ...]:
    sizes = sorted({len(h) for h in hoods})
    return tuple(np.stack([h for h in hoods if len(h) == n]) for n in sizes)


@lru_cache(maxsize=256)
def _lattice(board: BoardSpec, ids: tuple[int, ...] | None = None) -> _Lattice:
    grid = np.rint(board.object_points()[:, :2] / board.pitch_m).astype(int)
    if ids is not None:  # a partial view: the lattice of the points seen
        grid = grid[list(ids)]
    index = {(int(x), int(y)): k for k, (x, y) in enumerate(grid)}
    step = 2 if board.kind == "acircles" else 1
    radius2 = 4.0 if board.kind == "acircles" else 2.0
    d2 = ((grid[:, None, :] - grid[None, :, :]) ** 2).sum(axis=2)
    hoods = []
    for k in range(len(grid)):
        idx = np.nonzero(d2[k] <= radius2)[0]
        if len(idx) >= _MIN_FIT_POINTS:
            hoods.append(np.r_[k, idx[idx != k]])
    if not hoods and len(grid) >= _MIN_FIT_POINTS - 1:  # a tiny board: one fit over all
        hoods.append(np.arange(len(grid)))
    triples = []
    for k, (x, y) in enumerate(grid):
        for dx, dy in ((step, 0), (0, step)):
            a, b = index.get((x - dx, y - dy)), index.get((x + dx, y + dy))
            if a is not None and b is not None:
                triples.append((a, k, b))
    nn = d2[d2 > 0].min() if (d2 > 0).any() else 1
    ii, jj = np.nonzero(np.triu(d2 == nn))
    return _Lattice(
        tuple(hoods),
        np.array(triples, dtype=int).reshape(-1, 3),
        np.stack([ii, jj], axis=1),
        _stacks(hoods),
    )


def _dlt(src: np.ndarray, dst: np.ndarray) -> np.ndarray | None:
    """Normalised DLT homography dst ~ H src, or None when degenerate."""

    def norm(p: np.ndarray) -> np.ndarray:
        c = p.mean(axis=0)
        d = np.linalg.norm(p - c, axis=1).mean()
        s = np.sqrt(2.0) / max(d, 1e-12)
        return np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1.0]])

    ts, td = norm(src), norm(dst)
    a = np.c_[src, np.ones(len(src))] @ ts.T
    b = np.c_[dst, np.ones(len(dst))] @ td.T
    z = np.zeros_like(a)
    rows = np.vstack(
        [
            np.hstack([z, -b[:, 2:3] * a, b[:, 1:2] * a]),
            np.hstack([b[:, 2:3] * a, z, -b[:, 0:1] * a]),
        ]
    )
    _, sing, vt = np.linalg.svd(rows)
    if sing[-2] < 1e-9 * sing[0]:
        return None
    return np.linalg.inv(td) @ vt[-1].reshape(3, 3) @ ts


def _apply(h: np.ndarray, xy: np.ndarray) -> np.ndarray:
    p = np.c_[xy, np.ones(len(xy))] @ h.T
    return p[:, :2] / p[:, 2:3]


def _normalisers(p: np.ndarray) -> np.ndarray:
    """(K, 3, 3) Hartley normalisations of (K, L, 2) point sets (centroid 0, mean norm √2)."""
    c = p.mean(axis=1)
    d = np.linalg.norm(p - c[:, None, :], axis=2).mean(axis=1)
    s = np.sqrt(2.0) / np.maximum(d, 1e-12)
    t = np.zeros((len(p), 3, 3))
    t[:, 0, 0] = t[:, 1, 1] = s
    t[:, :2, 2] = -s[:, None] * c
    t[:, 2, 2] = 1.0
    return t


def _local_fits(obj: np.ndarray, uv: np.ndarray, idx: np.ndarray) -> dict[str, np.ndarray]:
    """Board → image homographies of many same-size neighbourhoods at once (as :func:`_dlt`).

    Parameters
    ----------
    obj : (N, 2) board points (pitch units); uv : (N, 2) image points, pixels.
    idx : (K, L) indices of K neighbourhoods (centre first).

    Returns
    -------
    dict of ``valid`` (K,) bool (a non-degenerate fit with finite residuals), ``res`` (K, L)
    residuals, pixels, ``ratio`` (K, L − 1) image / board distance centre → neighbour,
    ``sign`` (K,) handedness of the fit at the centre.
    """
    src, dst = obj[idx], uv[idx]
    k, n = idx.shape
    ts, td = _normalisers(src), _normalisers(dst)
    one = np.ones((k, n, 1))
    a = np.concatenate([src, one], axis=2) @ ts.transpose(0, 2, 1)
    b = np.concatenate([dst, one], axis=2) @ td.transpose(0, 2, 1)
    z = np.zeros_like(a)
    rows = np.concatenate(
        [
            np.concatenate([z, -b[..., 2:3] * a, b[..., 1:2] * a], axis=2),
            np.concatenate([b[..., 2:3] * a, z, -b[..., 0:1] * a], axis=2),
        ],
        axis=1,
    )
    _, sing, vt = np.linalg.svd(rows)
    valid = ~(sing[:, -2] < 1e-9 * sing[:, 0])
    h = np.linalg.inv(td) @ vt[:, -1].reshape(k, 3, 3) @ ts
    with np.errstate(divide="ignore", invalid="ignore"):
        proj = np.concatenate([src, one], axis=2) @ h.transpose(0, 2, 1)
        res = np.linalg.norm(proj[..., :2] / proj[..., 2:3] - dst, axis=2)
        valid &= np.all(np.isfinite(res), axis=1)
        p = proj[:, 0]  # the centre's homogeneous image point
        jac = (h[:, :2, :2] * p[:, 2, None, None] - p[:, :2, None] * h[:, 2, None, :2]) / (
            p[:, 2, None, None] ** 2
        )
        sign = np.sign(np.linalg.det(jac))
    local = np.linalg.norm(dst[:, 1:] - dst[:, :1], axis=2)
    d_obj = np.linalg.norm(src[:, 1:] - src[:, :1], axis=2)
    return {"valid": valid, "res": res, "ratio": local / d_obj, "sign": sign}


def validate_detection(
    board: BoardSpec, image_points: np.ndarray, ids: np.ndarray | None = None
) -> ValidationScores:
    """Score a detection's geometry against the board (see the module docstring).

    Parameters
    ----------
    board : the board that was detected.
    image_points : (N, 2) float64 pixels (u, v) in board order, N = ``board.n_points``, or
        the points ``ids`` of a partial view.
    ids : (N,) int, which object points ``image_points`` are (a partial view); None = all.

    Returns
    -------
    ValidationScores
        Call :meth:`ValidationScores.problem` for the rejection reason (``None`` = valid).
    """
    obj = board.object_points()[:, :2] / board.pitch_m
    uv = np.asarray(image_points, dtype=np.float64)
    key = None if ids is None else tuple(int(k) for k in np.asarray(ids).ravel())
    if key is not None:
        obj = obj[list(key)]
    lat = _lattice(board, key)
    seg = uv[lat.pairs[:, 0]] - uv[lat.pairs[:, 1]]
    spacing = np.linalg.norm(seg, axis=1)
    min_spacing = float(spacing.min()) if len(spacing) else 0.0
    worst, score, squares, count = 0.0, 0.0, 0.0, 0
    signs: set[float] = set()
    nn_pitch = np.sqrt(2.0) if board.kind == "acircles" else 1.0
    for idx in lat.stacks:  # all local homographies of one neighbourhood size at once
        fit = _local_fits(obj, uv, idx)
        ok = fit["valid"]
        if not ok.all():
            signs.add(0.0)
        if not ok.any():
            continue
        res = fit["res"][ok]
        local_spacing = np.median(fit["ratio"][ok], axis=1) * nn_pitch
        r = res.max(axis=1)
        limit = np.maximum(LOCAL_RESIDUAL_FLOOR_PX, MAX_LOCAL_RESIDUAL_REL * local_spacing)
        worst = max(worst, float(r.max()))
        score = max(score, float((r / limit).max()))
        squares += float((res**2).sum())
        count += res.size
        signs.update(float(x) for x in fit["sign"][ok])
    folded = len(signs - {0.0}) > 1 or 0.0 in signs
    if lat.triples.size:
        a, c, b = (uv[lat.triples[:, k]] for k in range(3))
        half = np.linalg.norm(b - a, axis=1) / 2
        irregularity = float((np.linalg.norm(a - 2 * c + b, axis=1) / np.maximum(half, 1e-9)).max())
    else:
        irregularity = 0.0
    h_all = _dlt(obj, uv)
    if h_all is None:
        global_res = float("inf")
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            global_res = float(np.sqrt(np.mean(np.sum((_apply(h_all, obj) - uv) ** 2, axis=1))))
    return ValidationScores(
        local_residual_px=worst,
        local_score=score if lat.neighbourhoods else float("inf"),
        local_rms_px=float(np.sqrt(squares / count)) if count else float("inf"),
        spacing_irregularity=irregularity,
        min_spacing_px=min_spacing,
        global_residual_px=global_res,
        folded=folded,
        spacing_limit_px=MIN_SPACING_PX_BY_KIND.get(board.kind, MIN_SPACING_PX),
    )


# ------------------------------------------------------------------- board size check
class GridRejected(Exception):
    """A detector found a grid but knows it is not the board (raised inside detectors)."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def lattice_continues(
    grid_rc: np.ndarray, candidates: np.ndarray, *, asymmetric: bool
) -> str | None:
    """Whether a detected grid is part of a larger one (the board spec is too small).

    ``cv2.findCirclesGrid`` happily returns a 5×5 sub-grid of a 5×6 board; for one camera
    that is still a correct, smaller board, but two cameras of a rig may pick different
    sub-grids. The lattice is extrapolated one step beyond each side of the grid; when most
    of a side's extrapolated positions hold a candidate feature, the board is larger than
    the spec.

    Parameters
    ----------
    grid_rc : (rows, cols, 2) float64 pixels, the grid in the detector's row-major order
        (for an asymmetric grid, rows alternate by half a step, as OpenCV orders them).
    candidates : (M, 2) float64 every feature the detector saw, pixels.
    asymmetric : the rows alternate (``acircles``): the row beyond an edge is aligned with
        the row two before it.

    Returns
    -------
    A reason for the user, or None when no side continues.
    """
    rows, cols = grid_rc.shape[:2]
    if len(candidates) == 0:
        return None
    sides: dict[str, np.ndarray] = {}
    if cols >= 2:
        sides["left"] = 2 * grid_rc[:, 0] - grid_rc[:, 1]
        sides["right"] = 2 * grid_rc[:, -1] - grid_rc[:, -2]
    if asymmetric and rows >= 4:
        sides["top"] = 2 * grid_rc[1] - grid_rc[3]
        sides["bottom"] = 2 * grid_rc[-2] - grid_rc[-4]
    elif not asymmetric and rows >= 2:
        sides["top"] = 2 * grid_rc[0] - grid_rc[1]
        sides["bottom"] = 2 * grid_rc[-1] - grid_rc[-2]
    flat = grid_rc.reshape(-1, 2)
    d = np.linalg.norm(flat[:, None, :] - flat[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    spacing = float(np.median(d.min(axis=1)))
    for side, predicted in sides.items():
        dist = np.linalg.norm(predicted[:, None, :] - candidates[None, :, :], axis=2).min(axis=1)
        hits = int((dist < _CONTINUE_TOLERANCE * spacing).sum())
        if hits >= max(2, int(np.ceil(_CONTINUE_FRACTION * len(predicted)))):
            return (
                f"the pattern continues beyond the {side} edge ({hits} of {len(predicted)} "
                "further features found): the board is larger than the spec — check "
                "cols×rows in --board"
            )
    return None
