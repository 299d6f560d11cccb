"""Board detection with thermal preprocessing and geometric validation of every result.

:func:`detect_board` runs the board kind's detector on each preprocessed version of a frame
(:mod:`._preprocess`), puts the points into the canonical board order (:mod:`._orient`) and
validates them geometrically (:mod:`._validate`); the first detection that passes wins.
Circle boards are first searched on the two ``stretch`` versions by the detector's fast path
(the blob detector's blobs only, see :func:`find_circle_grid`): most frames of a board in
view end there, and the full chain runs only when it finds nothing valid. A
frame where every attempt fails or is rejected raises :class:`PatternNotFoundError` with the
most informative reason (a rejected grid says more than "nothing found").
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from thermokit._check import check_image
from thermokit._errors import InvalidInputError, PatternNotFoundError
from thermokit.boards import BoardSpec
from thermokit.calib._circle_bias import CIRCLE_KINDS
from thermokit.calib._detect_charuco import find_charuco, other_dictionaries
from thermokit.calib._detect_chess import chessboard_regions, find_chessboard
from thermokit.calib._detect_circles import (
    SPOT_RADIUS_PX,
    circle_radii_px,
    find_circle_grid,
    refine_centres,
)
from thermokit.calib._detect_mask import find_mask_corners, mser_regions
from thermokit.calib._orient import canonical_order
from thermokit.calib._preprocess import CLAHE_MIN_STEP_NOISE, check_frame, preprocessing_chain
from thermokit.calib._validate import GridRejected, ValidationScores, validate_detection
from thermokit.thermal import ThermalFrame


@dataclass(frozen=True, eq=False)
class BoardDetection:
    """One validated view of a calibration board.

    Attributes
    ----------
    board : the board seen.
    image_points : (N, 2) float64 pixels (u, v), ``image_points[k]`` is the image of
        ``object_points[k]`` (canonical board order, see :func:`canonical_order`).
    resolution_wh : (width, height) of the frame, pixels.
    preprocessing : the preprocessing that worked (see :data:`PREPROCESSING`).
    method : the detector path that found the points (e.g. ``"blobs"``, ``"sb"``, ``"mser"``).
    scores : the geometric validation scores (all passed).
    source : where the view came from (file name, ``camera/frame``), for reports.
    image : circle boards: the frame the centres were measured on (as given, counts or °C),
        so that a calibration can measure them again once the lens is known
        (:func:`~thermokit.calib._remeasure.remeasured_views`); None for other boards.
    ids : boards that identify their points (``charuco``): (N,) int, increasing, which
        object points of the board ``image_points`` are (a partial view holds some);
        None = all of them, in order.
    """

    board: BoardSpec
    image_points: np.ndarray
    resolution_wh: tuple[int, int]
    preprocessing: str
    method: str
    scores: ValidationScores
    source: str = ""
    image: np.ndarray | None = field(default=None, repr=False)
    ids: np.ndarray | None = field(default=None, repr=False)

    @property
    def object_points(self) -> np.ndarray:
        """(N, 3) float64 metres, board frame (z = 0): the points seen, as ``image_points``."""
        if self.ids is None:
            return self.board.object_points()
        return self.board.object_points()[self.ids]

    @property
    def partial(self) -> bool:
        """The view holds only some of the board's points."""
        return len(self.image_points) < self.board.n_points

    def __len__(self) -> int:
        return len(self.image_points)


