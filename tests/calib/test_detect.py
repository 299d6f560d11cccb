"""Board detection on drawn thermal images (tests/calib/_drawn.py) and on real frames."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.calib._drawn import random_pose, render_board
from tests.tolerances import (
    DETECT_CHESS_RMS_PX,
    DETECT_CIRCLES_RMS_PX,
    DETECT_MASK_RMS_PX,
    DETECT_MAX_PX,
)
from thermokit import InvalidInputError, PatternNotFoundError
from thermokit.boards import BoardSpec
from thermokit.calib import (
    PREPROCESSING,
    BoardDetection,
    Rejection,
    _detect_circles,
    _detection,
    detect_board,
    detect_views,
    find_board,
    validate_detection,
)
from thermokit.calib._detect_circles import (
    candidate_groups,
    crowded_candidates,
    grid_from_candidates,
    max_candidates,
)
from thermokit.calib._orient import canonical_order
from thermokit.camera import PinholeCamera
from thermokit.io import read_image
from thermokit.sim import panotherm_camera
from thermokit.thermal import ThermalFrame

CAMERA = panotherm_camera()
# board → (distance range m, RMS tolerance)
BOARDS = {
    "acircles:4x11:20mm": ((0.25, 0.4), DETECT_CIRCLES_RMS_PX),
    "circles:5x6:40mm": ((0.45, 0.7), DETECT_CIRCLES_RMS_PX),
    "chess:9x6:25mm": ((0.3, 0.45), DETECT_CHESS_RMS_PX),
    "mask:6x4:20mm": ((0.25, 0.4), DETECT_MASK_RMS_PX),
}
WARM = {}  # warm features on a cool board (holes in front of a warm wall, heated squares)
COLD = {"board_level": 7400.0, "feature_level": 6200.0}  # the inverse polarity


def _views(spec: str, n: int, seed: int, camera: PinholeCamera = CAMERA, **levels):
    board = BoardSpec.parse(spec)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        pose = random_pose(camera, board, rng, distance_m=BOARDS[spec][0], max_tilt_deg=30)
        out.append(render_board(camera, board, pose, rng, **levels))
    return board, out


@pytest.mark.parametrize("polarity", ["warm", "cold"])
@pytest.mark.parametrize("spec", list(BOARDS))
def test_detects_every_board_kind_in_both_polarities(spec: str, polarity: str) -> None:
    board, views = _views(spec, 3, seed=11, **(WARM if polarity == "warm" else COLD))
    errors = []
    for image, uv_true in views:
        det = detect_board(image, board, source="drawn")
        assert isinstance(det, BoardDetection)
        assert det.image_points.shape == (board.n_points, 2)
        assert det.image_points.dtype == np.float64
        assert det.object_points.shape == (board.n_points, 3)
        assert det.resolution_wh == CAMERA.resolution_wh
        assert det.preprocessing in PREPROCESSING and det.method
        assert det.scores.problem() is None
        # canonical order = the board's own order for a front-facing board
        errors.append(np.linalg.norm(det.image_points - uv_true, axis=1))
    e = np.concatenate(errors)
    assert np.sqrt(np.mean(e**2)) <= BOARDS[spec][1]
    assert e.max() <= DETECT_MAX_PX


def test_undistorted_camera_and_bit_depths() -> None:
    """An ideal lens, and the same frame as 16-bit counts, float °C and 8-bit grey."""
    ideal = PinholeCamera(CAMERA.K, CAMERA.resolution_wh)
    board, [(image, uv_true)] = _views("acircles:4x11:20mm", 1, seed=4, camera=ideal)
    celsius = (image.astype(np.float32) * 0.01 - 40.0).astype(np.float32)
    lo, hi = np.percentile(image, (0.1, 99.9))
    grey = np.clip((image - lo) / (hi - lo) * 255, 0, 255).astype(np.uint8)
    for frame in (image, celsius, grey, ThermalFrame(image, None, "cam0", 3, 0.1)):
        det = detect_board(frame, board)
        e = np.linalg.norm(det.image_points - uv_true, axis=1)
        assert np.sqrt(np.mean(e**2)) <= DETECT_CIRCLES_RMS_PX


def test_polarity_restriction() -> None:
    board, [(image, _)] = _views("acircles:4x11:20mm", 1, seed=5)
    assert detect_board(image, board, polarity="auto").preprocessing.endswith("-inverted")
    with pytest.raises(PatternNotFoundError, match="no acircles:4x11:20mm pattern found"):
        detect_board(image, board, polarity="normal")


def test_frames_without_a_usable_view_are_rejected_with_a_reason() -> None:
    board = BoardSpec.parse("acircles:4x11:20mm")
    rng = np.random.default_rng(0)
    noise = (6000 + rng.normal(0, 20, (240, 320))).astype(np.uint16)
    with pytest.raises(PatternNotFoundError, match="constant frame"):
        detect_board(np.full((240, 320), 6000, np.uint16), board)
    with pytest.raises(PatternNotFoundError, match=r"cam1: NUC / shutter frame"):
        detect_board(ThermalFrame(noise, None, "cam1", 7, 1.0, nuc=True), board, source="cam1")
    with pytest.raises(PatternNotFoundError, match="no contrast above the sensor noise"):
        detect_board(noise, board)
    clutter = noise.copy()
    clutter[60:90, 100:200] += 800  # a warm object, but no board
    rejection = find_board(clutter, board, source="f.png")
    assert isinstance(rejection, Rejection) and rejection.source == "f.png"
    assert "no acircles:4x11:20mm pattern found" in rejection.reason


@pytest.mark.parametrize(
    ("spec", "wrong"),
    [("circles:5x6:40mm", "circles:5x5:40mm"), ("mask:6x4:20mm", "mask:5x4:20mm"),
     ("chess:9x6:25mm", "chess:8x6:25mm"), ("acircles:4x11:20mm", "acircles:4x9:20mm")],
)  # fmt: skip
def test_wrong_board_size_is_not_detected(spec: str, wrong: str) -> None:
    """A sub-grid of a larger board is not reported as the (smaller) board."""
    _, views = _views(spec, 2, seed=8)
    board = BoardSpec.parse(wrong)
    for image, _ in views:
        with pytest.raises(PatternNotFoundError, match=r"larger than the spec|pattern found"):
            detect_board(image, board)


def test_bad_arguments() -> None:
    board = BoardSpec.parse("acircles:4x11:20mm")
    with pytest.raises(InvalidInputError, match="board must be a BoardSpec"):
        detect_board(np.zeros((240, 320), np.uint16), "acircles:4x11:20mm")  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="image must have shape"):
        detect_board(np.zeros((240, 320, 3), np.uint8), board)
    with pytest.raises(InvalidInputError, match="uint8, uint16 or float32"):
        detect_board(np.zeros((240, 320), np.int32), board)


def test_found_true_is_never_trusted() -> None:
    """OpenCV's grid finder takes a clutter blob for a missing circle; the validation rejects it.

    OpenCV returns found=True with the wrong grid; the geometric validation rejects that grid.
    """
    board = BoardSpec.parse("circles:5x6:40mm")
    grid = np.stack(np.meshgrid(np.arange(5) * 12.0 + 50, np.arange(6) * 12.0 + 40), -1)
    pts = grid.reshape(-1, 2)
    missing = 17
    clutter = pts[missing] + [4.5, -3.0]  # 0.45 of the spacing off
    candidates = np.vstack([np.delete(pts, missing, axis=0), clutter])
    found = grid_from_candidates(candidates, board.pattern_size, cv2.CALIB_CB_SYMMETRIC_GRID)
    assert found is not None  # OpenCV: found = True
    assert np.any(np.all(np.isclose(found, clutter), axis=1))  # … with the clutter blob in it
    why = validate_detection(board, found).problem()
    assert why is not None and "local-homography" in why


def test_detect_views_batch_with_names_and_progress() -> None:
    board, views = _views("chess:9x6:25mm", 2, seed=2)
    frames = [views[0][0], np.full((240, 320), 5, np.uint16), views[1][0]]
    calls = []
    dets, rejs = detect_views(frames, board, names=["a.png", "b.png", "c.png"], workers=2,
                              progress=lambda d, t: calls.append((d, t)))  # fmt: skip
    assert [d.source for d in dets] == ["a.png", "c.png"]
    assert [r.source for r in rejs] == ["b.png"] and "constant frame" in rejs[0].reason
    assert calls[-1] == (3, 3) and len(calls) == 3
    with pytest.raises(InvalidInputError, match="2 names for 3 images"):
        detect_views(frames, board, names=["a", "b"])


def test_real_thermal_frames_without_a_board_give_no_false_positive(shared_data: Path) -> None:
    """Optris PI frames of a desk (monitor, mug, bottle): no board of any kind is found."""
    files = sorted((shared_data / "thermal_video" / "optris").glob("*.png"))[::25]
    assert files, "no optris frames"
    for spec in BOARDS:
        board = BoardSpec.parse(spec)
        for path in files:
            result = find_board(read_image(path), board, source=path.name)
            assert isinstance(result, Rejection), (spec, path.name)


# ------------------------------------------------------------------ early exits
def _grid_calls(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Record the number of candidates of every ``cv2.findCirclesGrid`` call."""
    calls: list[int] = []
    real = _detect_circles.cv2.findCirclesGrid

    def spy(points, *args, **kwargs):
        calls.append(len(points))
        return real(points, *args, **kwargs)

    monkeypatch.setattr(_detect_circles.cv2, "findCirclesGrid", spy)
    return calls


