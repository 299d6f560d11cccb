"""Mask boards seen small and oblique near the image edge (3-px holes, strong distortion).

These are the views two neighbouring PanoTherm cameras share, and the rig calibration needs
them. The frames are drawn by tests/calib/_drawn.py (ray-cast through the true lens).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.calib._drawn import render_board
from tests.tolerances import DETECT_MASK_EDGE_RMS_PX, DETECT_MAX_PX
from thermokit.boards import BoardSpec
from thermokit.calib import BoardDetection, Rejection, board_symmetries, find_board
from thermokit.calib._detect_mask import _candidates, _corners_from_centres
from thermokit.calib._preprocess import preprocess
from thermokit.camera import PinholeCamera
from thermokit.geometry import apply_transform, transform_from
from thermokit.sim import panotherm_camera

CAMERA = panotherm_camera()
BOARD = BoardSpec.parse("mask:6x4:40mm")
#: (pixel of the board centre's ray, distance m, yaw, roll °): boards 35–45 px wide at the
#: left and right image edges, turned 45–60° away from the camera
#: grey levels as on the simulated calibration recordings: holes show a warm wall, the plate
#: is a little warmer than the room around the board (so the whole board is a bright region)
LEVELS = {"background": 6000.0, "board_level": 6150.0, "feature_level": 7700.0}
EDGE_VIEWS = [
    ((30.0, 120.0), 1.8, -60.0, 0.0),
    ((30.0, 120.0), 1.8, -45.0, 20.0),
    ((290.0, 120.0), 1.8, 45.0, 0.0),
]


def _pose(
    uv: tuple[float, float], distance_m: float, yaw_deg: float, roll_deg: float
) -> np.ndarray:
    ray = CAMERA.unproject(np.array([uv]))[0]
    rot = Rotation.from_euler("xyz", [10.0, yaw_deg, roll_deg], degrees=True).as_matrix()
    return transform_from(rot, ray * distance_m - rot @ BOARD.center_m)


def _hole_centres_m() -> np.ndarray:
    """(rows, cols, 3) board-frame centres of the holes: hole (a, b) spans [2a, 2a+1] pitches."""
    b, a = np.mgrid[0 : BOARD.rows, 0 : BOARD.cols]
    xy = np.stack([2 * a + 0.5, 2 * b + 0.5], axis=-1) * BOARD.pitch_m
    return np.concatenate([xy, np.zeros((BOARD.rows, BOARD.cols, 1))], axis=-1)


def _errors(det: BoardDetection, uv_true: np.ndarray) -> np.ndarray:
    """(N,) px distances to the truth, under the board symmetry that fits best."""
    perm = min(
        board_symmetries(BOARD), key=lambda p: float(((det.image_points[p] - uv_true) ** 2).sum())
    )
    return np.linalg.norm(det.image_points[perm] - uv_true, axis=1)


@pytest.mark.parametrize("view", EDGE_VIEWS)
def test_small_oblique_board_at_the_image_edge_is_detected_accurately(view) -> None:
    image, uv_true = render_board(CAMERA, BOARD, _pose(*view), np.random.default_rng(0), **LEVELS)
    assert CAMERA.in_image(uv_true, 2.0).all()
    side_px = np.linalg.norm(np.diff(uv_true.reshape(8, 12, 2), axis=1), axis=-1).min()
    assert side_px < 3.5  # holes of about 3 px (at most 3.5 px wide somewhere)
    det = find_board(image, BOARD, source="edge")
    assert isinstance(det, BoardDetection), det.reason
    assert det.scores.problem() is None
    e = _errors(det, uv_true)
    assert np.sqrt(np.mean(e**2)) <= DETECT_MASK_EDGE_RMS_PX
    assert e.max() <= DETECT_MAX_PX


def test_holes_inside_a_board_sized_region_are_all_candidates() -> None:
    """A distant board is one bright convex quadrilateral itself.

    It must not swallow the holes near its centre as nested duplicates.
    """
    cam_from_board = _pose(*EDGE_VIEWS[1])
    image, _ = render_board(CAMERA, BOARD, cam_from_board, np.random.default_rng(1), **LEVELS)
    centres_m = _hole_centres_m().reshape(-1, 3)
    holes_uv = CAMERA.project(apply_transform(cam_from_board, centres_m))
    found = np.array([q.mean(axis=0) for q in _candidates(preprocess(image, "stretch"))])
    nearest = np.linalg.norm(holes_uv[:, None] - found[None], axis=2).min(axis=1)
    assert np.all(nearest < 0.6), f"{np.sum(nearest >= 0.6)} holes without a candidate"


@pytest.mark.parametrize("lens", ["ideal", "panotherm"])
def test_corners_from_hole_centres_follow_the_perspective(lens: str) -> None:
    """The local homography of the hole centres puts the corners where the camera sees them.

    Exactly for a pinhole, to a small fraction of a pixel through the 105° lens's edge.
    """
    camera = CAMERA if lens == "panotherm" else PinholeCamera(CAMERA.K, CAMERA.resolution_wh)
    cam_from_board = _pose(*EDGE_VIEWS[0])
    centres_m = _hole_centres_m()
    centres_uv = camera.project(apply_transform(cam_from_board, centres_m.reshape(-1, 3)))
    corners = _corners_from_centres(centres_uv.reshape(BOARD.rows, BOARD.cols, 2))
    assert corners is not None and corners.shape == (2 * BOARD.rows, 2 * BOARD.cols, 2)
    uv_true = camera.project(apply_transform(cam_from_board, BOARD.object_points()))
    e = np.linalg.norm(corners.reshape(-1, 2) - uv_true, axis=1)
    assert e.max() <= (1e-4 if lens == "ideal" else 0.25)


@pytest.mark.parametrize(
    "view",
    [
        ((6.0, 120.0), 1.5, -45.0, 0.0),  # a third of the board outside the image
        ((40.0, 150.0), 0.8, -30.0, 0.0),  # one corner of one hole outside the image
    ],
)
def test_board_cut_by_the_image_edge_is_not_detected(view) -> None:
    """More recall must not turn a partly visible board into a detection.

    A hole the image edge cuts would be fitted to its visible part, its outer corners
    extrapolated.
    """
    image, uv_true = render_board(CAMERA, BOARD, _pose(*view), np.random.default_rng(0), **LEVELS)
    inside = CAMERA.in_image(uv_true)
    assert 0.5 < inside.mean() < 1.0
    assert isinstance(find_board(image, BOARD, source="cut"), Rejection)


def _radial_bias(det: BoardDetection, uv_true: np.ndarray) -> float:
    """Mean error along the direction away from the image centre, pixels."""
    perm = min(
        board_symmetries(BOARD), key=lambda p: float(((det.image_points[p] - uv_true) ** 2).sum())
    )
    out = uv_true - np.array(CAMERA.resolution_wh) / 2
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    return float(np.mean(np.sum((det.image_points[perm] - uv_true) * out, axis=1)))


def test_large_holes_at_the_image_corner_have_bent_sides(monkeypatch) -> None:
    """A close board in the image corner: letting the sides bend removes the corners' radial bias.

    The lens bends each hole's sides, and corners taken from straight side lines move along the
    image radius (noise-free frame).
    """
    from thermokit.calib import _detect_mask

    cam_from_board = _pose((85.0, 70.0), 0.45, -25.0, 10.0)
    image, uv_true = render_board(CAMERA, BOARD, cam_from_board, np.random.default_rng(2),
                                  noise_counts=0.0, **LEVELS)  # fmt: skip
    assert CAMERA.in_image(uv_true, 4.0).all()
    side_px = np.linalg.norm(np.diff(uv_true.reshape(8, 12, 2), axis=1), axis=-1)
    assert np.median(side_px) > 8  # holes large enough to bend visibly
    bent = find_board(image, BOARD, source="corner")
    monkeypatch.setattr(_detect_mask, "_CURVED_MIN_SIDE_PX", np.inf)
    straight = find_board(image, BOARD, source="corner")
    assert isinstance(bent, BoardDetection) and isinstance(straight, BoardDetection)
    bias_bent, bias_straight = _radial_bias(bent, uv_true), _radial_bias(straight, uv_true)
    assert abs(bias_bent) < 0.01 and abs(bias_straight) > 0.03  # measured: 0.002, 0.040
    rms_bent = np.sqrt(np.mean(_errors(bent, uv_true) ** 2))
    assert rms_bent < 0.6 * np.sqrt(np.mean(_errors(straight, uv_true) ** 2))  # 0.047, 0.091
