"""ChArUco boards: detection of whole and partial views on the simulator's renders.

Ground truth: the board poses of :func:`thermokit.sim.calibration_scenario` (placement
``partial``: boards slid past the image border) projected through the true camera; a point
counts as visible when its projection is inside the image.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.tolerances import DETECT_CHARUCO_MAX_PX, DETECT_CHARUCO_RMS_PX
from thermokit import PatternNotFoundError
from thermokit.boards import BoardSpec
from thermokit.calib import BoardDetection, detect_board, find_board
from thermokit.calib._detect_charuco import MIN_PARTIAL_POINTS, spread_problem
from thermokit.geometry import apply_transform

#: markers of 4.5 cm: 2–4 px per marker cell on the PanoTherm 320×240 105° lens at 0.3–1 m
BOARD = BoardSpec.parse("charuco:7x5:60mm:45mm:DICT_4X4_50")
SEED = 3
CAMERA = "cam0"
CENTRE_VIEW = 4  # the views cycle over a 3 × 3 grid of cells; view 4 is the centre (whole)


_View = tuple[np.ndarray, np.ndarray, np.ndarray]


def _render(seed: int, cold: bool, views: list[int]) -> list[_View]:
    """(frame °C with 0.05 °C noise, true uv (N, 2), visible (N,)) of ``views`` of cam0."""
    from thermokit.sim import calibration_scenario, make_renderers

    scenario = calibration_scenario(
        seed, BOARD, 9, overlap_views=0, placement="partial", cold_features=cold
    )
    table = scenario.tables["board_poses"]
    renderer = make_renderers(scenario)[CAMERA]
    camera = scenario.rig[CAMERA]
    out = []
    for view in views:
        assert table["cameras"][view] == CAMERA
        pose = np.eye(4)
        for i in range(3):
            for j in range(4):
                pose[i, j] = table[f"m{i}{j}"][view]
        cam_from_board = scenario.rig.cam_from_rig(CAMERA) @ pose
        uv, ok = camera.project(apply_transform(cam_from_board, BOARD.object_points()),
                                return_valid=True)  # fmt: skip
        visible = ok & camera.in_image(np.nan_to_num(uv, nan=-1e9))
        t = float(table["time_s"][view]) + 0.1
        temp = renderer.render(scenario.scene, scenario.world_from_cam(CAMERA, t), t)
        noise = np.random.default_rng(view).normal(0, 0.05, temp.temperature_c.shape)
        out.append(((temp.temperature_c + noise).astype(np.float32), uv, visible))
    return out


@pytest.fixture(scope="module")
def hot_views() -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    return _render(SEED, False, list(range(9)))


@pytest.fixture(scope="module")
def cold_centre() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return _render(SEED, True, [CENTRE_VIEW])[0]


def _errors(det: BoardDetection, uv_true: np.ndarray) -> np.ndarray:
    assert det.ids is not None
    return np.linalg.norm(det.image_points - uv_true[det.ids], axis=1)


def test_whole_and_partial_views_are_found_with_their_ids(hot_views) -> None:
    found, partial = 0, 0
    for k, (frame, uv_true, visible) in enumerate(hot_views):
        det = find_board(frame, BOARD, source=f"view {k}")
        if not isinstance(det, BoardDetection):
            continue
        found += 1
        assert det.ids is not None and np.all(np.diff(det.ids) > 0)
        assert len(det) >= MIN_PARTIAL_POINTS
        assert visible[det.ids].all()  # only corners that are in the image
        np.testing.assert_array_equal(det.object_points, BOARD.object_points()[det.ids])
        e = _errors(det, uv_true)
        assert np.sqrt(np.mean(e**2)) <= DETECT_CHARUCO_RMS_PX, k
        assert e.max() <= DETECT_CHARUCO_MAX_PX, k
        partial += det.partial and not visible.all()
    # measured 5 of 9 (seed 3), 3 of them cut by the image border; the others show fewer
    # than 6 identified corners (marker cells of 1–2 px on the oblique edge views)
    assert found >= 4
    assert partial >= 2


def test_hot_board_is_inverted_and_a_cold_board_is_not(hot_views, cold_centre) -> None:
    """ArUco wants black ink on white: warm ink is found on the inverted frame, cool ink not."""
    hot = detect_board(hot_views[CENTRE_VIEW][0], BOARD)
    cold = detect_board(cold_centre[0], BOARD)
    assert hot.preprocessing.endswith("-inverted")
    assert not cold.preprocessing.endswith("-inverted")
    for det, (_, uv_true, visible) in ((hot, hot_views[CENTRE_VIEW]), (cold, cold_centre)):
        assert visible.all() and not det.partial  # the centre view is whole
        assert np.sqrt(np.mean(_errors(det, uv_true) ** 2)) <= DETECT_CHARUCO_RMS_PX
    with pytest.raises(PatternNotFoundError, match="--polarity normal or inverted"):
        detect_board(hot_views[CENTRE_VIEW][0], BOARD, polarity="normal")


def test_wrong_dictionary_is_named_in_the_message(hot_views) -> None:
    wrong = BoardSpec.parse("charuco:7x5:60mm:45mm:DICT_5X5_50")
    with pytest.raises(PatternNotFoundError) as info:
        detect_board(hot_views[CENTRE_VIEW][0], wrong, source="v4")
    message = str(info.value)
    assert message.startswith("v4: no charuco:7x5:60mm:45mm:DICT_5X5_50 pattern found")
    assert "markers of DICT_4X4_* are in view, not of DICT_5X5_50" in message
    assert "--board" in message


def test_a_board_without_markers_says_so() -> None:
    frame = np.random.default_rng(0).normal(25.0, 0.5, (240, 320)).astype(np.float32)
    frame[60:180, 80:240] += 8.0  # a warm panel, no markers
    with pytest.raises(PatternNotFoundError, match="no DICT_4X4_50 marker identified"):
        detect_board(frame, BOARD)


def test_spread_problem() -> None:
    assert "fewer than 6 ChArUco corners identified (5)" in str(spread_problem(BOARD, np.arange(5)))
    assert "one board row" in str(spread_problem(BOARD, np.arange(6)))  # the first row
    assert spread_problem(BOARD, np.array([0, 1, 2, 6, 7, 8])) is None


def test_sim_texture_is_opencvs_board() -> None:
    """The simulator's ChArUco ink is where OpenCV's own drawing of the board is black."""
    import cv2

    from thermokit.sim._targets import BoardTexture

    px = 40  # pixels per square
    aruco = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    board = cv2.aruco.CharucoBoard((BOARD.cols, BOARD.rows), BOARD.pitch_m, BOARD.marker_m, aruco)
    drawn = board.generateImage((BOARD.cols * px, BOARD.rows * px), marginSize=0) < 128
    vv, uu = np.mgrid[0 : BOARD.rows * px, 0 : BOARD.cols * px]
    # pixel centres in the board frame (OpenCV's origin is one square before corner 0)
    x = (uu + 0.5) / px * BOARD.pitch_m - BOARD.pitch_m
    y = (vv + 0.5) / px * BOARD.pitch_m - BOARD.pitch_m
    ink = BoardTexture(BOARD, 24.0, 34.0).feature_mask(x, y)
    assert np.mean(ink != drawn) < 0.002  # pixels on a cell edge may differ
    t, _ = BoardTexture(BOARD, 24.0, 34.0)(x, y, np.zeros_like(x))
    assert set(np.unique(t)) == {24.0, 34.0}


def test_partial_placement_cuts_the_edge_views() -> None:
    from thermokit.sim import calibration_scenario

    scenario = calibration_scenario(SEED, BOARD, 9, overlap_views=0, placement="partial",
                                    cold_features=True)  # fmt: skip
    table = scenario.tables["board_poses"]
    camera = scenario.rig[CAMERA]
    shares = []
    for view in range(9):
        pose = np.eye(4)
        for i in range(3):
            for j in range(4):
                pose[i, j] = table[f"m{i}{j}"][view]
        pts = apply_transform(scenario.rig.cam_from_rig(CAMERA) @ pose, BOARD.object_points())
        uv, ok = camera.project(pts, return_valid=True)
        shares.append(float((ok & camera.in_image(np.nan_to_num(uv, nan=-1e9))).mean()))
    assert shares[CENTRE_VIEW] == 1.0
    cut = [s for k, s in enumerate(shares) if k != CENTRE_VIEW and s < 1.0]
    assert len(cut) >= 6 and min(cut) >= 0.3 - 1e-9  # PARTIAL_MIN_INSIDE, with a 3-px margin
    meta = scenario.metadata
    assert meta["cold_features"] and meta["board_temperature_c"] > meta["feature_temperature_c"]


def test_too_few_corners_count_as_one_rejection_reason() -> None:
    from thermokit.calib import Rejection

    def rejection(n: int) -> Rejection:
        why = spread_problem(BOARD, np.arange(n))
        return Rejection(f"v{n}", f"v{n}: {BOARD} found but rejected: {why} [stretch-inverted]")

    assert (
        rejection(2).kind
        == rejection(5).kind
        == ("grid found but rejected: fewer than 6 ChArUco corners identified")
    )
