"""thermokit.boards: spec parsing and object points in OpenCV's detector order."""

from __future__ import annotations

import re

import cv2
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from thermokit import InvalidInputError
from thermokit.boards import KINDS, BoardSpec, aruco_dictionaries, parse_board_spec


@pytest.mark.parametrize(
    ("text", "kind", "cols", "rows", "pitch_m"),
    [
        ("acircles:4x11:20mm", "acircles", 4, 11, 0.020),
        ("mask:6x4:10mm", "mask", 6, 4, 0.010),
        ("circles:5x6:50mm", "circles", 5, 6, 0.050),
        ("chess:9x6:25mm", "chess", 9, 6, 0.025),
        ("chess:9x6:2.5cm", "chess", 9, 6, 0.025),
        ("CHESS:9X6:0.025m", "chess", 9, 6, 0.025),
        (" circles : 5 x 6 : 50 mm ", "circles", 5, 6, 0.050),
    ],
)
def test_parse_known(text: str, kind: str, cols: int, rows: int, pitch_m: float) -> None:
    spec = BoardSpec.parse(text)
    assert (spec.kind, spec.cols, spec.rows) == (kind, cols, rows)
    assert spec.pitch_m == pytest.approx(pitch_m, rel=1e-12)
    assert parse_board_spec(text) == spec


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("acircles:4x11", "KIND:COLSxROWS:PITCH"),
        ("acircles:4x11:20", "KIND:COLSxROWS:PITCH"),
        ("acircles:4x11:20in", "KIND:COLSxROWS:PITCH"),
        ("acircles-4x11-20mm", "KIND:COLSxROWS:PITCH"),
        ("", "KIND:COLSxROWS:PITCH"),
        ("checker:9x6:25mm", "unknown board kind 'checker'"),
        ("chess:1x6:25mm", "cols >= 2"),
        ("chess:9x0:25mm", "rows >= 2"),
        ("mask:0x4:10mm", "cols >= 1"),
        ("chess:9x6:0mm", "pitch must be a finite length > 0"),
        ("chess:9x6:-3mm", "KIND:COLSxROWS:PITCH"),
    ],
)
def test_parse_errors(text: str, match: str) -> None:
    with pytest.raises(InvalidInputError, match=match) as info:
        BoardSpec.parse(text)
    assert "e.g." in str(info.value)  # every message shows an example


def test_constructor_errors() -> None:
    with pytest.raises(InvalidInputError, match="must be an int"):
        BoardSpec("chess", 9.0, 6, 0.02)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="finite length"):
        BoardSpec("chess", 9, 6, float("nan"))
    with pytest.raises(InvalidInputError, match="board spec is text"):
        BoardSpec.parse(42)  # type: ignore[arg-type]


def test_object_points_known_values() -> None:
    # OpenCV calcBoardCornerPositions, written out by hand for tiny boards (pitch 1 m).
    acircles = BoardSpec("acircles", 2, 3, 1.0).object_points()
    np.testing.assert_array_equal(
        acircles, [[0, 0, 0], [2, 0, 0], [1, 1, 0], [3, 1, 0], [0, 2, 0], [2, 2, 0]]
    )
    circles = BoardSpec("circles", 3, 2, 0.5).object_points()
    np.testing.assert_array_equal(
        circles, [[0, 0, 0], [0.5, 0, 0], [1, 0, 0], [0, 0.5, 0], [0.5, 0.5, 0], [1, 0.5, 0]]
    )
    mask = BoardSpec("mask", 1, 1, 2.0)
    assert mask.pattern_size == (2, 2)
    np.testing.assert_array_equal(
        mask.object_points(), [[0, 0, 0], [2, 0, 0], [0, 2, 0], [2, 2, 0]]
    )


@pytest.mark.parametrize("text", ["acircles:4x11:20mm", "circles:5x6:50mm", "chess:9x6:25mm"])
def test_object_points_shape_dtype(text: str) -> None:
    spec = BoardSpec.parse(text)
    pts = spec.object_points()
    assert pts.dtype == np.float64
    assert pts.shape == (spec.cols * spec.rows, 3) == (spec.n_points, 3)
    assert spec.pattern_size == (spec.cols, spec.rows)
    assert np.all(pts[:, 2] == 0)


def test_mask_corner_grid_is_evenly_spaced() -> None:
    spec = BoardSpec.parse("mask:6x4:10mm")
    pts = spec.object_points()
    assert spec.pattern_size == (12, 8)
    grid = pts[:, :2].reshape(8, 12, 2)
    np.testing.assert_allclose(np.diff(grid[..., 0], axis=1), 0.010, atol=1e-15)
    np.testing.assert_allclose(np.diff(grid[..., 1], axis=0), 0.010, atol=1e-15)