@dataclass(frozen=True)
class Rejection:
    """A frame that gave no usable board view, and why (one sentence for the user)."""

    source: str
    reason: str
    scores: ValidationScores | None = None

    @property
    def message(self) -> str:
        """The reason without the source's name in front (for lists that name the source)."""
        prefix = f"{self.source}: "
        if self.source and self.reason.startswith(prefix):
            return self.reason[len(prefix) :]
        return self.reason

    @property
    def kind(self) -> str:
        """The reason without the details that differ per view, to count rejections by reason.

        E.g. ``"found but rejected: board points are only … px apart"`` for every view
        rejected for that reason, whatever its spacing.
        """
        text, rejected = self.message, " found but rejected: "
        if rejected in text:  # "<board> found but rejected: <why>"
            text = "grid found but rejected: " + text.split(rejected, 1)[1]
        elif text.startswith("outlier view: "):
            text = "outlier view"
        text = text.split(" (")[0].split(" [")[0]
        return re.sub(r"\d+\.\d+", "…", text)


#: detector(u8, frame, board, preprocessing name, memo shared by the frame's passes)
_Detector = Callable[
    [np.ndarray, np.ndarray, BoardSpec, str, dict[str, object]], tuple[np.ndarray, str] | None
]


_REFINED_SLACK = 1.25


def _circles(
    u8: np.ndarray, image: np.ndarray, board: BoardSpec, name: str, memo: dict[str, object],
    *, fast: bool = False,
) -> tuple[np.ndarray, str] | None:  # fmt: skip
    inverted = name.endswith("-inverted")
    found = find_circle_grid(u8, board, fast=fast, memo=memo, key=name)
    if found is None:
        return None
    uv, method = found
    # the same grid again (a full search after a fast one): the same centres, refined once
    key = f"circles-refined:{inverted}:{uv.tobytes().hex()}"
    if key not in memo:
        memo[key] = _refined(image, uv, board, inverted)
    refined, suffix = cast(tuple[np.ndarray, str], memo[key])
    return (refined, f"{method}{suffix}") if suffix else (uv, method)


def _refined(
    image: np.ndarray, uv: np.ndarray, board: BoardSpec, inverted: bool
) -> tuple[np.ndarray, str]:
    """The refined centres and ``"+refined"``, or the blob detector's centres and ``""``."""
    # the detector saw dark blobs in u8: bright circles in the frame iff u8 was inverted
    refined = refine_centres(image, uv, board, bright=inverted)
    # keep the refined centres unless they are clearly less consistent with the board's
    # geometry than the blob detector's (the refinement can fail on crowded, strongly
    # foreshortened grids); on a close board at the edge of the lens both sets leave about
    # the same local residual — the distortion's — and the refined ones are the better: on
    # the simulated circles:5x6:50mm recordings the blob centres of such views were 0.04–0.11
    # px off against 0.01–0.03 for the refined centroids, while leaving a local residual a
    # few thousandths of a pixel *lower*. Gaussian spot fits (the smallest circles) get no
    # slack: there the blob detector's centres are often better, and the residual tells
    refined_rms = validate_detection(board, refined).local_rms_px
    centroids = np.median(circle_radii_px(uv, board)[0]) >= SPOT_RADIUS_PX
    slack, extra = (_REFINED_SLACK, 0.02) if centroids else (1.0, 0.0)
    if refined_rms <= slack * validate_detection(board, uv).local_rms_px + extra:
        return refined, "+refined"
    return uv, ""


def _chess(
    u8: np.ndarray, image: np.ndarray, board: BoardSpec, name: str, memo: dict[str, object]
) -> tuple[np.ndarray, str] | None:
    # the search regions from the frame once; the whole-frame fallback on its first pass
    first = "chess:regions" not in memo
    if first:
        memo["chess:regions"] = chessboard_regions(image, board)
    regions = memo["chess:regions"]
    if regions is None:  # too few strong saddles for the board
        return None
    return find_chessboard(u8, board, image, whole_frame=first, regions=regions)  # type: ignore[arg-type]


def _mask(
    u8: np.ndarray, image: np.ndarray, board: BoardSpec, name: str, memo: dict[str, object]
) -> tuple[np.ndarray, str] | None:
    # a preprocessing and its inverse have the same MSER regions: detect them once
    key = f"mser:{name.removesuffix('-inverted')}"
    if key not in memo:
        memo[key] = mser_regions(u8)
    return find_mask_corners(u8, image, board, memo[key])  # type: ignore[arg-type]


