"""Checkerboard detection: the detectors search the crowds of strong saddles first.

Then they search the whole frame (thermokit.calib._detect_chess).
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.calib._drawn import random_pose, render_board
from tests.tolerances import DETECT_CHESS_RMS_PX
from thermokit.boards import BoardSpec
from thermokit.calib import BoardDetection, Rejection, _detect_chess, _detection, find_board
from thermokit.calib._preprocess import preprocess
from thermokit.sim import panotherm_camera

CAMERA = panotherm_camera()
BOARD = BoardSpec.parse("chess:9x6:25mm")


def _view_with_clutter(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A drawn checkerboard view, and a warm textured panel in the half of the frame it is not in.

    The panel is a crowd of noise saddles, like a heater or a sunlit wall.
    """
    rng = np.random.default_rng(seed)
    pose = random_pose(CAMERA, BOARD, rng, distance_m=(0.35, 0.45), max_tilt_deg=25)
    image, uv_true = render_board(CAMERA, BOARD, pose, rng)
    frame = image.astype(np.float64)
    lo, hi = uv_true.min(axis=0), uv_true.max(axis=0)

    def gap(x0: int, y0: int) -> float:  # distance between the panel and the board's corners
        dx = max(lo[0] - (x0 + 70), x0 - hi[0], 0.0)
        dy = max(lo[1] - (y0 + 40), y0 - hi[1], 0.0)
        return float(np.hypot(dx, dy))

    x0, y0 = max(((x, y) for x in (30, 220) for y in (30, 170)), key=lambda c: gap(*c))
    assert gap(x0, y0) > 40, "test setup: no room for the panel"
    frame[y0 : y0 + 40, x0 : x0 + 70] += 1500 + rng.normal(0, 150, (40, 70))
    return np.clip(frame, 0, 65535).astype(np.uint16), uv_true


def _sb_calls(monkeypatch: pytest.MonkeyPatch) -> list[tuple[tuple[int, ...], int]]:
    """Record (image shape, flags) of every findChessboardCornersSB call."""
    calls: list[tuple[tuple[int, ...], int]] = []
    real = _detect_chess.cv2.findChessboardCornersSB

    def spy(image, size, flags=0):
        calls.append((image.shape, flags))
        return real(image, size, flags=flags)

    monkeypatch.setattr(_detect_chess.cv2, "findChessboardCornersSB", spy)
    return calls


@pytest.mark.parametrize("seed", [1, 2])
def test_the_board_is_found_in_its_saddle_crowd_region(
    monkeypatch: pytest.MonkeyPatch, seed: int
) -> None:
    image, uv_true = _view_with_clutter(seed)
    regions = _detect_chess.saddle_regions(image, int(np.ceil(0.5 * BOARD.n_points)))
    inside = [
        bool(np.all((uv_true >= (x0, y0)) & (uv_true < (x1, y1)))) for x0, y0, x1, y1 in regions
    ]
    assert sum(inside) == 1, regions  # the board's corners are one crowd
    assert len(regions) >= 2  # … and the panel's noise saddles another
    calls = _sb_calls(monkeypatch)
    det = find_board(image, BOARD)
    assert isinstance(det, BoardDetection)
    e = np.linalg.norm(det.image_points - uv_true, axis=1)
    assert np.sqrt(np.mean(e**2)) <= DETECT_CHESS_RMS_PX
    h, w = image.shape
    s = _detect_chess._upsampling(w)
    assert calls and all(shape[0] * shape[1] < h * s * w * s for shape, _ in calls)


