"""The node's rule set: zones and GPS positions → ``arrive`` / ``leave`` / ``at`` / … events.

:class:`RuleSet` wraps :class:`thermokit.rules.ZoneMonitor` (enter / leave with hysteresis,
dwell, count) for the node's tracked objects and renames its events into the node's output
vocabulary (docs/node.md):

- ``arrive`` (monitor ``enter`` on a zone): an object's footprint entered the zone, or the
  object was first seen inside it — except objects inside the zone from start-up on (first
  seen before ``startup_s`` and never outside it), which produce no arrive. The time is
  when its current run of updates inside began (its first report, for one first seen
  inside).
- ``leave`` (monitor ``leave``): the object was seen outside for ``leave_frames`` updates
  (the time: when that run outside began), or its track ended inside the zone (the
  tracker's coast time ran out; the time is when it was last seen).

Tracks younger than ``min_age_s`` are not judged (a short-lived false track makes no
events); they are judged, and dated as above, once they are old enough.
- ``at`` / ``gone`` (enter / leave on a *position*: a circle of ``radius_m`` round a WGS84
  point): an object reached / left a position.
- ``dwell``, ``count``: as the monitor defines them, when ``dwell_s`` / ``count_threshold`` are
  set.

The events stay :class:`thermokit.rules.Event` s (``kind`` the monitor's, ``rule`` the zone,
``frame`` ``"site"``); the node's vocabulary is in ``attributes``: ``type`` (one of
:data:`NODE_EVENT_TYPES`) and ``class`` (the object's class at the event); the fusion stage adds
``lat`` / ``lon`` / ``alt_m``. :func:`event_record` makes the JSON line of ``events.jsonl``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from thermokit._errors import InvalidInputError
from thermokit.fusion._geo import SiteAnchor
from thermokit.rules import Event, Zone, ZoneMonitor
from thermokit.thermal import FrameInfo
from thermokit.track import Tracks

#: Event types the node writes (``type`` in events.jsonl).
NODE_EVENT_TYPES = ("arrive", "leave", "at", "gone", "dwell", "count")
SITE_FRAME = "site"
_CIRCLE_SIDES = 32


def _number(doc: Mapping[str, Any], key: str, where: str) -> float:
    try:
        v = float(doc[key])
    except (KeyError, TypeError, ValueError) as exc:
        raise InvalidInputError(f"{where} needs a number {key!r}, got {dict(doc)!r}") from exc
    if not math.isfinite(v):
        raise InvalidInputError(f"{where}.{key} must be finite, got {v}")
    return v


def circle_polygon(centre_xy_m: Sequence[float] | np.ndarray, radius_m: float) -> np.ndarray:
    """A regular 32-gon (N, 2) of ``radius_m`` round ``centre_xy_m`` (site metres)."""
    a = np.linspace(0.0, 2 * np.pi, _CIRCLE_SIDES, endpoint=False)
    return np.stack(
        [centre_xy_m[0] + radius_m * np.cos(a), centre_xy_m[1] + radius_m * np.sin(a)], 1
    )


class RuleSet:
    """Zones and positions in site metres with their monitors (see the module docstring).

    Parameters
    ----------
    zones : sequence of Zone (frame ``"site"``)
    positions : sequence of Zone (frame ``"site"``): the circles of the GPS positions
    enter_frames, leave_frames : hysteresis of the monitor, updates
    dwell_s, count_threshold : optional dwell / count rules on the zones
    startup_s : objects first seen before ``t0 + startup_s`` (t0: the first update) are
        present at start-up: inside a zone from then on, they produce no arrive there
    frame_dt_s : the update period (kept for callers; events are dated by the runs)
    host_classes, host_gate_m : where objects can appear and vanish (a person gets out of /
        into a car): with ``host_classes`` set (the parking rule set: ``[car]``), an object
        first seen inside a zone makes an arrive only within ``host_gate_m`` of an object of
        these classes, and a track that ends makes a leave only there — elsewhere it was a
        lost track found again (default: none, every appearance counts)
    classes : the classes whose arrive / leave / at / gone / dwell events are reported
        (default person, car; ``count`` counts every class)
    appear_classes : classes that may appear inside a zone (a person getting out of a car);
        an object of another class first seen inside (a car: it was there, hidden) makes no
        arrive
    min_age_s : a track is judged once it is this old (seconds since first reported): a
        short-lived false track makes no events; its events are then dated by where its run
        inside / outside began
    """

    def __init__(
        self,
        zones: Sequence[Zone] = (),
        positions: Sequence[Zone] = (),
        *,
        enter_frames: int = 3,
        leave_frames: int = 3,
        dwell_s: float | None = None,
        count_threshold: int | None = None,
        startup_s: float = 0.5,
        frame_dt_s: float = 0.1,
        min_age_s: float = 1.0,
        appear_classes: Sequence[str] = ("person",),
        classes: Sequence[str] = ("person", "car"),
        host_classes: Sequence[str] = (),
        host_gate_m: float = 3.0,
    ) -> None:
        if not math.isfinite(startup_s) or startup_s < 0:
            raise InvalidInputError(f"rules.startup_s must be >= 0 seconds, got {startup_s!r}")
        self.zones = tuple(zones)
        self.positions = tuple(positions)
        self.zone_monitor = ZoneMonitor(
            self.zones,
            frame=SITE_FRAME,
            enter_frames=enter_frames,
            leave_frames=leave_frames,
            dwell_s=dwell_s,
            count_threshold=count_threshold,
        )
        self.position_monitor = ZoneMonitor(
            self.positions, frame=SITE_FRAME, enter_frames=enter_frames, leave_frames=leave_frames
        )
        self.startup_s = float(startup_s)
        self.appear_classes = tuple(appear_classes)
        self.host_classes = tuple(host_classes)
        self.host_gate_m = float(host_gate_m)
        self._born_at_host: dict[int, bool] = {}
        self._hosts_now = np.zeros((0, 2))
        self.classes = tuple(classes)
        #: how long a tracker takes to confirm a track (set by the fusion stage): a track's
        #: first report is this much after its first detection
        self.confirm_delay_s = 0.0
        self._silent: set[int] = set()
        if not math.isfinite(min_age_s) or min_age_s < 0:
            raise InvalidInputError(f"rules.min_age_s must be >= 0 seconds, got {min_age_s!r}")
        self.min_age_s = float(min_age_s)
        self.frame_dt_s = float(frame_dt_s)
        self._t0: float | None = None
        self._first_seen: dict[int, float] = {}
        self._last_xy: dict[int, tuple[float, float]] = {}
        self._was_outside: set[tuple[int, str]] = set()  # (id, zone) seen outside the zone
        self._state: dict[tuple[int, str], bool] = {}  # (id, zone) → inside at the last update
        self._run_start: dict[tuple[int, str], float] = {}  # … since when

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any], anchor: SiteAnchor | None) -> RuleSet:
        """From the config's ``rules`` section.

        Zones: ``[{name, polygon: [[x, y], …]}]`` in site metres. Positions:
        ``[{name, lat_deg, lon_deg, radius_m}]`` (WGS84; converted through ``anchor``) or
        ``[{name, x_m, y_m, radius_m}]``. With ``anchor`` None the GPS positions are only
        checked, not built (a config is checked before the recording's anchor is known).
        """
        zones = []
        for i, z in enumerate(doc.get("zones", []) or []):
            where = f"rules.zones[{i}]"
            if not isinstance(z, Mapping) or set(z) - {"name", "polygon"}:
                raise InvalidInputError(
                    f"{where} must be {{name, polygon: [[x, y], …]}}, got {z!r}"
                )
            try:
                zones.append(
                    Zone(str(z.get("name")), np.asarray(z.get("polygon"), float), SITE_FRAME)
                )
            except (TypeError, ValueError) as exc:
                raise InvalidInputError(f"{where}: {exc}") from exc
        positions = []
        for i, p in enumerate(doc.get("positions", []) or []):
            where = f"rules.positions[{i}]"
            allowed = {"name", "lat_deg", "lon_deg", "alt_m", "x_m", "y_m", "radius_m"}
            if not isinstance(p, Mapping) or set(p) - allowed or "name" not in p:
                raise InvalidInputError(
                    f"{where} must be {{name, lat_deg, lon_deg, radius_m}} or "
                    f"{{name, x_m, y_m, radius_m}}, got {p!r}"
                )
            radius = _number(p, "radius_m", where)
            if radius <= 0:
                raise InvalidInputError(f"{where}.radius_m must be > 0, got {radius}")
            if "lat_deg" in p:
                lat, lon = _number(p, "lat_deg", where), _number(p, "lon_deg", where)
                if anchor is None:
                    continue
                centre = anchor.from_wgs84(lat, lon, anchor.alt_m)[0, :2]
            else:
                centre = np.array([_number(p, "x_m", where), _number(p, "y_m", where)])
            positions.append(Zone(str(p["name"]), circle_polygon(centre, radius), SITE_FRAME))
        names = [z.name for z in zones] + [p.name for p in positions]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise InvalidInputError(
                f"rules: zone / position names must be unique, repeated {dupes}"
            )

        def opt_int(key: str, default: int | None) -> int | None:
            v = doc.get(key, default)
            if v is None:
                return None
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InvalidInputError(f"rules.{key} must be an int >= 1, got {v!r}")
            return v

        dwell = doc.get("dwell_s")
        try:
            startup = float(doc.get("startup_s", 0.5))
            min_age = float(doc.get("min_age_s", 1.0))
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(
                f"rules.startup_s must be a number, got {doc.get('startup_s')!r}"
            ) from exc
        return cls(
            zones,
            positions,
            enter_frames=opt_int("enter_frames", 3) or 3,
            leave_frames=opt_int("leave_frames", 3) or 3,
            dwell_s=None if dwell is None else float(dwell),
            count_threshold=opt_int("count_threshold", None),
            startup_s=startup,
            min_age_s=min_age,
            appear_classes=tuple(str(c) for c in doc.get("appear_classes", ["person"])),
            classes=tuple(str(c) for c in doc.get("classes", ["person", "car"])),
            host_classes=tuple(str(c) for c in doc.get("host_classes", [])),
            host_gate_m=float(doc.get("host_gate_m", 3.0)),
        )

    def update(
        self,
        tracks: Tracks,
        t: float,
        frame_index: int,
        classes: Mapping[int, str],
        last_seen: Mapping[int, float],
        alive: set[int],
        silent: set[int] | None = None,
    ) -> list[Event]:
        """Advance the monitors by one update.

        ``tracks``: the objects to judge (confirmed; coasting ones at their last observed
        position); ``classes``: class per id; ``last_seen``: time each id was last detected;
        ``alive``: ids the tracker still holds (a leave of an id not alive is a track that
        ended, dated when last seen); ``silent``: ended ids whose end is no leave (fragments of
        an object that is still there).
        """
        self._silent = silent or set()
        is_host = np.array([classes.get(int(i)) in self.host_classes for i in tracks.track_id],
                           bool).reshape(-1)  # fmt: skip
        hosts = tracks.position_xy_m[is_host] if len(tracks) else np.zeros((0, 2))
        self._hosts_now = hosts
        if self._t0 is None:
            self._t0 = t
        new: set[int] = set()
        for tid in tracks.track_id.tolist():
            if int(tid) not in self._first_seen:
                new.add(int(tid))
            self._first_seen.setdefault(int(tid), t)
        for tid, xy in zip(tracks.track_id.tolist(), tracks.position_xy_m, strict=True):
            if int(tid) in new:
                self._born_at_host[int(tid)] = self._near(hosts, xy, exclude_self=True)
            self._last_xy[int(tid)] = (float(xy[0]), float(xy[1]))
        if len(tracks):
            for zone in (*self.zones, *self.positions):
                inside = zone.contains(tracks.position_xy_m)
                for tid, ins in zip(tracks.track_id.tolist(), inside.tolist(), strict=True):
                    key = (int(tid), zone.name)
                    if not ins:
                        self._was_outside.add(key)
                    if self._state.get(key) is not ins:  # a new run inside / outside starts
                        self._state[key] = ins
                        # a new track was there since its first detection, before it was
                        # confirmed (confirm_delay_s)
                        self._run_start[key] = t - (self.confirm_delay_s if tid in new else 0.0)
        # young tracks are not judged yet (a short-lived false track makes no events); their
        # events, once judged, are dated by where their run inside / outside started
        age = np.array([t - self._first_seen[int(i)] for i in tracks.track_id.tolist()])
        tracks = tracks[age >= self.min_age_s - 1e-9] if len(tracks) else tracks
        frame = FrameInfo(frame_index, t)
        out: list[Event] = []
        for ev in self.zone_monitor.update(tracks, frame):
            out += self._convert(ev, ("arrive", "leave"), classes, last_seen, alive)
        if self.positions:
            for ev in self.position_monitor.update(tracks, frame):
                out += self._convert(ev, ("at", "gone"), classes, last_seen, alive)
        return out

    def _near(self, hosts: np.ndarray, xy: np.ndarray, *, exclude_self: bool) -> bool:
        if not len(hosts):
            return False
        d = np.hypot(*(hosts - np.asarray(xy)[None]).T)
        if exclude_self:
            d = d[d > 1e-9]
        return bool(np.any(d <= self.host_gate_m))

    def _convert(
        self,
        ev: Event,
        names: tuple[str, str],
        classes: Mapping[int, str],
        last_seen: Mapping[int, float],
        alive: set[int],
    ) -> list[Event]:
        tid = ev.track_id
        cls = classes.get(tid, "unknown")
        if ev.kind != "count" and cls not in self.classes:
            return []
        if ev.kind == "enter":
            startup = self._first_seen.get(tid, ev.time_s) < (self._t0 or 0.0) + self.startup_s
            appeared = (tid, ev.rule) not in self._was_outside
            if appeared and (startup or cls not in self.appear_classes):
                # inside since start-up, or a class that cannot appear out of nothing (a car
                # first seen inside a zone was there before, hidden): no arrive
                return []
            if appeared and self.host_classes and not self._born_at_host.get(tid, True):
                return []  # appeared in the open, not at a car: a lost track found again
            t = self._run_start.get((tid, ev.rule), ev.time_s)
            attrs: dict[str, object] = {"type": names[0], "class": cls}
        elif ev.kind == "leave":
            if tid not in alive and tid in self._silent:
                return []
            last = self._last_xy.get(tid)
            if (
                tid not in alive
                and self.host_classes
                and last is not None
                and not self._near(self._hosts_now, np.asarray(last), exclude_self=False)
            ):
                return []  # vanished in the open, not at a car: a lost track, not a leave
            if tid in alive:
                t = self._run_start.get((tid, ev.rule), ev.time_s)
            else:
                t = last_seen.get(tid, ev.time_s)
            attrs = {"type": names[1], "class": cls}
        elif ev.kind in ("dwell", "count"):
            t = ev.time_s
            attrs = {**dict(ev.attributes), "type": ev.kind, "class": cls}
            if "track_ids" in attrs:
                attrs["track_ids"] = [int(i) for i in attrs["track_ids"]]  # type: ignore[attr-defined]
        else:
            return []
        if ev.position_xy_m is None and ev.kind == "leave":
            pos = self._last_xy.get(tid)
        else:
            pos = ev.position_xy_m
        return [Event(ev.kind, t, tid, ev.rule, pos, SITE_FRAME, attrs)]

    def with_frame_dt(self, frame_dt_s: float) -> RuleSet:
        """The same rules back-dating with another update period."""
        out = replace_ruleset(self)
        out.frame_dt_s = float(frame_dt_s)
        return out


def replace_ruleset(rules: RuleSet) -> RuleSet:
    """A fresh copy of ``rules`` (same zones and options, no state)."""
    return RuleSet(
        rules.zones,
        rules.positions,
        enter_frames=rules.zone_monitor.enter_frames,
        leave_frames=rules.zone_monitor.leave_frames,
        dwell_s=rules.zone_monitor.dwell_s,
        count_threshold=rules.zone_monitor.count_threshold,
        startup_s=rules.startup_s,
        frame_dt_s=rules.frame_dt_s,
        min_age_s=rules.min_age_s,
        appear_classes=rules.appear_classes,
        classes=rules.classes,
        host_classes=rules.host_classes,
        host_gate_m=rules.host_gate_m,
    )


def event_record(ev: Event) -> dict[str, Any]:
    """The JSON object of one node event (a line of ``events.jsonl``, docs/node.md)."""
    a = dict(ev.attributes)
    xy = ev.position_xy_m
    rec: dict[str, Any] = {
        "t": round(float(ev.time_s), 4),
        "type": str(a.pop("type", ev.kind)),
        "class": str(a.pop("class", "unknown")),
        "zone": ev.rule,
        "id": int(ev.track_id),
        "lat": a.pop("lat", None),
        "lon": a.pop("lon", None),
        "x_m": None if xy is None else round(float(xy[0]), 3),
        "y_m": None if xy is None else round(float(xy[1]), 3),
    }
    for k, v in a.items():
        rec[k] = v
    return rec