def _circles_fast(
    u8: np.ndarray, image: np.ndarray, board: BoardSpec, name: str, memo: dict[str, object]
) -> tuple[np.ndarray, str] | None:
    return _circles(u8, image, board, name, memo, fast=True)


#: kind: a cheap detector tried on the ``stretch`` versions before the full chain (its
#: rejections are not reported: the full chain finds them again)
_FAST_DETECTORS: dict[str, _Detector] = {"acircles": _circles_fast, "circles": _circles_fast}
_FAST_PREPROCESSING = ("stretch", "stretch-inverted")

_DETECTORS: dict[str, tuple[_Detector, bool]] = {
    # kind: (detector, needs both polarities)
    "acircles": (_circles, True),
    "circles": (_circles, True),
    "chess": (_chess, False),
    "mask": (_mask, True),
}


def _as_image(image: object) -> tuple[np.ndarray, str | None]:
    if isinstance(image, ThermalFrame):
        problem = (
            "NUC / shutter frame (flat-field correction in progress): not a view of the scene"
            if image.nuc
            else None
        )
        return image.image, problem
    return check_image(image, "image"), None


def find_board(
    image: np.ndarray | ThermalFrame,
    board: BoardSpec,
    *,
    polarity: str = "auto",
    source: str = "",
) -> BoardDetection | Rejection:
    """Like :func:`detect_board`, but return a :class:`Rejection` instead of raising."""
    try:
        return detect_board(image, board, polarity=polarity, source=source)
    except PatternNotFoundError as exc:
        return Rejection(source, str(exc), getattr(exc, "scores", None))


def detect_board(
    image: np.ndarray | ThermalFrame,
    board: BoardSpec,
    *,
    polarity: str = "auto",
    source: str = "",
) -> BoardDetection:
    """Detect and validate one view of a calibration board.

    Parameters
    ----------
    image : (H, W) uint16 raw counts, uint8 grey levels or float32/64 °C, or a
        :class:`~thermokit.thermal.ThermalFrame` (a NUC frame is rejected).
    board : the board to look for (``BoardSpec.parse("acircles:4x11:20mm")``).
    polarity : ``"auto"`` tries the features as bright and as dark; ``"normal"`` /
        ``"inverted"`` restrict the preprocessing chain to one polarity.
    source : a label for messages and reports (file name, camera/frame).

    Returns
    -------
    BoardDetection

    Raises
    ------
    PatternNotFoundError
        No view of the board passed validation; the message says why (constant / NUC frame,
        pattern not found, or the grid that was found and why it was rejected). The
        exception's ``scores`` attribute holds the validation scores of a rejected grid.
    InvalidInputError
        ``image`` is not a single-channel image, or ``board`` is not a :class:`BoardSpec`.
    """
    if not isinstance(board, BoardSpec):
        raise InvalidInputError(
            f"board must be a BoardSpec (BoardSpec.parse('acircles:4x11:20mm')), got "
            f"{type(board).__name__}"
        )
    frame, problem = _as_image(image)
    where = f"{source}: " if source else ""
    frame_issue, step_noise = check_frame(frame)
    problem = problem or frame_issue
    if problem is not None:
        raise PatternNotFoundError(f"{where}{problem}")
    if board.kind == "charuco":  # identified corners: partial views, no reordering
        return _detect_charuco(frame, board, polarity, source, step_noise)
    detector, both = _DETECTORS[board.kind]
    chain_polarity = polarity if (both or polarity != "auto") else "normal"
    h, w = frame.shape
    rejected: tuple[str, ValidationScores] | None = None
    size_problem: str | None = None
    chain = preprocessing_chain(frame, chain_polarity, clahe=not step_noise <= CLAHE_MIN_STEP_NOISE)
    memo: dict[str, object] = {}
    made: list[tuple[str, np.ndarray]] = []  # the chain's versions computed so far

    def versions(fast: bool) -> Iterator[tuple[str, np.ndarray]]:
        yield from made
        for name, u8 in chain:  # the generator goes on where it stopped
            if fast and name not in _FAST_PREPROCESSING:
                made.append((name, u8))
                return
            made.append((name, u8))
            yield name, u8

    fast_detector = _FAST_DETECTORS.get(board.kind)
    stages = ((fast_detector, True), (detector, False)) if fast_detector else ((detector, False),)
    for run, fast in stages:
        for name, u8 in versions(fast):
            try:
                found = run(u8, frame, board, name, memo)
            except GridRejected as exc:
                if not fast:
                    size_problem = size_problem or f"{exc.reason} [{name}]"
                continue
            if found is None:
                continue
            uv, method = found
            if not np.all(np.isfinite(uv)):
                continue
            uv = canonical_order(board, uv)
            scores = validate_detection(board, uv)
            reason = scores.problem()
            if reason is None:
                keep = frame if board.kind in CIRCLE_KINDS else None
                return BoardDetection(board, uv, (w, h), name, method, scores, source, keep)
            if not fast and (rejected is None or scores.local_score < rejected[1].local_score):
                rejected = (f"{reason} [{name}, {method}]", scores)
    if size_problem is not None:
        raise PatternNotFoundError(f"{where}{board} found but rejected: {size_problem}")
    if rejected is not None:
        error = PatternNotFoundError(f"{where}{board} found but rejected: {rejected[0]}")
        error.scores = rejected[1]  # type: ignore[attr-defined]
        raise error
    raise PatternNotFoundError(
        f"{where}no {board} pattern found (check the board spec — cols×rows counts "
        f"{'inner corners' if board.kind == 'chess' else 'points'} per row × rows — the "
        "board's contrast/heating and that the whole pattern is in view)"
    )