def test_crowded_candidates_match_the_brute_force_definition() -> None:
    rng = np.random.default_rng(4)
    pts = rng.uniform(0, 100, (300, 2))
    sizes = rng.uniform(1, 4, 300)
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    kth = np.sort(d, axis=1)[:, 3]
    expected = pts[kth <= 4.0 * np.maximum(sizes, 2.0)]
    np.testing.assert_array_equal(crowded_candidates(pts, sizes), expected)
    assert crowded_candidates(pts[:2], sizes[:2]).shape == (2, 2)


def test_a_clutter_crowd_is_not_searched_but_a_separate_board_is(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    board = BoardSpec.parse("circles:5x6:40mm")
    grid = np.stack(np.meshgrid(np.arange(5) * 12.0 + 40, np.arange(6) * 12.0 + 40), -1)
    rng = np.random.default_rng(6)
    clutter = rng.uniform([150, 20], [280, 200], (400, 2))  # a textured region
    pts = np.vstack([clutter, grid.reshape(-1, 2)])
    radius = np.full(len(pts), 4.0 * 3.0)  # 3-px blobs
    assert len(pts) > max_candidates(board.n_points)
    calls = _grid_calls(monkeypatch)
    found = grid_from_candidates(pts, board.pattern_size, cv2.CALIB_CB_SYMMETRIC_GRID,
                                 radius_px=radius)  # fmt: skip
    assert found is not None
    assert validate_detection(board, canonical_order(board, found)).problem() is None
    assert calls and max(calls) <= max_candidates(board.n_points)
    groups = candidate_groups(pts, radius, board.n_points)
    assert [len(g) for g in groups] == [board.n_points]  # the clutter is one crowd, too large
    calls.clear()
    assert grid_from_candidates(clutter, board.pattern_size, cv2.CALIB_CB_SYMMETRIC_GRID) is None
    assert calls == []  # too many candidates, no crowd information: not searched at all


def test_flat_textured_frame_is_rejected_without_clahe_or_large_searches(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A bare room: no CLAHE pass, no search among texture blobs; still a plain "no pattern found".

    The room's range is ≈ 25 σ of texture and noise; the search skipped is the one among its
    hundreds of texture blobs.
    """
    rng = np.random.default_rng(7)
    texture = cv2.GaussianBlur(rng.normal(0, 1, (240, 320)), (0, 0), 1.0)
    frame = 6000 + 60 * texture / texture.std() + rng.normal(0, 10, texture.shape)
    frame = frame.astype(np.uint16)
    board = BoardSpec.parse("acircles:4x11:20mm")
    names: list[str] = []
    detector, both = _detection._DETECTORS["acircles"]

    def spy(u8, image, b, name, memo):
        names.append(name)
        return detector(u8, image, b, name, memo)

    monkeypatch.setitem(_detection._DETECTORS, "acircles", (spy, both))
    calls = _grid_calls(monkeypatch)
    rejection = find_board(frame, board)
    assert isinstance(rejection, Rejection)
    assert "no acircles:4x11:20mm pattern found" in rejection.reason
    assert names == ["stretch", "stretch-inverted"]
    assert all(c <= max_candidates(board.n_points) for c in calls)


def test_a_board_next_to_a_textured_object_is_still_found() -> None:
    """More crowded blobs than one grid search may see: the board's own crowd is searched."""
    board, [(image, uv_true)] = _views("circles:5x6:40mm", 1, seed=11)
    rng = np.random.default_rng(8)
    far = np.array(
        [0 if uv_true[:, 0].mean() > 160 else 200, 0 if uv_true[:, 1].mean() > 120 else 130]
    )
    dots = np.zeros((110, 120))
    for y, x in rng.uniform([3, 3], [107, 117], (160, 2)).astype(int):
        cv2.circle(dots, (int(x), int(y)), 1, 1.0, -1)
    image = image.copy()
    image[far[1] : far[1] + 110, far[0] : far[0] + 120] += (900 * dots).astype(np.uint16)
    det = detect_board(image, board)
    e = np.linalg.norm(det.image_points - uv_true, axis=1)
    assert np.sqrt(np.mean(e**2)) <= DETECT_CIRCLES_RMS_PX


def test_mask_board_runs_mser_once_per_preprocessing_pair(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Cold holes are found on ``stretch-inverted`` with the regions of ``stretch``."""
    board, [(image, uv_true)] = _views("mask:6x4:20mm", 1, seed=11, **COLD)
    calls: list[int] = []
    real = _detection.mser_regions
    monkeypatch.setattr(_detection, "mser_regions", lambda u8: calls.append(1) or real(u8))
    det = detect_board(image, board)
    assert det.preprocessing == "stretch-inverted"
    assert len(calls) == 1
    e = np.linalg.norm(det.image_points - uv_true, axis=1)
    assert np.sqrt(np.mean(e**2)) <= DETECT_MASK_RMS_PX
