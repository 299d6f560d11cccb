"""The :class:`ZoneMonitor` stage: tracked ground positions → :class:`~thermokit.rules.Event` s.

Membership uses hysteresis: a track is *in* a zone once its ground position has been inside
for ``enter_frames`` consecutive updates and *out* again after ``leave_frames`` consecutive
updates outside (a person walking along the zone's edge does not make the alert flicker).
Dwell and count rules read this confirmed membership; line crossings read the raw positions
of consecutive updates.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from thermokit._check import check_array
from thermokit._errors import InvalidInputError
from thermokit.rules._events import NO_TRACK, Event
from thermokit.rules._zones import DEFAULT_FRAME, Line, Zone, _check_frame
from thermokit.thermal import FrameInfo
from thermokit.track import Tracks, TrackState

if TYPE_CHECKING:
    from thermokit.detect import Detections


@dataclass
class _Membership:
    inside: bool = False  # confirmed state
    run: int = 0  # consecutive updates contradicting the confirmed state
    last_xy: tuple[float, float] | None = field(default=None)
    entered_s: float = 0.0  # time of the confirmed enter (meaningful while inside)
    dwelled: bool = False  # the dwell event of this stay was emitted


def _check_count(value: object, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise InvalidInputError(f"{name} must be an int >= 1, got {value!r}")
    return int(value)


def _check_seconds(value: object, name: str) -> float:
    try:
        seconds = math.nan if isinstance(value, bool) else float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        seconds = math.nan
    if not math.isfinite(seconds) or seconds <= 0:
        raise InvalidInputError(f"{name} must be a number > 0 seconds, got {value!r}")
    return seconds


class ZoneMonitor:
    """Stage: turn tracked ground positions into :class:`~thermokit.rules.Event` s.

    Rules, per update (one ``update`` call):

    - ``enter`` / ``leave`` (every zone): a track's confirmed membership changes (after
      ``enter_frames`` / ``leave_frames`` consecutive updates, see below). ``position_xy_m``:
      its last observed position (None for a leave of a track that is no longer observed).
    - ``dwell`` (every zone, when ``dwell_s`` is set): a track has been confirmed inside for
      ``dwell_s`` seconds, i.e. ``time - time of its enter >= dwell_s``; once per stay (a new
      enter starts a new stay). ``attributes["dwell_s"]``: the time since its enter.
    - ``count`` (every zone, when ``count_threshold`` is set): the number of tracks confirmed
      inside reaches the threshold from below (``direction="up"``) or falls below it from at
      or above (``direction="down"``). ``track_id`` is −1; ``attributes``: ``count``,
      ``previous``, ``threshold``, ``direction``, ``track_ids`` (the occupants, sorted).
      ``count_threshold=1`` reports a zone becoming occupied / free.
    - ``cross`` (every line): the movement of a track between two consecutive updates in which
      it was observed crosses the line; one event per crossing point, ``position_xy_m`` = the
      crossing point, ``attributes["direction"]`` = ``"in"`` / ``"out"`` (see
      :class:`~thermokit.rules.Line`). No hysteresis: a track jittering across a line
      crosses it each time.

    A track that is not observed in an update (absent, tentative, ``tracker_id`` −1, or a
    position that is not finite) counts as outside every zone and breaks its chain of
    consecutive positions for the lines.

    Parameters
    ----------
    zones : sequence of Zone
        May be empty.
    lines : sequence of Line
        May be empty. Names must be unique among the zones and lines.
    frame : str
        Name of the frame of the tracks' positions; every zone and line must be in it (the
        ``Tracks`` / ``Detections`` currencies do not name their frame, so the caller
        promises it by building the monitor).
    enter_frames : int
        ≥ 1 consecutive updates inside before ``enter`` is emitted.
    leave_frames : int
        ≥ 1 consecutive updates outside before ``leave`` is emitted, so a track that
        disappears inside a zone leaves it after ``leave_frames`` updates.
    dwell_s : float, optional
        > 0, seconds; None (default) = no dwell events.
    count_threshold : int, optional
        ≥ 1 tracks; None (default) = no count events.
    """

    def __init__(
        self,
        zones: Sequence[Zone] = (),
        lines: Sequence[Line] = (),
        *,
        frame: str = DEFAULT_FRAME,
        enter_frames: int = 3,
        leave_frames: int = 5,
        dwell_s: float | None = None,
        count_threshold: int | None = None,
    ) -> None:
        frame = _check_frame(frame, "ZoneMonitor")
        zones, lines = list(zones), list(lines)
        for zone in zones:
            if not isinstance(zone, Zone):
                raise InvalidInputError(f"zones must be Zone objects, got {type(zone).__name__}")
        for line in lines:
            if not isinstance(line, Line):
                raise InvalidInputError(f"lines must be Line objects, got {type(line).__name__}")
        names = [z.name for z in zones] + [ln.name for ln in lines]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise InvalidInputError(f"zone and line names must be unique, repeated: {dupes}")
        geometry: list[Zone | Line] = [*zones, *lines]
        other = [g for g in geometry if g.frame != frame]
        if other:
            listed = ", ".join(f"{g.name!r} ({g.frame!r})" for g in other)
            raise InvalidInputError(
                f"the monitor works in frame {frame!r} but {listed} are in another frame: "
                "transform them first, or build one monitor per frame"
            )
        self.enter_frames = _check_count(enter_frames, "enter_frames")
        self.leave_frames = _check_count(leave_frames, "leave_frames")
        self.dwell_s: float | None = None if dwell_s is None else _check_seconds(dwell_s, "dwell_s")
        self.count_threshold: int | None = (
            None if count_threshold is None else _check_count(count_threshold, "count_threshold")
        )
        self.frame = frame
        self.zones: tuple[Zone, ...] = tuple(zones)
        self.lines: tuple[Line, ...] = tuple(lines)
        self._state: dict[tuple[int, str], _Membership] = {}
        self._previous_xy: dict[int, np.ndarray] = {}  # (2,) per track seen last update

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
        self._previous_xy.clear()

    def update(self, tracks: Tracks | Detections, frame: FrameInfo | None = None) -> list[Event]:
        """Advance by one update.

        Parameters
        ----------
        tracks : Tracks or Detections
            :class:`~thermokit.track.Tracks`: ``track_id`` and ``position_xy_m`` (tentative
            tracks are ignored). Or Detections (any object with ``tracker_id`` and ``data``):
            ``tracker_id`` (N,) int (rows with −1 are ignored) and ``data["ground_xy_m"]``
            (N, 2) float64, metres, in the monitor's frame (rows with NaN are not observed).
        frame : FrameInfo, optional
            Its ``time_s`` stamps the events. Without it, ``Tracks.timestamp_s`` is used;
            Detections carry no time, so they need ``frame``.

        Returns
        -------
        list[Event]
            Events of this update: per zone in order, enter / leave (by track id), dwell (by
            track id), count; then per line in order, crossings (by track id, then along the
            movement).

        Examples
        --------
        >>> import numpy as np
        >>> from thermokit.rules import Line, Zone, ZoneMonitor
        >>> from thermokit.thermal import FrameInfo
        >>> from thermokit.track import Tracks
        >>> square = Zone("square", np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]))
        >>> gate = Line("gate", np.array([[0.0, -1.0], [2.0, -1.0]]))  # in: y > -1
        >>> monitor = ZoneMonitor([square], [gate], enter_frames=1)
        >>> def at(k, t, x, y):  # one confirmed track, id 7, at (x, y) metres
        ...     return monitor.update(
        ...         Tracks(t, np.array([7]), np.array([1], np.int8), np.array([[x, y]]),
        ...                np.zeros((1, 2)), np.eye(4)[None], np.array([3]), np.array([0])),
        ...         FrameInfo(k, t),
        ...     )
        >>> at(0, 0.0, 1.0, -2.0)
        []
        >>> [(e.kind, e.rule, e.attributes) for e in at(1, 0.1, 1.0, 1.0)]
        [('enter', 'square', {}), ('cross', 'gate', {'direction': 'in'})]
        >>> monitor.occupied
        ('square',)
        """
        time_s = _time(tracks, frame)
        ids, xy = _ids_and_positions(tracks)
        keep = (ids >= 0) & np.all(np.isfinite(xy), axis=1)
        ids, xy = ids[keep], xy[keep]
        if len(np.unique(ids)) != len(ids):
            raise InvalidInputError(
                "tracker_id holds repeated ids: pass one row per track (e.g. the tracker output)"
            )
        events: list[Event] = []
        for zone in self.zones:
            events += self._zone_events(zone, ids, xy, time_s)
        if self.lines:
            observed = {int(t): xy[i] for i, t in enumerate(ids)}
            for line in self.lines:
                for tid in sorted(observed):
                    start = self._previous_xy.get(tid)
                    if start is None:
                        continue
                    for x, y, direction in line._crossings(start, observed[tid]):
                        attrs = {"direction": direction}
                        cross = Event("cross", time_s, tid, line.name, (x, y), self.frame, attrs)
                        events.append(cross)
            self._previous_xy = observed
        return events

    def _zone_events(
        self, zone: Zone, ids: np.ndarray, xy: np.ndarray, time_s: float
    ) -> list[Event]:
        inside = zone.contains(xy)
        seen = {int(t): (i, bool(inside[i])) for i, t in enumerate(ids)}
        known = {tid for (tid, name) in self._state if name == zone.name}
        before = self._count(zone.name) if self.count_threshold is not None else 0
        events: list[Event] = []
        dwells: list[Event] = []
        for tid in sorted(known | {t for t, (_, ins) in seen.items() if ins}):
            row = seen.get(tid)
            pos = None if row is None else (float(xy[row[0], 0]), float(xy[row[0], 1]))
            is_in = row is not None and row[1]
            key = (tid, zone.name)
            event = self._step(key, is_in, pos, time_s)
            if event is not None:
                events.append(event)
            m = self._state.get(key)
            if (
                self.dwell_s is not None
                and m is not None
                and m.inside
                and not m.dwelled
                and time_s - m.entered_s >= self.dwell_s
            ):
                m.dwelled = True
                dwelled = {"dwell_s": time_s - m.entered_s}
                dwells.append(
                    Event("dwell", time_s, tid, zone.name, m.last_xy, self.frame, dwelled)
                )
        events += dwells
        if self.count_threshold is not None:
            after = self._count(zone.name)
            k = self.count_threshold
            if (before < k) != (after < k):
                attrs: dict[str, object] = {
                    "count": after,
                    "previous": before,
                    "threshold": k,
                    "direction": "up" if after >= k else "down",
                    "track_ids": self.occupants()[zone.name],
                }
                events.append(Event("count", time_s, NO_TRACK, zone.name, None, self.frame, attrs))
        return events

    def _count(self, zone: str) -> int:
        return sum(1 for (_, name), m in self._state.items() if name == zone and m.inside)

    def _step(
        self, key: tuple[int, str], is_in: bool, pos: tuple[float, float] | None, time_s: float
    ) -> Event | None:
        m = self._state.setdefault(key, _Membership())
        if pos is not None:
            m.last_xy = pos
        if is_in == m.inside:
            m.run = 0
        else:
            m.run += 1
        event = None
        if not m.inside and m.run >= self.enter_frames:
            m.inside, m.run, m.entered_s, m.dwelled = True, 0, time_s, False
            event = Event("enter", time_s, key[0], key[1], m.last_xy, self.frame)
        elif m.inside and m.run >= self.leave_frames:
            m.inside, m.run = False, 0
            event = Event("leave", time_s, key[0], key[1], pos, self.frame)
        if not m.inside and m.run == 0:
            del self._state[key]  # nothing pending: forget (keeps the state bounded)
        return event

    def __repr__(self) -> str:
        return (
            f"ZoneMonitor({len(self.zones)} zones, {len(self.lines)} lines, frame={self.frame!r}, "
            f"enter_frames={self.enter_frames}, leave_frames={self.leave_frames}, "
            f"dwell_s={self.dwell_s}, count_threshold={self.count_threshold})"
        )


def _time(tracks: object, frame: object) -> float:
    if frame is not None:
        if not isinstance(frame, FrameInfo):
            raise InvalidInputError(
                "frame must be a thermokit.thermal.FrameInfo (e.g. FrameInfo(index, time_s)), "
                f"got {type(frame).__name__} {frame!r}"
            )
        return frame.time_s
    if isinstance(tracks, Tracks):
        time_s = float(tracks.timestamp_s)
        if not np.isfinite(time_s):
            raise InvalidInputError(
                f"Tracks.timestamp_s must be finite to stamp events, got {time_s}: "
                "pass frame=FrameInfo(index, time_s)"
            )
        return time_s
    raise InvalidInputError(
        "ZoneMonitor.update needs frame.time_s to stamp its events: pass "
        "frame=thermokit.thermal.FrameInfo(index, time_s) (Detections carry no time)"
    )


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