def _detect_charuco(
    frame: np.ndarray, board: BoardSpec, polarity: str, source: str, step_noise: float
) -> BoardDetection:
    """:func:`detect_board` for ``charuco``: the corners the markers identify, with their ids."""
    where = f"{source}: " if source else ""
    h, w = frame.shape
    rejected: tuple[str, ValidationScores] | None = None
    too_few: str | None = None
    seen: list[np.ndarray] = []
    chain = preprocessing_chain(frame, polarity, clahe=not step_noise <= CLAHE_MIN_STEP_NOISE)
    for name, u8 in chain:
        seen.append(u8)
        try:
            found = find_charuco(u8, frame, board)
        except GridRejected as exc:
            too_few = too_few or f"{exc.reason} [{name}]"
            continue
        if found is None:
            continue
        uv, method, ids = found
        scores = validate_detection(board, uv, ids)
        reason = scores.problem()
        if reason is None:
            return BoardDetection(board, uv, (w, h), name, method, scores, source, None, ids)
        if rejected is None or scores.local_score < rejected[1].local_score:
            rejected = (f"{reason} [{name}, {method}]", scores)
    if rejected is not None:
        error = PatternNotFoundError(f"{where}{board} found but rejected: {rejected[0]}")
        error.scores = rejected[1]  # type: ignore[attr-defined]
        raise error
    if too_few is not None:
        raise PatternNotFoundError(f"{where}{board} found but rejected: {too_few}")
    others = other_dictionaries(seen, board)
    hint = (
        f"markers of {' and '.join(others)} are in view, not of {board.dictionary}: check the "
        "dictionary (the last part of --board)"
        if others
        else f"no {board.dictionary} marker identified: check the dictionary (the last part "
        "of --board) and the marker size"
    )
    raise PatternNotFoundError(
        f"{where}no {board} pattern found ({hint}; cols×rows counts squares per row × rows; "
        "also check the board's contrast/heating and try --polarity normal or inverted)"
    )
