"""Rule geometry on the ground plane: :class:`Zone` (a named polygon) and :class:`Line`.

Both are in metres in a *named* frame (``"vehicle"``: x forward, y left, origin at the centre
of the car's footprint, as in :mod:`thermokit.sim`; ``"site"``: a surveillance site's local
metres; any other name the caller uses consistently). The name is only a label: nothing is
transformed, but a :class:`~thermokit.rules.ZoneMonitor` refuses geometry from two frames.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from thermokit._check import check_array, check_points
from thermokit._errors import InvalidInputError

#: Polygons with an area below this (m²) are refused as degenerate (collinear / repeated points).
_MIN_AREA_M2 = 1e-6
#: Line segments shorter than this (m) are refused (repeated points).
_MIN_SEGMENT_M = 1e-6

DEFAULT_FRAME = "vehicle"


def _check_name(name: object, what: str) -> str:
    if not isinstance(name, str) or not name:
        raise InvalidInputError(f"{what} name must be a non-empty string, got {name!r}")
    return name


def _check_frame(frame: object, what: str) -> str:
    if not isinstance(frame, str) or not frame:
        raise InvalidInputError(
            f"{what} frame must be a non-empty frame name such as 'vehicle' or 'site', "
            f"got {frame!r}"
        )
    return frame


@dataclass(frozen=True, eq=False)
class Zone:
    """A named polygon on the ground plane.

    Parameters
    ----------
    name : str
        Non-empty, unique within a :class:`~thermokit.rules.ZoneMonitor`.
    polygon_xy_m : (K, 2) float64, metres, in ``frame``
        K ≥ 3 vertices in order (either orientation), not repeated at the end (a closed ring
        whose last vertex repeats the first is accepted and opened); the polygon must enclose
        an area (collinear or repeated vertices are refused). Stored as a read-only copy.
    frame : str
        Name of the frame of ``polygon_xy_m`` (default ``"vehicle"``; e.g. ``"site"``).
    """

    name: str
    polygon_xy_m: np.ndarray
    frame: str = DEFAULT_FRAME

    def __post_init__(self) -> None:
        _check_name(self.name, "Zone")
        _check_frame(self.frame, f"zone {self.name!r}")
        poly = check_points(self.polygon_xy_m, f"zone {self.name!r} polygon_xy_m", 2).copy()
        if len(poly) >= 2 and np.array_equal(poly[0], poly[-1]):
            poly = poly[:-1]  # a closed ring written with its first vertex repeated
        if len(poly) < 3:
            raise InvalidInputError(
                f"zone {self.name!r} needs at least 3 polygon vertices (x_m, y_m), got {len(poly)}"
            )
        area = abs(_signed_area(poly))
        if area < _MIN_AREA_M2:
            raise InvalidInputError(
                f"zone {self.name!r} polygon is degenerate (area {area:.2g} m²): "
                "its vertices are collinear or repeated; give at least 3 points enclosing an area"
            )
        poly.flags.writeable = False
        object.__setattr__(self, "polygon_xy_m", poly)

    @property
    def area_m2(self) -> float:
        """Enclosed area, m²."""
        return abs(_signed_area(self.polygon_xy_m))

    def contains(self, points_xy_m: object) -> np.ndarray:
        """Which ground points lie inside the polygon (even-odd rule, vectorised).

        Parameters
        ----------
        points_xy_m : (N, 2) float64, metres, in the zone's frame

        Returns
        -------
        (N,) bool
            Points exactly on an edge may fall either way.
        """
        pts = check_points(points_xy_m, "points_xy_m", 2)
        return _inside(self.polygon_xy_m, pts)

    def __repr__(self) -> str:
        return (
            f"Zone({self.name!r}, k={len(self.polygon_xy_m)}, area={self.area_m2:.2f} m², "
            f"frame={self.frame!r})"
        )


@dataclass(frozen=True, eq=False)
class Line:
    """A named polyline on the ground plane, for crossing rules.

    Direction convention: walking along the line from its first point to its last, the
    **left** side is *in* and the right side is *out*. A track moving from right to left
    crosses ``"in"``, from left to right ``"out"``. Example (vehicle frame, x forward,
    y left): a line from ``(-3, 2)`` to ``(3, 2)`` points forward, so its left side is
    ``y > 2`` (away from the car): stepping away from the car crosses it ``"in"``. Reverse the
    points to swap the sides.

    Parameters
    ----------
    name : str
        Non-empty, unique among the zones and lines of a
        :class:`~thermokit.rules.ZoneMonitor`.
    points_xy_m : (P, 2) float64, metres, in ``frame``
        P ≥ 2 points; consecutive points must differ (no zero-length segment). Stored as a
        read-only copy.
    frame : str
        Name of the frame of ``points_xy_m`` (default ``"vehicle"``; e.g. ``"site"``).
    """

    name: str
    points_xy_m: np.ndarray
    frame: str = DEFAULT_FRAME

    def __post_init__(self) -> None:
        _check_name(self.name, "Line")
        _check_frame(self.frame, f"line {self.name!r}")
        pts = check_points(self.points_xy_m, f"line {self.name!r} points_xy_m", 2).copy()
        if len(pts) < 2:
            raise InvalidInputError(
                f"line {self.name!r} needs at least 2 points (x_m, y_m), got {len(pts)}"
            )
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        short = np.flatnonzero(seg < _MIN_SEGMENT_M)
        if short.size:
            i = int(short[0])
            raise InvalidInputError(
                f"line {self.name!r} points {i} and {i + 1} coincide (segment of "
                f"{seg[i]:.2g} m): remove the repeated point"
            )
        pts.flags.writeable = False
        object.__setattr__(self, "points_xy_m", pts)

    @property
    def length_m(self) -> float:
        """Total length along the polyline, metres."""
        return float(np.linalg.norm(np.diff(self.points_xy_m, axis=0), axis=1).sum())

    def crossings(self, start_xy_m: object, end_xy_m: object) -> list[tuple[float, float, str]]:
        """Where a movement from ``start_xy_m`` to ``end_xy_m`` crosses the line.

        A point exactly on the line counts as being on its *out* (right) side: a track that
        steps onto the line from the right and back crosses nothing, one that steps onto it
        from the left and goes on to the right crosses ``"out"`` once (at the line).

        Parameters
        ----------
        start_xy_m, end_xy_m : (2,) float64, metres, in the line's frame
            Finite positions at two consecutive updates.

        Returns
        -------
        list of (x_m, y_m, direction)
            The crossing points in the order the movement meets them, with ``"in"``
            (right → left) or ``"out"`` (left → right).
        """
        p0 = check_array(start_xy_m, "start_xy_m", (2,))
        p1 = check_array(end_xy_m, "end_xy_m", (2,))
        return self._crossings(p0, p1)

    def _crossings(self, p0: np.ndarray, p1: np.ndarray) -> list[tuple[float, float, str]]:
        """:meth:`crossings` on trusted (2,) float64 finite positions."""
        found: list[tuple[float, float, float, str]] = []
        last = len(self.points_xy_m) - 2
        for i, (a, b) in enumerate(zip(self.points_xy_m[:-1], self.points_xy_m[1:], strict=True)):
            d = b - a
            s0 = d[0] * (p0[1] - a[1]) - d[1] * (p0[0] - a[0])  # > 0: left of a → b
            s1 = d[0] * (p1[1] - a[1]) - d[1] * (p1[0] - a[0])
            if (s0 > 0) == (s1 > 0):
                continue
            tau = s0 / (s0 - s1)  # sides differ, so s0 != s1
            q = p0 + tau * (p1 - p0)
            u = float(np.dot(q - a, d) / np.dot(d, d))
            # half-open [0, 1) per segment (closed on the last) so a shared vertex counts once
            if u < 0.0 or u > 1.0 or (u == 1.0 and i < last):
                continue
            found.append((float(tau), float(q[0]), float(q[1]), "in" if s1 > 0 else "out"))
        found.sort(key=lambda c: c[0])
        return [(x, y, direction) for _, x, y, direction in found]

    def __repr__(self) -> str:
        return (
            f"Line({self.name!r}, points={len(self.points_xy_m)}, length={self.length_m:.2f} m, "
            f"frame={self.frame!r})"
        )


def _signed_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _inside(poly: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Even-odd ray crossing (ray towards +x), (N, K) at once."""
    if len(pts) == 0:
        return np.zeros(0, dtype=bool)
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    px, py = pts[:, 0:1], pts[:, 1:2]
    straddles = (y0 > py) != (y1 > py)  # (N, K); excludes horizontal edges
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
    crossings = straddles & (px < x_cross)
    return (np.count_nonzero(crossings, axis=1) % 2) == 1


def zones_from_polygons(
    polygons: Iterable[tuple[str, object]], *, frame: str = DEFAULT_FRAME
) -> list[Zone]:
    """Build zones from ``(name, polygon_xy_m)`` pairs (e.g. parsed from YAML), all in ``frame``."""
    return [Zone(name, np.asarray(poly, dtype=np.float64), frame) for name, poly in polygons]