def test_the_whole_frame_is_searched_when_no_crop_holds_the_board(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    image, uv_true = _view_with_clutter(1)
    monkeypatch.setattr(_detect_chess, "_crowd_regions", lambda pts, shape, n: [(0, 0, 40, 40)])
    calls = _sb_calls(monkeypatch)
    u8 = preprocess(image, "stretch")
    found = _detect_chess.find_chessboard(u8, BOARD, image)
    assert found is not None and found[1] == "sb"
    h, w = image.shape
    s = _detect_chess._upsampling(w)
    assert calls[-1] == ((h * s, w * s), _detect_chess._SB_FAST_FLAGS)
    uv = found[0]
    # the detector's order may differ from the board's; compare as sets of points
    nearest = np.linalg.norm(uv[:, None] - uv_true[None], axis=2).min(axis=1)
    assert np.sqrt(np.mean(nearest**2)) <= DETECT_CHESS_RMS_PX


def test_a_textured_panel_alone_is_no_checkerboard(monkeypatch: pytest.MonkeyPatch) -> None:
    """No false positive; and the whole frame is searched once, not once per preprocessing."""
    rng = np.random.default_rng(5)
    frame = 6000 + rng.normal(0, 20, (240, 320))
    frame[80:140, 100:220] += 1500 + rng.normal(0, 150, (60, 120))
    image = frame.astype(np.uint16)
    assert _detect_chess.strong_saddles(image) >= BOARD.n_points  # the cheap gate lets it in
    calls = _sb_calls(monkeypatch)
    passes: list[str] = []
    real = _detection._DETECTORS["chess"]

    def detector(u8, img, board, name, memo):
        passes.append(name)
        return real[0](u8, img, board, name, memo)

    monkeypatch.setitem(_detection._DETECTORS, "chess", (detector, real[1]))
    assert isinstance(find_board(image, BOARD), Rejection)
    assert passes == ["stretch", "clahe"]  # both preprocessings were searched
    s = _detect_chess._upsampling(320)
    whole = [flags for shape, flags in calls if shape == (240 * s, 320 * s)]
    assert whole == [_detect_chess._SB_FAST_FLAGS]


# A corner put on the wrong feature is that far off (squares of ~3 px); repaired, it is back
# to the saddle's accuracy on these small squares.
WRONG_CORNER_PX = 1.5
REPAIRED_CORNER_PX = 0.3


def _small_board_view(seed: int) -> tuple[np.ndarray, np.ndarray, float]:
    rng = np.random.default_rng(seed)
    pose = random_pose(CAMERA, BOARD, rng, distance_m=(0.9, 1.0), max_tilt_deg=20)
    image, uv_true = render_board(CAMERA, BOARD, pose, rng)
    cols, rows = BOARD.pattern_size
    half = max(1.0, 0.25 * _detect_chess._min_spacing(uv_true, cols, rows))
    return image, uv_true, half


@pytest.mark.parametrize("which", ["detector", "refinement"])
def test_one_corner_on_the_wrong_feature_is_repaired(which: str) -> None:
    """A bad detector corner is replaced by a measurement that agrees with its neighbours.

    Bad: a detector corner on the wrong feature (the refinement keeps it: it moves > 1 px), or
    a good detector corner that the refinement pulled away. The other corners are untouched.
    """
    image, uv_true, half = _small_board_view(4)
    k = 22  # an inner corner (row 2, column 4)
    off = WRONG_CORNER_PX * np.array([0.6, -0.8])
    detected = uv_true.copy()
    if which == "detector":
        detected[k] += off
    refined = _detect_chess.refine_saddles(image, detected, half)
    if which == "refinement":
        refined[k] = uv_true[k] + off
    assert np.linalg.norm(refined[k] - uv_true[k]) > 1.0  # the fault is there before
    out = _detect_chess.repair_isolated_corners(image, detected, refined, BOARD, half)
    assert np.linalg.norm(out[k] - uv_true[k]) <= REPAIRED_CORNER_PX
    others = np.arange(len(out)) != k
    np.testing.assert_array_equal(out[others], refined[others])


def test_a_corner_without_an_agreeing_measurement_is_left() -> None:
    """Nothing is invented: with no saddle in the image, the corner stays where it was.

    The detector's own corner is just as far off; validation then judges the view.
    """
    image, uv_true, half = _small_board_view(4)
    blank = np.full_like(image, int(np.median(image)))
    bad = uv_true.copy()
    bad[22] += WRONG_CORNER_PX * np.array([0.6, -0.8])
    out = _detect_chess.repair_isolated_corners(blank, bad, bad, BOARD, half)
    np.testing.assert_array_equal(out, bad)


#: The systematic (mean) error of refined corners on a close, sharp view: the saddle fit's
#: window must be centred on the estimate (noise averages out over the 54 corners).
SADDLE_BIAS_PX = 0.015


@pytest.mark.parametrize("half", [2.0, 2.7, 3.22])
def test_saddle_refinement_has_no_bias_for_any_window(half: float) -> None:
    """Started at the true corners, the refined corners of a close board have no common shift.

    Whatever the half-window: one that is not a multiple of the 0.5 px sampling used to be
    sampled off-centre and moved every corner up and left by 0.05–0.1 px.
    """
    rng = np.random.default_rng(11)
    pose = random_pose(CAMERA, BOARD, rng, distance_m=(0.35, 0.4), max_tilt_deg=10)
    image, uv_true = render_board(CAMERA, BOARD, pose, rng, gradient_counts=0.0)
    refined = _detect_chess.refine_saddles(image, uv_true, half)
    shift = (refined - uv_true).mean(axis=0)
    assert np.all(np.abs(shift) <= SADDLE_BIAS_PX), shift
