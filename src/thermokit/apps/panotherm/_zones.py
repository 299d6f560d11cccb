"""Blind-spot zones around the vehicle and the :class:`ZoneMonitor` stage (enter/leave events).

Zones are polygons on the ground plane in the **vehicle frame** (x forward, y left, metres,
origin at the centre of the car's footprint, as in :mod:`thermokit.sim`). A track is *in* a
zone once its ground position has been inside for ``enter_frames`` consecutive updates and
*out* again after ``leave_frames`` consecutive updates outside (hysteresis: a person walking
along the zone's edge does not make the alert flicker).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np

from thermokit._check import check_array, check_points, check_positive
from thermokit._errors import InvalidInputError
from thermokit.track import Tracks, TrackState

if TYPE_CHECKING:
    from thermokit.detect import Detections

#: Polygons with an area below this (m²) are refused as degenerate (collinear / repeated points).
_MIN_AREA_M2 = 1e-6


@dataclass(frozen=True, eq=False)
class Zone:
    """A named polygon on the ground plane.

    Parameters
    ----------
    name : str
        Non-empty, unique within a :class:`ZoneMonitor`.
    polygon_xy_m : (K, 2) float64, metres, vehicle frame (x forward, y left)
        K ≥ 3 vertices in order (either orientation), not repeated at the end; the polygon
        must enclose an area (collinear or repeated vertices are refused). Stored as a
        read-only copy.
    """

    name: str
    polygon_xy_m: np.ndarray

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InvalidInputError(f"Zone name must be a non-empty string, got {self.name!r}")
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
        points_xy_m : (N, 2) float64, metres, vehicle frame

        Returns
        -------
        (N,) bool
            Points exactly on an edge may fall either way.
        """
        pts = check_points(points_xy_m, "points_xy_m", 2)
        return _inside(self.polygon_xy_m, pts)

    def __repr__(self) -> str:
        return f"Zone({self.name!r}, k={len(self.polygon_xy_m)}, area={self.area_m2:.2f} m²)"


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


def default_zones(
    car_length_m: float,
    car_width_m: float,
    *,
    side_width_m: float = 3.0,
    rear_extent_m: float = 3.0,
    front_extent_m: float = 2.0,
    mirror_from_front_m: float = 1.5,
) -> list[Zone]:
    """The four alert zones of a car (vehicle frame, origin at the centre of the footprint).

    ``left_blind_spot`` / ``right_blind_spot``: beside the car from the door mirrors
    (``mirror_from_front_m`` behind the front bumper) to ``rear_extent_m`` behind the rear
    bumper, ``side_width_m`` wide (about one lane). ``front``: ``front_extent_m`` ahead of the
    bumper, the car's width plus 0.5 m each side. ``rear``: ``rear_extent_m`` behind the
    bumper, the car's width. The zones do not overlap.

    Parameters
    ----------
    car_length_m, car_width_m : float
        Footprint of the car, metres (e.g. ``thermokit.sim.CAR_LENGTH_M`` / ``CAR_WIDTH_M``).
    side_width_m, rear_extent_m, front_extent_m, mirror_from_front_m : float
        Zone sizes, metres (> 0; the mirror must lie on the car).

    Returns
    -------
    list[Zone]
        ``left_blind_spot``, ``right_blind_spot``, ``front``, ``rear``.
    """
    length = check_positive(car_length_m, "car_length_m")
    width = check_positive(car_width_m, "car_width_m")
    side = check_positive(side_width_m, "side_width_m")
    rear = check_positive(rear_extent_m, "rear_extent_m")
    front = check_positive(front_extent_m, "front_extent_m")
    mirror = check_positive(mirror_from_front_m, "mirror_from_front_m")
    if mirror >= length:
        raise InvalidInputError(
            f"mirror_from_front_m ({mirror} m) must be shorter than the car ({length} m)"
        )
    hx, hy = length / 2, width / 2
    x_mirror, x_back = hx - mirror, -hx - rear
    front_half = hy + 0.5

    def box(name: str, x_lo: float, x_hi: float, y_lo: float, y_hi: float) -> Zone:
        corners = [(x_lo, y_lo), (x_hi, y_lo), (x_hi, y_hi), (x_lo, y_hi)]
        return Zone(name, np.array(corners, dtype=np.float64))

    return [
        box("left_blind_spot", x_back, x_mirror, hy, hy + side),
        box("right_blind_spot", x_back, x_mirror, -hy - side, -hy),
        box("front", hx, hx + front, -front_half, front_half),
        box("rear", x_back, -hx, -hy, hy),
    ]


