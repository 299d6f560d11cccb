"""Calibration board specifications: ``KIND:COLSxROWS:PITCH`` text ↔ geometry.

Kinds (``cols x rows`` is always OpenCV's ``patternSize`` order: points per row, then rows)
-------------------------------------------------------------------------------------------
``acircles``
    Asymmetric circle grid (``cv2.findCirclesGrid`` with ``CALIB_CB_ASYMMETRIC_GRID``).
    Point ``(i, j)`` (row ``i``, column ``j``) sits at ``((2 j + i mod 2) · pitch, i · pitch)``,
    as in OpenCV's ``calcBoardCornerPositions``: neighbouring circles in one row are
    ``2 · pitch`` apart, consecutive rows are shifted by ``pitch``. Circle diameter
    ``0.8 · pitch`` (nearest neighbours are ``√2 · pitch`` apart).
``circles``
    Symmetric circle grid (``CALIB_CB_SYMMETRIC_GRID``), point ``(i, j)`` at
    ``(j · pitch, i · pitch)``; circle (bulb) diameter ``0.5 · pitch``.
``chess``
    Checkerboard with ``cols × rows`` *inner* corners (``cv2.findChessboardCorners``),
    corner ``(i, j)`` at ``(j · pitch, i · pitch)``; ``(cols + 1) × (rows + 1)`` squares of side
    ``pitch``, the square just before corner (0, 0) (at ``[−pitch, 0]²``) is dark.
``mask``
    A board with ``cols × rows`` square holes of side ``pitch``, separated by gaps of
    ``pitch``, so that the hole corners form an evenly spaced ``2·cols × 2·rows`` grid:
    corner ``(i, j)`` at ``(j · pitch, i · pitch)`` for ``i < 2·rows``, ``j < 2·cols``, row-major.
    Hole ``(a, b)`` (column ``a``, row ``b``) spans ``[2a, 2a+1] × [2b, 2b+1]`` pitches and has
    the corners ``(2b, 2a)``, ``(2b, 2a+1)``, ``(2b+1, 2a+1)``, ``(2b+1, 2a)`` (``(i, j)``).
    OpenCV has no detector for it; :attr:`BoardSpec.pattern_size` is the corner grid.
``charuco``
    A ChArUco board (``cv2.aruco.CharucoBoard``), spec ``charuco:COLSxROWS:SQUARE:MARKER:DICT``
    (e.g. ``charuco:7x5:40mm:30mm:DICT_4X4_50``): ``cols × rows`` *squares* of side ``pitch``
    (the square), an ArUco marker of side ``marker_m`` from ``dictionary`` centred in every
    white square. The object points are the ``(cols − 1) × (rows − 1)`` inner chessboard
    corners; corner ``k`` (OpenCV's ChArUco corner id) is ``(i, j) = divmod(k, cols − 1)``,
    at ``(j · pitch, i · pitch)``. As OpenCV draws it, the square just before corner 0 (at
    ``[−pitch, 0]²``) is black, and the markers, ids 0, 1, … , fill the white squares row by
    row. OpenCV's ChArUco frame has its origin at the outer corner of that square instead:
    board points here are OpenCV's minus ``(pitch, pitch, 0)``. The markers identify every
    corner, so a partial view (some corners, with their ids) is still a view.

Board frame: x along a row (increasing ``j``), y along a column (increasing ``i``), z = 0 on
the board's front face, z pointing *into* the board (away from a camera that sees the
pattern the right way round), origin at object point 0 — OpenCV's convention.
Every physical board has a plain margin of one ``pitch`` around its pattern
(:attr:`BoardSpec.outline_m`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import cv2
import numpy as np

from thermokit._errors import InvalidInputError

KINDS = ("acircles", "circles", "chess", "mask", "charuco")
_CHARUCO_EXAMPLE = "charuco:7x5:40mm:30mm:DICT_4X4_50"
_EXAMPLES = (
    f"acircles:4x11:20mm, circles:5x6:50mm, chess:9x6:25mm, mask:6x4:10mm or {_CHARUCO_EXAMPLE}"
)
_UNITS_M = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}
_SPEC_RE = re.compile(
    r"^\s*(?P<kind>[a-z]+)\s*:\s*(?P<cols>\d+)\s*[x×]\s*(?P<rows>\d+)\s*:\s*"
    r"(?P<pitch>[0-9]*\.?[0-9]+(?:[eE][-+]?\d+)?)\s*(?P<unit>mm|cm|m)\s*$",
    re.IGNORECASE,
)
_LENGTH = r"(?P<{0}>[0-9]*\.?[0-9]+(?:[eE][-+]?\d+)?)\s*(?P<{0}_unit>mm|cm|m)"
_CHARUCO_RE = re.compile(
    r"^\s*charuco\s*:\s*(?P<cols>\d+)\s*[x×]\s*(?P<rows>\d+)\s*:\s*"
    + _LENGTH.format("square")
    + r"\s*:\s*"
    + _LENGTH.format("marker")
    + r"\s*:\s*(?P<dictionary>[A-Za-z0-9_]+)\s*$",
    re.IGNORECASE,
)
_FEATURE_FRACTION = {"acircles": 0.8, "circles": 0.5, "chess": 1.0, "mask": 1.0, "charuco": 1.0}
_MIN_COLS_ROWS = {
    "acircles": (2, 3),
    "circles": (2, 2),
    "chess": (2, 2),
    "mask": (1, 1),
    "charuco": (3, 3),
}
#: Fewest inner corners of a ChArUco board (a view needs ≥ 6 for a pose, see
#: :data:`thermokit.calib.MIN_PARTIAL_POINTS`).
CHARUCO_MIN_CORNERS = 6


def aruco_dictionaries() -> tuple[str, ...]:
    """Names of OpenCV's predefined ArUco dictionaries (``DICT_4X4_50`` …)."""
    # OpenCV has the AprilTag names twice (DICT_APRILTAG_36h11 and …_36H11): keep its docs'
    by_upper: dict[str, str] = {}
    for n in sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_")):
        if n.upper() not in by_upper or n != n.upper():
            by_upper[n.upper()] = n
    return tuple(sorted(by_upper.values()))


