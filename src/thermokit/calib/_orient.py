"""One board orientation for every detector and every camera.

``cv2.findCirclesGrid`` and the chessboard detectors order the points "as the grid appears in
the image": a symmetric grid may come back rotated by 180° (OpenCV's 4×11 asymmetric grid:
mirrored) with respect to the physical board. For
one camera this only changes the board pose, but two cameras of a rig seeing the *same*
board at the same instant must agree on which point is which.

Every detection is therefore put into a canonical order: among the board's symmetries (the
rotations and reflections of the point lattice onto itself) the one is chosen that makes the
board → image map orientation-preserving (the board seen from its front: board x right,
y down, as the camera's axes) and turns the board's x axis closest to the image's +u axis.
For cameras with little roll (a vehicle rig, a hand-held camera) this is the same physical
order in every camera that sees the board's front.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from thermokit.boards import BoardSpec

_DIHEDRAL = tuple(
    np.array(m, dtype=float)
    for m in (
        [[1, 0], [0, 1]],
        [[-1, 0], [0, -1]],
        [[-1, 0], [0, 1]],
        [[1, 0], [0, -1]],
        [[0, 1], [1, 0]],
        [[0, -1], [-1, 0]],
        [[0, -1], [1, 0]],
        [[0, 1], [-1, 0]],
    )
)


@lru_cache(maxsize=32)
def board_symmetries(board: BoardSpec) -> tuple[np.ndarray, ...]:
    """Permutations ``perm`` mapping the board's point set onto itself.

    ``object_points[perm[k]]`` is where point ``k`` lands under the symmetry; the identity
    comes first.

    Returns
    -------
    tuple of (N,) int arrays
    """
    grid = board.object_points()[:, :2] / board.pitch_m
    centre = (grid.min(axis=0) + grid.max(axis=0)) / 2
    key = {tuple(np.rint(2 * p).astype(int)): k for k, p in enumerate(grid - centre)}
    perms: list[np.ndarray] = []
    for m in _DIHEDRAL:
        moved = (grid - centre) @ m.T
        idx = [key.get(tuple(np.rint(2 * p).astype(int))) for p in moved]
        if all(i is not None for i in idx):
            perm = np.array(idx, dtype=int)
            if not any(np.array_equal(perm, q) for q in perms):
                perms.append(perm)
    return tuple(perms)


def _affine_fit(obj: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(2, 2) linear part of the least-squares affine map board (pitches) → image."""
    a = np.c_[obj - obj.mean(axis=0), np.ones(len(obj))]
    coef, *_ = np.linalg.lstsq(a, uv - uv.mean(axis=0), rcond=None)
    return coef[:2].T


def canonical_order(board: BoardSpec, image_points: np.ndarray) -> np.ndarray:
    """Reorder a detection so the board is seen front-facing with x towards +u.

    Parameters
    ----------
    board : the detected board.
    image_points : (N, 2) float64 pixels in a detector's board order.

    Returns
    -------
    (N, 2) float64 pixels: ``out[k]`` is the image of ``board.object_points()[k]``.
    """
    obj = board.object_points()[:, :2] / board.pitch_m
    uv = np.asarray(image_points, dtype=np.float64)
    best, best_score = uv, -np.inf
    for perm in board_symmetries(board):
        # the candidate says: object point perm[k] is seen at uv[k]
        cand = np.empty_like(uv)
        cand[perm] = uv
        jac = _affine_fit(obj, cand)
        if np.linalg.det(jac) <= 0:
            continue
        x_dir = jac[:, 0] / max(np.linalg.norm(jac[:, 0]), 1e-12)
        y_dir = jac[:, 1] / max(np.linalg.norm(jac[:, 1]), 1e-12)
        score = x_dir[0] + y_dir[1]
        if score > best_score + 1e-9:
            best, best_score = cand, score
    return best
