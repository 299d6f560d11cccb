"""Circle grids oblique at the edge of the PanoTherm lens (the views two rig cameras share).

There the board's circles are 2–4 px apart, foreshortened and compressed by the lens
distortion: the blob detector pulls the centres of crowded circles towards their neighbours
or misses a circle altogether, and ``cv2.findCirclesGrid`` cannot order a strongly skewed
grid. Frames are drawn with tests/calib/_drawn.py (ray-cast through the true lens).
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from tests.calib._drawn import render_board
from tests.tolerances import DETECT_CIRCLES_RMS_PX, DETECT_MAX_PX
from thermokit.boards import BoardSpec
from thermokit.calib import BoardDetection, board_symmetries, detect_board, validate_detection
from thermokit.calib._detect_circles import (
    _walk,
    grid_from_candidates,
    missed_blobs,
    recentre_blobs,
    walk_lattice,
)
from thermokit.calib._orient import canonical_order
from thermokit.geometry import apply_transform, transform_from, transform_from_rvec_tvec
from thermokit.sim import panotherm_camera

CAMERA = panotherm_camera()


def _pose(board: BoardSpec, uv: tuple[float, float], distance_m: float, yaw_deg: float,
          pitch_deg: float = 0.0) -> np.ndarray:  # fmt: skip
    """``cam_from_board``: the board centre on the ray of pixel ``uv``, turned by ``yaw_deg``.

    Turned about its y axis by ``yaw_deg`` (and about its x axis by ``pitch_deg``).
    """
    ray = CAMERA.unproject(np.array([uv], dtype=np.float64))[0]
    rot = Rotation.from_euler("xyz", [pitch_deg, yaw_deg, 0.0], degrees=True).as_matrix()
    return transform_from(rot, ray * distance_m - rot @ board.center_m)


def _rms_vs_truth(board: BoardSpec, uv: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """RMS and largest error of a detection against the true points (any board symmetry)."""
    errors = [np.linalg.norm(uv[perm] - truth, axis=1) for perm in board_symmetries(board)]
    best = min(errors, key=lambda e: float(np.mean(e**2)))
    return float(np.sqrt(np.mean(best**2))), float(best.max())


def _assert_found_accurately(
    board: BoardSpec, pose: np.ndarray, margin_px: float, source: str
) -> BoardDetection:
    """Draw ``board`` at ``pose``, detect it, and check its centres against the truth.

    The board lies wholly ``margin_px`` inside the image; the check is on the RMS and the worst
    point.
    """
    image, truth = render_board(CAMERA, board, pose, np.random.default_rng(3))
    assert CAMERA.in_image(truth, margin_px).all()
    det = detect_board(image, board, source=source)
    assert isinstance(det, BoardDetection)
    rms, worst = _rms_vs_truth(board, det.image_points, truth)
    assert rms <= DETECT_CIRCLES_RMS_PX
    assert worst <= DETECT_MAX_PX
    return det


# Boards 2–3 m away near the left / right image edge, turned 20–40° (circles 2.9–3.6 px
# apart): the detector before the blob recentring and the lattice walk found none of them.
EDGE_VIEWS = [
    ("acircles:4x11:30mm", (292.0, 120.0), 2.0, 20.0),
    ("acircles:4x11:30mm", (292.0, 120.0), 2.0, 40.0),
    ("circles:5x6:50mm", (28.0, 200.0), 2.5, -20.0),
    ("circles:5x6:50mm", (28.0, 200.0), 2.5, -40.0),
]


@pytest.mark.parametrize(("spec", "uv", "distance_m", "yaw_deg"), EDGE_VIEWS)
def test_oblique_board_at_the_image_edge_is_found_accurately(
    spec: str, uv: tuple[float, float], distance_m: float, yaw_deg: float
) -> None:
    board = BoardSpec.parse(spec)
    det = _assert_found_accurately(board, _pose(board, uv, distance_m, yaw_deg), 2.0, "edge")
    assert validate_detection(board, det.image_points).problem() is None


def _spots(shape: tuple[int, int], centres: np.ndarray, sigma_px: float = 0.8) -> np.ndarray:
    """(H, W) uint8: dark Gaussian spots on a grey background."""
    yy, xx = np.mgrid[: shape[0], : shape[1]].astype(np.float64)
    dark = np.zeros(shape)
    for cx, cy in centres:
        dark += np.exp(-0.5 * ((xx - cx) ** 2 + (yy - cy) ** 2) / sigma_px**2)
    return np.clip(200.0 - 180.0 * dark, 0, 255).astype(np.uint8)


def _spot_grid(step_px: float = 3.2) -> np.ndarray:
    gx, gy = np.meshgrid(np.arange(6) * step_px + 10.3, np.arange(5) * step_px + 8.7)
    return np.stack([gx.ravel(), gy.ravel()], axis=1)


def test_recentring_undoes_the_pull_towards_a_neighbour() -> None:
    """A centre 1.2 px off towards its neighbour goes back onto its own spot.

    That offset is what the blob detector reports for a small crowded circle; the other centres
    stay where they are.
    """
    centres = _spot_grid()
    u8 = _spots((40, 40), centres)
    start = centres.copy()
    start[7] += [1.2, 0.0]
    moved = recentre_blobs(u8, start)
    assert np.linalg.norm(moved[7] - centres[7]) < 0.1
    assert np.abs(moved - centres).max() < 0.15  # 8-bit spots, one-sided rings at the edge


def test_a_missed_circle_is_added_but_not_one_cut_by_the_border() -> None:
    centres = _spot_grid()
    u8 = _spots((40, 40), np.vstack([centres, [[0.2, 30.0]]]))  # + a spot cut by the border
    seen = np.delete(centres, 14, axis=0)
    # what the caller passes: each blob's distance to its third nearest blob
    d = np.sort(np.linalg.norm(seen[:, None] - seen[None], axis=2), axis=1)[:, 3]
    found = missed_blobs(u8, seen, d)
    assert len(found) == 1
    assert np.linalg.norm(recentre_blobs(u8, np.vstack([seen, found]))[-1] - centres[14]) < 0.1
    assert missed_blobs(u8, centres, np.full(len(centres), 3.2)).shape == (0, 2)


def test_the_lattice_walk_orders_a_grid_the_opencv_finder_cannot() -> None:
    """An asymmetric grid seen steeply from the side near the image corner, with clutter next to it.

    Perspective and lens distortion together.
    """
    board = BoardSpec.parse("acircles:4x11:30mm")
    pose = _pose(board, (260.0, 60.0), 0.7, -50.0, pitch_deg=50.0)
    truth = CAMERA.project(apply_transform(pose, board.object_points()))
    rng = np.random.default_rng(1)
    lo, hi = truth.min(axis=0), truth.max(axis=0)
    clutter = rng.uniform(lo - 15, hi + 15, (40, 2))
    spacing = np.sort(np.linalg.norm(truth[:, None] - truth[None], axis=2), axis=1)[:, 1]
    far = np.linalg.norm(clutter[:, None] - truth[None], axis=2).min(axis=1) > spacing.mean()
    points = np.vstack([truth, clutter[far][:5]])
    assert grid_from_candidates(truth, board.pattern_size, cv2.CALIB_CB_ASYMMETRIC_GRID) is None
    grid = walk_lattice(points, board)
    assert grid is not None
    np.testing.assert_allclose(canonical_order(board, grid), canonical_order(board, truth))
    # a random scatter is not a board
    assert walk_lattice(rng.uniform(0, 100, (60, 2)), board) is None


# Close boards (0.5–0.7 m) turned 40–90° in the image corners of the PanoTherm lens, where
# perspective and distortion change the lattice step within a few circles: board poses of
# views from the simulated acircles:4x11:30mm calibration recordings (seeds 0 and 1) that the
# walk alone could not order (the step-repeating prediction misses a corner circle by more
# than its tolerance, or reaches it only diagonally), drawn here by the independent renderer.
CORNER_VIEWS = [
    ((-1.0233, -0.8684, -0.289), (-0.6195, 0.1598, 0.5492)),
    ((0.065, -1.0346, -0.0944), (-0.6093, -0.4336, 0.4881)),
    ((0.2705, 1.1921, 0.1586), (0.5272, -0.4874, 0.6676)),
    ((-0.5237, 0.8078, 0.176), (0.5583, 0.1706, 0.7396)),
]


@pytest.mark.parametrize(("rvec", "tvec"), CORNER_VIEWS)
def test_a_close_board_in_the_image_corner_is_ordered_and_found(
    rvec: tuple[float, ...], tvec: tuple[float, ...]
) -> None:
    board = BoardSpec.parse("acircles:4x11:30mm")
    pose = transform_from_rvec_tvec(np.array(rvec), np.array(tvec))
    _assert_found_accurately(board, pose, 4.0, "corner")


@pytest.mark.parametrize(("rvec", "tvec"), CORNER_VIEWS)
def test_the_lattice_walk_completes_the_corner_circles_its_step_prediction_misses(
    rvec: tuple[float, ...], tvec: tuple[float, ...]
) -> None:
    """Exact points of the corner views: the last step, repeated, labels 40–43 of the 44 circles.

    That holds from every seed; the local homographies of the labelled neighbours reach the
    rest, in the right order.
    """
    board = BoardSpec.parse("acircles:4x11:30mm")
    pose = transform_from_rvec_tvec(np.array(rvec), np.array(tvec))
    truth = CAMERA.project(apply_transform(pose, board.object_points()))
    knn = cKDTree(truth).query(truth, k=11)[1]
    centre = int(np.argmin(np.linalg.norm(truth - np.median(truth, axis=0), axis=1)))
    assert len(_walk(truth, centre, knn)) < board.n_points
    grid = walk_lattice(truth, board)
    assert grid is not None
    np.testing.assert_allclose(canonical_order(board, grid), canonical_order(board, truth))


# Close symmetric boards (0.5–0.65 m) near the image corners, poses from the simulated
# circles:5x6:50mm calibration recordings: OpenCV's clustering grid finder returns
# found=True with a grid that holds some candidates twice.
CLUSTER_DUPLICATE_VIEWS = [
    ((-0.3519, 0.0848, 0.1042), (0.4567, 0.2175, 0.6204)),
    ((-0.1308, 0.5212, 0.2505), (0.4726, -0.5174, 0.6047)),
    ((-0.1002, -0.329, -0.1794), (-0.6207, -0.4733, 0.5081)),
]


@pytest.mark.parametrize(("rvec", "tvec"), CLUSTER_DUPLICATE_VIEWS)
def test_a_grid_holding_a_candidate_twice_is_not_taken_from_opencv(
    rvec: tuple[float, ...], tvec: tuple[float, ...]
) -> None:
    board = BoardSpec.parse("circles:5x6:50mm")
    pose = transform_from_rvec_tvec(np.array(rvec), np.array(tvec))
    truth = CAMERA.project(apply_transform(pose, board.object_points()))
    cand = np.ascontiguousarray(truth, dtype=np.float32).reshape(-1, 1, 2)
    flags = cv2.CALIB_CB_SYMMETRIC_GRID | cv2.CALIB_CB_CLUSTERING
    found, raw = cv2.findCirclesGrid(  # type: ignore[call-overload]
        cand, board.pattern_size, flags, None, cv2.CirclesGridFinderParameters()
    )
    assert found and len(np.unique(raw.reshape(-1, 2), axis=0)) < board.n_points
    grid = grid_from_candidates(truth, board.pattern_size, cv2.CALIB_CB_SYMMETRIC_GRID)
    assert grid is None or len(np.unique(grid, axis=0)) == board.n_points
    # the whole detector orders the drawn view by the lattice walk instead
    _assert_found_accurately(board, pose, 0.0, "corner")
