"""The ``Event`` currency: what a rule found, in metres and seconds (never pixels)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from thermokit._errors import InvalidInputError

EventKind = Literal["enter", "leave", "dwell", "count", "cross"]

#: Every event kind, in the order a :class:`~thermokit.rules.ZoneMonitor` emits them per zone
#: (enter / leave, then dwell, then count) and then per line (cross).
EVENT_KINDS: tuple[str, ...] = ("enter", "leave", "dwell", "count", "cross")

#: ``track_id`` of an event that is about a zone, not about one track (``count``).
NO_TRACK = -1


@dataclass(frozen=True)
class Event:
    """Something a rule found at one update.

    Attributes
    ----------
    kind : {"enter", "leave", "dwell", "count", "cross"}
        See :class:`~thermokit.rules.ZoneMonitor` for when each fires.
    time_s : float
        Time of the update that produced it, seconds (the caller's clock), finite.
    track_id : int
        The track concerned; :data:`NO_TRACK` (−1) for ``count`` (the zone's occupants are
        in ``attributes["track_ids"]``).
    rule : str
        Name of the zone (enter, leave, dwell, count) or line (cross) whose rule fired.
    position_xy_m : (float, float) or None
        Metres in ``frame``: the track's last observed ground position (enter, leave,
        dwell), the crossing point (cross); None when not observed in that update (e.g. a
        lost track leaving) and for ``count``.
    frame : str
        Name of the frame of ``position_xy_m`` (the zones' frame, e.g. ``"vehicle"``).
    attributes : dict
        Kind-specific details: ``dwell_s`` (dwell); ``count``, ``previous``, ``threshold``,
        ``direction`` ("up" / "down"), ``track_ids`` (count); ``direction`` ("in" / "out")
        (cross). Empty for enter / leave. Stored as a copy.
    """

    kind: EventKind
    time_s: float
    track_id: int
    rule: str
    position_xy_m: tuple[float, float] | None = None
    frame: str = "vehicle"
    attributes: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in EVENT_KINDS:
            raise InvalidInputError(
                f"Event kind must be one of {', '.join(EVENT_KINDS)}, got {self.kind!r}"
            )
        if isinstance(self.time_s, bool) or not isinstance(self.time_s, int | float | np.number):
            raise InvalidInputError(f"Event time_s must be a number (seconds), got {self.time_s!r}")
        if not math.isfinite(float(self.time_s)):
            raise InvalidInputError(f"Event time_s must be finite, got {self.time_s!r}")
        object.__setattr__(self, "time_s", float(self.time_s))
        if isinstance(self.track_id, bool) or not isinstance(self.track_id, int | np.integer):
            raise InvalidInputError(f"Event track_id must be an int, got {self.track_id!r}")
        object.__setattr__(self, "track_id", int(self.track_id))
        if not isinstance(self.rule, str) or not self.rule:
            raise InvalidInputError(
                f"Event rule must be the non-empty name of a zone or line, got {self.rule!r}"
            )
        if self.position_xy_m is not None:
            try:
                x, y = (float(v) for v in self.position_xy_m)
            except (TypeError, ValueError) as exc:
                raise InvalidInputError(
                    f"Event position_xy_m must be (x_m, y_m) or None, got {self.position_xy_m!r}"
                ) from exc
            if not (math.isfinite(x) and math.isfinite(y)):
                raise InvalidInputError(
                    f"Event position_xy_m must be finite (or None when not observed), "
                    f"got {self.position_xy_m!r}"
                )
            object.__setattr__(self, "position_xy_m", (x, y))
        if not isinstance(self.frame, str) or not self.frame:
            raise InvalidInputError(f"Event frame must be a non-empty name, got {self.frame!r}")
        if not isinstance(self.attributes, Mapping) or not all(
            isinstance(k, str) for k in self.attributes
        ):
            raise InvalidInputError(
                f"Event attributes must be a mapping with str keys, got {self.attributes!r}"
            )
        object.__setattr__(self, "attributes", dict(self.attributes))

    # PanoTherm's former ``ZoneEvent`` called these ``zone`` and ``tracker_id``; read-only
    # aliases so callers written against it keep working.
    @property
    def zone(self) -> str:
        """Alias of :attr:`rule` (the name PanoTherm's former ``ZoneEvent`` used)."""
        return self.rule

    @property
    def tracker_id(self) -> int:
        """Alias of :attr:`track_id` (the name PanoTherm's former ``ZoneEvent`` used)."""
        return self.track_id
