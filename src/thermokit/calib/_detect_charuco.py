"""ChArUco boards (``charuco``): ``cv2.aruco.CharucoDetector`` and partial views.

The ArUco markers name every chessboard corner, so a view of part of the board — the
board cut by the image border, a hand in front of it — is still a view: its corners come
with their ids (:attr:`BoardDetection.ids`) and calibrate as well as a whole view.

A 320×240 thermal frame shows a marker cell 1–3 px wide. The detector therefore sees the
frame upsampled (×2 and ×3 for 320-px frames, so that the image is ≥ 640 px wide; the
thresholding windows scale with it) with a lower minimum marker perimeter (1 % of the image
instead of 3 %) and a looser polygon fit (markers bent by a wide lens); the scale that
yields more corners wins. OpenCV interpolates the corners from the markers and refines them
with ``cornerSubPix`` on the upsampled frame. (Refining them once more as saddle points of
the original frame, as for ``chess``, was tried: on the simulated PanoTherm views its window
reaches the marker borders and it moved the corners 0.02–0.1 px *away* from the truth on
most views.)

ArUco markers are black on white: a heated board (warm ink) is *inverted* in a white-hot
image. Both polarities are tried by :func:`~thermokit.calib.detect_board`.

A view needs :data:`MIN_PARTIAL_POINTS` corners that are not all on one board row or
column (a pose and a homography need a plane, not a line). When no marker of the board's
dictionary is found, :func:`other_dictionaries` looks for markers of the other predefined
dictionaries, so that the message can say that the spec names the wrong one.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

from thermokit.boards import BoardSpec, aruco_dictionary
from thermokit.calib._validate import GridRejected

#: Fewest corners of a view (a homography needs 4, a pose with distortion more), not all on
#: one board row or column.
MIN_PARTIAL_POINTS = 6
#: The detector sees the frame upsampled until it is at least this wide…
_MIN_WIDTH_PX = 640
#: …at these scales (a scale that makes it wider than this is not tried, except the first).
_MAX_WIDTH_PX = 1400
_MIN_MARKER_PERIMETER_RATE = 0.01
_POLYGON_ACCURACY_RATE = 0.05
_IGNORED_MARGIN_PER_CELL = 0.25
#: Dictionaries (the largest of each family) searched when the board's finds no marker.
_FAMILIES = (
    "DICT_4X4_1000",
    "DICT_5X5_1000",
    "DICT_6X6_1000",
    "DICT_7X7_1000",
    "DICT_ARUCO_ORIGINAL",
    "DICT_APRILTAG_36h11",
)


def _scales(width: int) -> tuple[int, ...]:
    first = max(1, int(np.ceil(_MIN_WIDTH_PX / max(width, 1))))
    return tuple(s for s in (first, first + 1) if s == first or s * width <= _MAX_WIDTH_PX)


def _parameters(scale: int) -> cv2.aruco.DetectorParameters:
    p = cv2.aruco.DetectorParameters()
    p.minMarkerPerimeterRate = _MIN_MARKER_PERIMETER_RATE
    p.adaptiveThreshWinSizeMin = 3 * scale
    p.adaptiveThreshWinSizeMax = 23 * scale
    p.adaptiveThreshWinSizeStep = 5 * scale
    p.polygonalApproxAccuracyRate = _POLYGON_ACCURACY_RATE
    p.perspectiveRemoveIgnoredMarginPerCell = _IGNORED_MARGIN_PER_CELL
    return p


@lru_cache(maxsize=16)
def _cv_board(board: BoardSpec) -> cv2.aruco.CharucoBoard:
    return cv2.aruco.CharucoBoard(
        (board.cols, board.rows),
        board.pitch_m,
        float(board.marker_m or 0.0),
        aruco_dictionary(str(board.dictionary)),
    )


def _detector(board: BoardSpec, scale: int) -> cv2.aruco.CharucoDetector:
    charuco = cv2.aruco.CharucoParameters()
    charuco.tryRefineMarkers = True  # look again for the board's missed markers
    # minMarkers stays 2 (a corner between two identified markers): with 1, corners next to
    # a single marker came 1–2 px off on the simulated edge views and passed validation
    return cv2.aruco.CharucoDetector(_cv_board(board), charuco, _parameters(scale))


def _upsampled(u8: np.ndarray, scale: int) -> np.ndarray:
    if scale == 1:
        return u8
    return cv2.resize(u8, None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC)


def spread_problem(board: BoardSpec, ids: np.ndarray) -> str | None:
    """Why these corners cannot make a view (too few, or all on one line), or None."""
    if len(ids) < MIN_PARTIAL_POINTS:
        return (
            f"fewer than {MIN_PARTIAL_POINTS} ChArUco corners identified ({len(ids)}): bring "
            "more of the board into view, or closer"
        )
    grid = board.object_points()[np.asarray(ids), :2]
    centred = grid - grid.mean(axis=0)
    if np.linalg.matrix_rank(centred, tol=1e-3 * board.pitch_m) < 2:
        return (
            f"the {len(ids)} ChArUco corners found lie on one board row or column: bring "
            "more of the board into view"
        )
    return None


def find_charuco(
    u8: np.ndarray, image: np.ndarray, board: BoardSpec
) -> tuple[np.ndarray, str, np.ndarray] | None:
    """The ChArUco corners OpenCV identifies in ``u8``, sub-pixel.

    Parameters
    ----------
    u8 : (H, W) uint8 preprocessed frame, markers dark on a light board.
    image : (H, W) the original frame (counts or °C); not used (the detectors' signature).
    board : a ``charuco`` board.

    Returns
    -------
    ``(uv, method, ids)`` — (K, 2) float64 pixels, the detector path, (K,) int corner ids
    in increasing order — or None when no corner is identified.

    Raises
    ------
    GridRejected
        Corners were identified, but too few or all on one line (:func:`spread_problem`).
    """
    best: tuple[np.ndarray, np.ndarray, int] | None = None
    for scale in _scales(u8.shape[1]):
        corners, ids, _, _ = _detector(board, scale).detectBoard(_upsampled(u8, scale))
        if ids is None or len(ids) == 0:
            continue
        if best is None or len(ids) > len(best[1]):
            uv = (corners.reshape(-1, 2).astype(np.float64) + 0.5) / scale - 0.5
            best = (uv, ids.ravel().astype(np.int64), scale)
    if best is None:
        return None
    uv, ids, scale = best
    order = np.argsort(ids)
    uv, ids = uv[order], ids[order]
    problem = spread_problem(board, ids)
    if problem is not None:
        raise GridRejected(problem)
    return uv, f"aruco-x{scale}", ids


def other_dictionaries(u8_images: list[np.ndarray], board: BoardSpec, min_markers: int = 2
                       ) -> list[str]:  # fmt: skip
    """Predefined dictionary families with markers in view when the board's shows none.

    Parameters
    ----------
    u8_images : preprocessed frames (both polarities); the first two are searched.
    board : the ``charuco`` board looked for.
    min_markers : fewest markers of a family for it to count.

    Returns
    -------
    Family names (``DICT_5X5_*``, ``DICT_APRILTAG_36h11`` …) other than the board's, most
    markers first.
    """
    own = str(board.dictionary)
    own_family = own.rsplit("_", 1)[0] if own[5:6].isdigit() else own
    found: dict[str, int] = {}
    for name in _FAMILIES:
        family = name.rsplit("_", 1)[0] if name[5:6].isdigit() else name
        if family == own_family:
            continue
        scale = _scales(u8_images[0].shape[1])[0]
        detector = cv2.aruco.ArucoDetector(aruco_dictionary(name), _parameters(scale))
        for u8 in u8_images[:2]:
            _, ids, _ = detector.detectMarkers(_upsampled(u8, scale))
            n = 0 if ids is None else len(ids)
            label = family + ("_*" if family != name else "")
            if n >= min_markers:
                found[label] = max(n, found.get(label, 0))
    return sorted(found, key=lambda f: -found[f])