@dataclass(frozen=True)
class ZoneEvent:
    """A track entered or left a zone.

    Attributes
    ----------
    kind : {"enter", "leave"}
    zone : str
        The zone's name.
    tracker_id : int
    time_s : float
        Time of the update that confirmed the change, seconds (the caller's clock).
    position_xy_m : (float, float) or None
        Last observed ground position, metres, vehicle frame (None if the track was not
        observed in that update, e.g. it was lost).
    """

    kind: Literal["enter", "leave"]
    zone: str
    tracker_id: int
    time_s: float
    position_xy_m: tuple[float, float] | None = None


@dataclass
class _Membership:
    inside: bool = False  # confirmed state
    run: int = 0  # consecutive updates contradicting the confirmed state
    last_xy: tuple[float, float] | None = field(default=None)


class ZoneMonitor:
    """Stage: turn tracked ground positions into ``enter`` / ``leave`` events per zone.

    Parameters
    ----------
    zones : sequence of Zone
        Unique names; may be empty (no events, nothing occupied).
    enter_frames : int
        ≥ 1 consecutive updates inside before ``enter`` is emitted.
    leave_frames : int
        ≥ 1 consecutive updates outside before ``leave`` is emitted. A track missing from an
        update (lost, or its position not finite) counts as outside, so a track that
        disappears inside a zone leaves it after ``leave_frames`` updates.
    """

    def __init__(
        self, zones: Sequence[Zone], *, enter_frames: int = 3, leave_frames: int = 5
    ) -> None:
        zones = list(zones)
        for zone in zones:
            if not isinstance(zone, Zone):
                raise InvalidInputError(f"zones must be Zone objects, got {type(zone).__name__}")
        names = [z.name for z in zones]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise InvalidInputError(f"zone names must be unique, repeated: {dupes}")
        for name, value in (("enter_frames", enter_frames), ("leave_frames", leave_frames)):
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise InvalidInputError(f"{name} must be an int >= 1, got {value!r}")
        self.zones: tuple[Zone, ...] = tuple(zones)
        self.enter_frames = int(enter_frames)
        self.leave_frames = int(leave_frames)
        self._state: dict[tuple[int, str], _Membership] = {}

    @property
    def occupied(self) -> tuple[str, ...]:
        """Names of the zones holding at least one (confirmed) track, in zone order."""
        names = {zone for (_, zone), m in self._state.items() if m.inside}
        return tuple(z.name for z in self.zones if z.name in names)

    def occupants(self) -> dict[str, tuple[int, ...]]:
        """Confirmed track ids per zone name (every zone present, possibly empty), sorted."""
        out: dict[str, list[int]] = {z.name: [] for z in self.zones}
        for (tid, zone), m in self._state.items():
            if m.inside:
                out[zone].append(tid)
        return {name: tuple(sorted(ids)) for name, ids in out.items()}

    def reset(self) -> None:
        """Forget every track (no events are emitted)."""
        self._state.clear()

    def update(self, tracks: Tracks | Detections, time_s: float) -> list[ZoneEvent]:
        """Advance by one update.

        Parameters
        ----------
        tracks : Tracks or Detections
            :class:`~thermokit.track.Tracks`: ``track_id`` and ``position_xy_m`` (tentative
            tracks are ignored). Or Detections (any object with ``tracker_id`` and ``data``):
            ``tracker_id`` (N,) int (rows with −1 are ignored) and ``data["ground_xy_m"]``
            (N, 2) float64, metres, vehicle frame (rows with NaN are treated as not observed).
        time_s : float
            Time of this update, seconds (stamped on the events).

        Returns
        -------
        list[ZoneEvent]
            Events confirmed by this update, ordered by zone then track id.
        """
        ids, xy = _ids_and_positions(tracks)
        time_s = float(time_s)
        if not np.isfinite(time_s):
            raise InvalidInputError(f"time_s must be finite, got {time_s}")
        keep = (ids >= 0) & np.all(np.isfinite(xy), axis=1)
        ids, xy = ids[keep], xy[keep]
        if len(np.unique(ids)) != len(ids):
            raise InvalidInputError(
                "tracker_id holds repeated ids: pass one row per track (e.g. the tracker output)"
            )
        events: list[ZoneEvent] = []
        for zone in self.zones:
            inside = zone.contains(xy)
            seen = {int(t): (i, bool(inside[i])) for i, t in enumerate(ids)}
            known = {tid for (tid, name) in self._state if name == zone.name}
            for tid in sorted(known | {t for t, (_, ins) in seen.items() if ins}):
                row = seen.get(tid)
                pos = None if row is None else (float(xy[row[0], 0]), float(xy[row[0], 1]))
                is_in = row is not None and row[1]
                event = self._step((tid, zone.name), is_in, pos, time_s)
                if event is not None:
                    events.append(event)
        return events

    def _step(
        self, key: tuple[int, str], is_in: bool, pos: tuple[float, float] | None, time_s: float
    ) -> ZoneEvent | None:
        m = self._state.setdefault(key, _Membership())
        if pos is not None:
            m.last_xy = pos
        if is_in == m.inside:
            m.run = 0
        else:
            m.run += 1
        event = None
        if not m.inside and m.run >= self.enter_frames:
            m.inside, m.run = True, 0
            event = ZoneEvent("enter", key[1], key[0], time_s, m.last_xy)
        elif m.inside and m.run >= self.leave_frames:
            m.inside, m.run = False, 0
            event = ZoneEvent("leave", key[1], key[0], time_s, pos)
        if not m.inside and m.run == 0:
            del self._state[key]  # nothing pending: forget (keeps the state bounded)
        return event


