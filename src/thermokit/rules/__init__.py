"""Rules on the ground plane: zones and lines in metres → :class:`Event` s.

- Geometry, in metres in a named frame (``"vehicle"`` by default, ``"site"``, …):
  :class:`Zone` (a named polygon), :class:`Line` (a named polyline with an in / out side),
  :func:`zones_from_polygons`.
- The :class:`Event` currency (:data:`EVENT_KINDS`, :data:`NO_TRACK`): kind, time, track id,
  rule name, position in metres, frame, attributes — never pixels.
- The :class:`ZoneMonitor` stage: ``update(tracks, frame=None) -> list[Event]`` with enter /
  leave (hysteresis), dwell, count and line-crossing rules on
  :class:`~thermokit.track.Tracks` or localised, tracked
  :class:`~thermokit.detect.Detections`.
"""

from thermokit.rules._events import EVENT_KINDS, NO_TRACK, Event, EventKind
from thermokit.rules._monitor import ZoneMonitor
from thermokit.rules._zones import Line, Zone, zones_from_polygons

__all__ = [
    "EVENT_KINDS",
    "NO_TRACK",
    "Event",
    "EventKind",
    "Line",
    "Zone",
    "ZoneMonitor",
    "zones_from_polygons",
]
