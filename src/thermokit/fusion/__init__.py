"""Fusion of the sensor node's camera chains: observations → tracked objects → rule events.

- :class:`Fusion` — one stage, ``update(t, observations) -> (oois, events)``: association of
  all cameras' observations by position (gated, σ-aware), tracking with
  :class:`thermokit.track.GroundTracker` (stable ids), attributes, class, boxes estimated
  for the cameras that missed an object, rules.
- :class:`FusionConfig` — its options (the node config's ``fusion`` section).
- :func:`classify` — the class rule (person / car / debris / unknown).
- :class:`RuleSet` — zones and GPS positions → ``arrive`` / ``leave`` / ``at`` / ``gone`` /
  ``dwell`` / ``count`` events (:data:`NODE_EVENT_TYPES`), :func:`event_record` their JSON.
- :class:`SiteAnchor` — site metres (ENU at the anchor) ↔ WGS84 (``pymap3d``).
- The currencies :class:`Observation` and :class:`Ooi` (re-exported by :mod:`thermokit.node`).
"""

from thermokit.fusion._config import FusionConfig
from thermokit.fusion._fusion import Fusion, classify
from thermokit.fusion._geo import SiteAnchor
from thermokit.fusion._rules import NODE_EVENT_TYPES, RuleSet, circle_polygon, event_record
from thermokit.fusion._types import OOI_CLASSES, Observation, Ooi

__all__ = [
    "NODE_EVENT_TYPES",
    "OOI_CLASSES",
    "Fusion",
    "FusionConfig",
    "Observation",
    "Ooi",
    "RuleSet",
    "SiteAnchor",
    "circle_polygon",
    "classify",
    "event_record",
]