def _ids_and_positions(tracks: object) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(tracks, Tracks):
        keep = tracks.state != int(TrackState.TENTATIVE)
        return tracks.track_id[keep], tracks.position_xy_m[keep]
    tracker_id = getattr(tracks, "tracker_id", None)
    data = getattr(tracks, "data", None)
    if tracker_id is None or not isinstance(data, dict) or "ground_xy_m" not in data:
        have = sorted(data) if isinstance(data, dict) else None
        raise InvalidInputError(
            "ZoneMonitor.update needs Tracks, or Detections with tracker_id and "
            f"data['ground_xy_m'] (N, 2) metres; got {type(tracks).__name__} with data keys "
            f"{have}: run the tracker and the Localizer first"
        )
    ids = np.asarray(tracker_id)
    if ids.ndim != 1 or (ids.size and ids.dtype.kind not in "iu"):
        raise InvalidInputError(f"tracker_id must be (N,) int, got {ids.shape} {ids.dtype}")
    xy = check_array(data["ground_xy_m"], "data['ground_xy_m']", (len(ids), 2), finite=False)
    return ids.astype(np.int64), xy


def zones_from_polygons(polygons: Iterable[tuple[str, object]]) -> list[Zone]:
    """Build zones from ``(name, polygon_xy_m)`` pairs (e.g. parsed from YAML)."""
    return [Zone(name, np.asarray(poly, dtype=np.float64)) for name, poly in polygons]