def test_outline_contains_pattern_with_margin() -> None:
    for text in ("acircles:4x11:20mm", "circles:5x6:50mm", "chess:9x6:25mm", "mask:6x4:10mm"):
        spec = BoardSpec.parse(text)
        outline = spec.outline_m
        assert outline.shape == (4, 3)
        x0, y0, x1, y1 = spec.pattern_extent_m
        assert outline[0, 0] == pytest.approx(x0 - spec.pitch_m)
        assert outline[2, 1] == pytest.approx(y1 + spec.pitch_m)
        w, h = spec.size_m
        assert w == pytest.approx(x1 - x0 + 2 * spec.pitch_m)
        assert h == pytest.approx(y1 - y0 + 2 * spec.pitch_m)
    # chess 9x6 at 25 mm: 10 x 7 squares + 25 mm margin each side
    assert BoardSpec.parse("chess:9x6:25mm").size_m == pytest.approx((0.30, 0.225))


@given(
    kind=st.sampled_from(KINDS),
    cols=st.integers(3, 40),
    rows=st.integers(3, 40),
    pitch_mm=st.floats(0.1, 5000.0, allow_nan=False),
)
def test_str_parse_round_trip(kind: str, cols: int, rows: int, pitch_mm: float) -> None:
    extra = (0.7 * pitch_mm * 1e-3, "DICT_6X6_1000") if kind == "charuco" else ()
    rows += kind == "charuco"  # >= 6 inner corners
    spec = BoardSpec(kind, cols, rows, pitch_mm * 1e-3, *extra)
    back = BoardSpec.parse(str(spec))
    assert (back.kind, back.cols, back.rows) == (kind, cols, rows)
    assert back.pitch_m == pytest.approx(spec.pitch_m, rel=1e-11)
    if kind == "charuco":
        assert back.marker_m == pytest.approx(spec.marker_m, rel=1e-11)
        assert back.dictionary == spec.dictionary


# ----------------------------------------------------------------------------- ChArUco
CHARUCO = "charuco:7x5:40mm:30mm:DICT_4X4_50"


@pytest.mark.parametrize(
    ("text", "cols", "rows", "square_m", "marker_m", "dictionary"),
    [
        (CHARUCO, 7, 5, 0.040, 0.030, "DICT_4X4_50"),
        ("CHARUCO:5X7:4cm:2.5cm:dict_5x5_100", 5, 7, 0.040, 0.025, "DICT_5X5_100"),
        (" charuco : 9 x 6 : 0.05 m : 36 mm : DICT_APRILTAG_36h11 ", 9, 6, 0.05, 0.036,
         "DICT_APRILTAG_36h11"),
    ],
)  # fmt: skip
def test_charuco_parse_known(
    text: str, cols: int, rows: int, square_m: float, marker_m: float, dictionary: str
) -> None:
    spec = BoardSpec.parse(text)
    assert (spec.kind, spec.cols, spec.rows, spec.dictionary) == (
        "charuco", cols, rows, dictionary)  # fmt: skip
    assert spec.pitch_m == pytest.approx(square_m, rel=1e-12)
    assert spec.marker_m == pytest.approx(marker_m, rel=1e-12)
    assert spec.pattern_size == (cols - 1, rows - 1)
    assert spec.n_points == (cols - 1) * (rows - 1)
    assert spec.allows_partial_views
    assert BoardSpec.parse(str(spec)) == spec


@pytest.mark.parametrize("text", [CHARUCO, "charuco:5x7:40mm:25mm:DICT_5X5_100"])
def test_charuco_geometry_matches_opencv_board(text: str) -> None:
    """Corners (by id) and marker corners (by id) are OpenCV's, shifted by one square."""
    spec = BoardSpec.parse(text)
    board = cv2.aruco.CharucoBoard(
        (spec.cols, spec.rows), spec.pitch_m, spec.marker_m,
        cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, spec.dictionary)),
    )  # fmt: skip
    shift = np.array([spec.pitch_m, spec.pitch_m, 0.0])
    np.testing.assert_allclose(spec.object_points(), board.getChessboardCorners() - shift,
                               atol=1e-7)  # fmt: skip
    np.testing.assert_array_equal(board.getIds().ravel(), np.arange(spec.n_markers))
    np.testing.assert_allclose(spec.marker_corners_m(), np.array(board.getObjPoints()) - shift,
                               atol=1e-7)  # fmt: skip


