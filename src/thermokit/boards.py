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

import numpy as np

from thermokit._errors import InvalidInputError

KINDS = ("acircles", "circles", "chess", "mask")
_EXAMPLES = "acircles:4x11:20mm, circles:5x6:50mm, chess:9x6:25mm or mask:6x4:10mm"
_UNITS_M = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}
_SPEC_RE = re.compile(
    r"^\s*(?P<kind>[a-z]+)\s*:\s*(?P<cols>\d+)\s*[x×]\s*(?P<rows>\d+)\s*:\s*"
    r"(?P<pitch>[0-9]*\.?[0-9]+(?:[eE][-+]?\d+)?)\s*(?P<unit>mm|cm|m)\s*$",
    re.IGNORECASE,
)
_FEATURE_FRACTION = {"acircles": 0.8, "circles": 0.5, "chess": 1.0, "mask": 1.0}
_MIN_COLS_ROWS = {"acircles": (2, 3), "circles": (2, 2), "chess": (2, 2), "mask": (1, 1)}


@dataclass(frozen=True)
class BoardSpec:
    """A calibration board: kind, pattern size and pitch.

    Parameters
    ----------
    kind : {"acircles", "circles", "chess", "mask"}
    cols, rows : int
        Points per row and rows in OpenCV's ``patternSize`` order (holes for ``mask``).
    pitch_m : float
        Pattern pitch in metres, > 0 (see the module docstring for each kind's meaning).
    """

    kind: str
    cols: int
    rows: int
    pitch_m: float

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

    # -- text ----------------------------------------------------------------------------
    @classmethod
    def parse(cls, text: str) -> BoardSpec:
        """Parse ``KIND:COLSxROWS:PITCH`` (pitch in ``mm``, ``cm`` or ``m``).

        For example ``acircles:4x11:20mm``.

        Raises
        ------
        InvalidInputError
            Malformed text, unknown kind, too few points or a non-positive pitch.
        """
        if not isinstance(text, str):
            raise InvalidInputError(
                f"a board spec is text like {_EXAMPLES}, got {type(text).__name__}"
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
        return f"{self.kind}:{self.cols}x{self.rows}:{self.pitch_m * 1e3:.12g}mm"

    # -- geometry ------------------------------------------------------------------------
    @property
    def pattern_size(self) -> tuple[int, int]:
        """``(points per row, rows)`` as OpenCV's ``patternSize`` (the corner grid for mask)."""
        if self.kind == "mask":
            return 2 * self.cols, 2 * self.rows
        return self.cols, self.rows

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
        elif self.kind == "chess":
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


__all__ = ["KINDS", "BoardSpec", "parse_board_spec"]