def aruco_dictionary(name: str) -> cv2.aruco.Dictionary:
    """The predefined ``cv2.aruco.Dictionary`` called ``name`` (e.g. ``DICT_4X4_50``).

    Raises
    ------
    InvalidInputError
        Not a predefined dictionary (the message lists a few).
    """
    names = {n.upper(): n for n in aruco_dictionaries()}
    key = names.get(str(name).upper(), "")
    if not key:
        raise InvalidInputError(
            f"unknown ArUco dictionary {name!r}: use one of OpenCV's predefined dictionaries, "
            "e.g. DICT_4X4_50, DICT_5X5_100, DICT_6X6_250, DICT_ARUCO_ORIGINAL or "
            f"DICT_APRILTAG_36h11 (as in {_CHARUCO_EXAMPLE})"
        )
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, key))


def _dictionary_name(name: str) -> str:
    """A predefined dictionary's name as OpenCV spells it (``dict_4x4_50`` → ``DICT_4X4_50``)."""
    for known in aruco_dictionaries():
        if known.upper() == str(name).upper():
            return known
    aruco_dictionary(name)  # raises
    return str(name)


@dataclass(frozen=True)
class BoardSpec:
    """A calibration board: kind, pattern size and pitch.

    Parameters
    ----------
    kind : {"acircles", "circles", "chess", "mask", "charuco"}
    cols, rows : int
        Points per row and rows in OpenCV's ``patternSize`` order (holes for ``mask``,
        squares for ``charuco``).
    pitch_m : float
        Pattern pitch in metres, > 0 (see the module docstring for each kind's meaning).
    marker_m : float or None
        ``charuco`` only: side of the ArUco markers, metres, 0 < marker < pitch.
    dictionary : str or None
        ``charuco`` only: OpenCV's predefined ArUco dictionary, e.g. ``DICT_4X4_50``; it
        must hold at least one marker per white square.
    """

    kind: str
    cols: int
    rows: int
    pitch_m: float
    marker_m: float | None = None
    dictionary: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise InvalidInputError(
                f"unknown board kind {self.kind!r}: use one of {', '.join(KINDS)} "
                f"(e.g. {_EXAMPLES})"
            )
        min_cols, min_rows = _MIN_COLS_ROWS[self.kind]
        for name, value, lowest in (("cols", self.cols, min_cols), ("rows", self.rows, min_rows)):
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise InvalidInputError(f"board {name} must be an int, got {value!r}")
            if value < lowest:
                raise InvalidInputError(
                    f"a {self.kind} board needs {name} >= {lowest}, got {value} (e.g. {_EXAMPLES})"
                )
        pitch = float(self.pitch_m)
        if not math.isfinite(pitch) or pitch <= 0:
            raise InvalidInputError(
                f"board pitch must be a finite length > 0, got {self.pitch_m!r} (e.g. {_EXAMPLES})"
            )
        object.__setattr__(self, "cols", int(self.cols))
        object.__setattr__(self, "rows", int(self.rows))
        object.__setattr__(self, "pitch_m", pitch)
        if self.kind == "charuco":
            self._check_charuco()
        elif self.marker_m is not None or self.dictionary is not None:
            raise InvalidInputError(
                f"a marker size and dictionary belong to charuco boards only, not {self.kind} "
                f"(e.g. {_CHARUCO_EXAMPLE})"
            )

    def _check_charuco(self) -> None:
        n_corners = (self.cols - 1) * (self.rows - 1)
        if n_corners < CHARUCO_MIN_CORNERS:
            raise InvalidInputError(
                f"a {self.cols}x{self.rows} charuco board has only {n_corners} inner corners, "
                f"need >= {CHARUCO_MIN_CORNERS}: use more squares (e.g. {_CHARUCO_EXAMPLE})"
            )
        if self.marker_m is None or self.dictionary is None:
            raise InvalidInputError(
                "a charuco board needs a marker size and an ArUco dictionary: write "
                f"charuco:COLSxROWS:SQUARE:MARKER:DICT, e.g. {_CHARUCO_EXAMPLE}"
            )
        marker = float(self.marker_m)
        if not math.isfinite(marker) or not 0 < marker < self.pitch_m:
            raise InvalidInputError(
                f"the charuco marker side ({self.marker_m!r} m) must be > 0 and smaller than "
                f"the square ({self.pitch_m:g} m), e.g. {_CHARUCO_EXAMPLE} (75 % of the square)"
            )
        name = _dictionary_name(self.dictionary)
        available = int(aruco_dictionary(name).bytesList.shape[0])
        needed = self.n_markers
        if needed > available:
            larger = re.sub(r"^(DICT_\dX\d)_\d+$", r"\1_1000", name)
            hint = f"a larger dictionary (e.g. {larger}) or " if larger != name else ""
            raise InvalidInputError(
                f"a {self.cols}x{self.rows} charuco board has {needed} markers, the dictionary "
                f"{name} only {available}: use {hint}fewer squares"
            )
        object.__setattr__(self, "marker_m", marker)
        object.__setattr__(self, "dictionary", name)

    # -- text ----------------------------------------------------------------------------
    @classmethod
    def parse(cls, text: str) -> BoardSpec:
        """Parse ``KIND:COLSxROWS:PITCH`` (pitch in ``mm``, ``cm`` or ``m``).

        For example ``acircles:4x11:20mm``; ChArUco boards add the marker side and the
        dictionary: ``charuco:COLSxROWS:SQUARE:MARKER:DICT``, e.g.
        ``charuco:7x5:40mm:30mm:DICT_4X4_50`` (7 × 5 squares).

        >>> BoardSpec.parse("charuco:7x5:40mm:30mm:DICT_4X4_50").pattern_size
        (6, 4)

        Raises
        ------
        InvalidInputError
            Malformed text, unknown kind, too few points or a non-positive pitch.
        """
        if not isinstance(text, str):
            raise InvalidInputError(
                f"a board spec is text like {_EXAMPLES}, got {type(text).__name__}"
            )
        if text.strip().lower().startswith("charuco"):
            c = _CHARUCO_RE.match(text)
            if c is None:
                raise InvalidInputError(
                    f"cannot read board spec {text!r}: a ChArUco board is "
                    "charuco:COLSxROWS:SQUARE:MARKER:DICT (squares per row × rows, lengths in "
                    f"mm, cm or m, an OpenCV dictionary name), e.g. {_CHARUCO_EXAMPLE}"
                )
            return cls(
                "charuco",
                int(c["cols"]),
                int(c["rows"]),
                float(c["square"]) * _UNITS_M[c["square_unit"].lower()],
                float(c["marker"]) * _UNITS_M[c["marker_unit"].lower()],
                c["dictionary"],
            )
        m = _SPEC_RE.match(text)
        if m is None:
            raise InvalidInputError(
                f"cannot read board spec {text!r}: write KIND:COLSxROWS:PITCH with the pitch in "
                f"mm, cm or m, e.g. {_EXAMPLES}"
            )
        pitch_m = float(m["pitch"]) * _UNITS_M[m["unit"].lower()]
        return cls(m["kind"].lower(), int(m["cols"]), int(m["rows"]), pitch_m)

    def __str__(self) -> str:
        """The canonical spec text (pitch in mm), which :meth:`parse` reads back."""
        text = f"{self.kind}:{self.cols}x{self.rows}:{self.pitch_m * 1e3:.12g}mm"
        if self.kind == "charuco":
            text += f":{float(self.marker_m or 0.0) * 1e3:.12g}mm:{self.dictionary}"
        return text

    # -- geometry ------------------------------------------------------------------------
    @property
    def pattern_size(self) -> tuple[int, int]:
        """``(points per row, rows)`` as OpenCV's ``patternSize`` (the corner grid for mask)."""
        if self.kind == "mask":
            return 2 * self.cols, 2 * self.rows
        if self.kind == "charuco":
            return self.cols - 1, self.rows - 1
        return self.cols, self.rows

    @property
    def allows_partial_views(self) -> bool:
        """Whether a view of some of the points (each identified) is a usable view."""
        return self.kind == "charuco"

    @property
    def n_markers(self) -> int:
        """ArUco markers on the board (``charuco``: one per white square; 0 otherwise)."""
        return (self.cols * self.rows) // 2 if self.kind == "charuco" else 0

    def marker_squares(self) -> np.ndarray:
        """``charuco``: the square of every marker, in marker-id order.

        Returns
        -------
        (M, 2) int, (square row, square column); the square ``(r, c)`` spans
        ``[(c − 1) · pitch, c · pitch] × [(r − 1) · pitch, r · pitch]`` (board frame), so
        the square before corner 0 is ``(0, 0)``. Empty for other kinds.
        """
        if self.kind != "charuco":
            return np.empty((0, 2), dtype=int)
        rr, cc = np.meshgrid(np.arange(self.rows), np.arange(self.cols), indexing="ij")
        white = (rr + cc) % 2 == 1
        return np.stack([rr[white], cc[white]], axis=1)

    def marker_corners_m(self) -> np.ndarray:
        """``charuco``: the 4 corners of every marker, board frame.

        Returns
        -------
        (M, 4, 3) float64 metres, in ArUco order (top-left, top-right, bottom-right,
        bottom-left of the printed marker), marker-id order.
        """
        sq = self.marker_squares()
        p, m = self.pitch_m, float(self.marker_m or 0.0)
        x0 = (sq[:, 1] - 1) * p + (p - m) / 2
        y0 = (sq[:, 0] - 1) * p + (p - m) / 2
        unit = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=np.float64) * m
        xy = np.stack([x0, y0], axis=1)[:, None, :] + unit[None]
        return np.concatenate([xy, np.zeros((*xy.shape[:2], 1))], axis=2)

    @property
    def n_points(self) -> int:
        """Number of object points."""
        c, r = self.pattern_size
        return c * r

    @property
    def feature_diameter_m(self) -> float:
        """Circle / bulb diameter (circle kinds) or square / hole side (chess, mask), metres."""
        return _FEATURE_FRACTION[self.kind] * self.pitch_m

    def object_points(self) -> np.ndarray:
        """The pattern's points in OpenCV's detector order.

        Returns
        -------
        (N, 3) float64, metres, board frame (z = 0), N = :attr:`n_points`, row-major
        (``j`` fastest).
        """
        c, r = self.pattern_size
        ii, jj = np.meshgrid(np.arange(r), np.arange(c), indexing="ij")
        i, j = ii.ravel().astype(np.float64), jj.ravel().astype(np.float64)
        x = (2 * j + i % 2) if self.kind == "acircles" else j
        return np.stack([x * self.pitch_m, i * self.pitch_m, np.zeros_like(x)], axis=1)

    @property
    def pattern_extent_m(self) -> tuple[float, float, float, float]:
        """``(x_min, y_min, x_max, y_max)`` of the pattern's ink, metres, board frame.

        The ink is the circles, squares or holes.
        """
        p = self.pitch_m
        pts = self.object_points()
        if self.kind in ("acircles", "circles"):
            rad = self.feature_diameter_m / 2
            lo, hi = pts[:, :2].min(0) - rad, pts[:, :2].max(0) + rad
        elif self.kind in ("chess", "charuco"):
            lo, hi = pts[:, :2].min(0) - p, pts[:, :2].max(0) + p
        else:
            lo, hi = pts[:, :2].min(0), pts[:, :2].max(0)
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    @property
    def outline_m(self) -> np.ndarray:
        """The physical board's corners (pattern extent + a margin of one pitch).

        Returns
        -------
        (4, 3) float64, metres, board frame (z = 0): (x_min, y_min), (x_max, y_min),
        (x_max, y_max), (x_min, y_max).
        """
        x0, y0, x1, y1 = self.pattern_extent_m
        p = self.pitch_m
        x0, y0, x1, y1 = x0 - p, y0 - p, x1 + p, y1 + p
        return np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])

    @property
    def size_m(self) -> tuple[float, float]:
        """Physical board (width, height) in metres."""
        o = self.outline_m
        return float(o[1, 0] - o[0, 0]), float(o[2, 1] - o[1, 1])

    @property
    def center_m(self) -> np.ndarray:
        """(3,) float64 centre of the physical board, board frame."""
        return self.outline_m.mean(axis=0)


def parse_board_spec(text: str) -> BoardSpec:
    """Same as :meth:`BoardSpec.parse`."""
    return BoardSpec.parse(text)


__all__ = [
    "CHARUCO_MIN_CORNERS",
    "KINDS",
    "BoardSpec",
    "aruco_dictionaries",
    "aruco_dictionary",
    "parse_board_spec",
]