def test_charuco_outline_covers_the_squares() -> None:
    spec = BoardSpec.parse(CHARUCO)
    assert spec.pattern_extent_m == pytest.approx((-0.04, -0.04, 0.24, 0.16))
    assert spec.size_m == pytest.approx((7 * 0.04 + 0.08, 5 * 0.04 + 0.08))


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("charuco:7x5:40mm:30mm:DICT_4X4_5", "unknown ArUco dictionary 'DICT_4X4_5'"),
        ("charuco:7x5:40mm:30mm:APRIL", "unknown ArUco dictionary"),
        ("charuco:7x5:40mm:40mm:DICT_4X4_50", "smaller than the square"),
        ("charuco:7x5:40mm:45mm:DICT_4X4_50", "smaller than the square"),
        ("charuco:3x3:40mm:30mm:DICT_4X4_50", "only 4 inner corners"),
        ("charuco:2x9:40mm:30mm:DICT_4X4_50", "cols >= 3"),
        ("charuco:15x15:40mm:30mm:DICT_4X4_50", r"112 markers.*DICT_4X4_1000"),
        ("charuco:7x5:40mm:30mm", "charuco:COLSxROWS:SQUARE:MARKER:DICT"),
        ("charuco:7x5:40mm:30:DICT_4X4_50", "charuco:COLSxROWS:SQUARE:MARKER:DICT"),
        ("chess:7x5:40mm:30mm:DICT_4X4_50", "KIND:COLSxROWS:PITCH"),
    ],
)
def test_charuco_parse_errors(text: str, match: str) -> None:
    with pytest.raises(InvalidInputError, match=match) as info:
        BoardSpec.parse(text)
    message = str(info.value)
    assert "e.g." in message or "DICT_4X4_1000" in message
    # the example a message gives is a valid spec
    examples = re.findall(r"e\.g\. (charuco:\d+x\d+:\w+:\w+:DICT_\w+)", message)
    for example in examples:
        assert BoardSpec.parse(example).kind == "charuco"


def test_charuco_constructor_errors() -> None:
    with pytest.raises(InvalidInputError, match="marker size and an ArUco dictionary"):
        BoardSpec("charuco", 7, 5, 0.04)
    with pytest.raises(InvalidInputError, match="charuco boards only"):
        BoardSpec("chess", 7, 5, 0.04, 0.03, "DICT_4X4_50")
    # the dictionary is checked against OpenCV, the marker count against its size
    assert "DICT_4X4_50" in aruco_dictionaries()
    assert BoardSpec("charuco", 11, 9, 0.04, 0.03, "DICT_4X4_50").n_markers == 49
    with pytest.raises(InvalidInputError, match="51 markers"):
        BoardSpec("charuco", 17, 6, 0.04, 0.03, "DICT_4X4_50")


def _draw_board(spec: BoardSpec, px_per_pitch: int = 20, margin_px: int = 60):
    """A fronto-parallel anti-aliased drawing of ``spec`` and its object points' pixel positions.

    Black ink on white, drawn independently of the detectors.
    """
    shift = 16
    pts = spec.object_points()[:, :2] / spec.pitch_m
    ext = spec.outline_m[:, :2] / spec.pitch_m
    w = int(np.ptp(ext[:, 0]) * px_per_pitch + 2 * margin_px)
    h = int(np.ptp(ext[:, 1]) * px_per_pitch + 2 * margin_px)
    img = np.full((h, w), 255, np.uint8)
    origin = -ext.min(0) * px_per_pitch + margin_px
    uv = pts * px_per_pitch + origin
    if spec.kind in ("acircles", "circles"):
        radius = int(spec.feature_diameter_m / spec.pitch_m * px_per_pitch / 2 * shift)
        for p in uv:
            centre = (round(float(p[0]) * shift), round(float(p[1]) * shift))
            cv2.circle(img, centre, radius, 0, -1, cv2.LINE_AA, 4)
    else:
        for i in range(-1, spec.rows):
            for j in range(-1, spec.cols):
                if (i + j) % 2 == 0:
                    a = np.array([j, i]) * px_per_pitch + origin
                    b = a + px_per_pitch
                    cv2.rectangle(
                        img, tuple(np.int32(a * shift)), tuple(np.int32(b * shift)), 0, -1,
                        cv2.LINE_AA, 4,
                    )  # fmt: skip
    return img, uv


@pytest.mark.parametrize(
    "text", ["acircles:4x11:20mm", "acircles:4x5:20mm", "circles:5x6:50mm", "chess:9x6:25mm"]
)
def test_object_points_match_opencv_detector_order(text: str) -> None:
    spec = BoardSpec.parse(text)
    img, uv_true = _draw_board(spec)
    if spec.kind == "chess":
        found, uv = cv2.findChessboardCorners(img, spec.pattern_size)
        assert found
        uv = cv2.cornerSubPix(
            img, uv.reshape(-1, 1, 2).astype(np.float32), (5, 5), (-1, -1),
            (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 1e-3),
        )  # fmt: skip
    else:
        grid = (
            cv2.CALIB_CB_ASYMMETRIC_GRID if spec.kind == "acircles" else cv2.CALIB_CB_SYMMETRIC_GRID
        )
        found, uv = cv2.findCirclesGrid(img, spec.pattern_size, flags=grid)
        assert found
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    assert uv.shape == (spec.n_points, 2)
    # same order: point k of the detector is object point k (an affine drawing keeps the order)
    np.testing.assert_allclose(uv, uv_true, atol=0.05)
