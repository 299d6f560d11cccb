"""Tracking: ByteTrack on image boxes (planar or 360°), ground-plane tracking in metres, metrics.

- :class:`ByteTrack` — BYTE association + Kalman filter on boxes, ``wrap_width`` for panoramas.
- :class:`CameraMotion` — frame-to-frame camera motion (sparse flow + RANSAC) for
  ``ByteTrack.update(..., warp=...)`` on a moving camera.
- :class:`CoastingTracker` — one stage for a sensor with blind spells: a box tracker, id
  bridging (:class:`Reacquirer`) and tracks shown on their prediction while their sector is
  blind (``data["coasted"]``).
- :class:`Reacquirer` — gives a new track the id of a person the tracker just lost.
- :func:`box_iou` — pairwise IoU, cyclic across a panorama seam with ``wrap_width``.
- :func:`track_sequence` — run a box tracker over recorded frames.
- :class:`GroundTracker` — constant-velocity Kalman + gated Mahalanobis assignment in metres.
- :class:`GroundFilter` — the same filter per track for ids another tracker assigns.
- :class:`Track` / :class:`Tracks` / :class:`TrackState` — the ground-plane track currency.
- :func:`evaluate_mot` — HOTA / MOTA / IDF1 with trackeval's metric classes.
- :func:`read_ignore_regions` — DontCare boxes for ``evaluate_mot(ignore_regions=...)``.

Every stage here has one method ``update(x, frame=None)``; ``frame`` is the frame set's
:class:`thermokit.thermal.FrameInfo`, required by the stages that need it (Reacquirer,
CoastingTracker with a reacquirer, GroundTracker), ignored by ByteTrack.
"""

from thermokit.track._bytetrack import BYTETRACK_REFERENCE, ByteTrack
from thermokit.track._cmc import CameraMotion
from thermokit.track._coasting import CoastingTracker
from thermokit.track._eval import evaluate_mot, read_ignore_regions
from thermokit.track._ground import GroundFilter, GroundTracker
from thermokit.track._iou import box_iou
from thermokit.track._reacquire import Reacquirer
from thermokit.track._sequence import BoxTracker, track_sequence
from thermokit.track._tracks import Track, Tracks, TrackState

__all__ = [
    "BYTETRACK_REFERENCE",
    "BoxTracker",
    "ByteTrack",
    "CameraMotion",
    "CoastingTracker",
    "GroundFilter",
    "GroundTracker",
    "Reacquirer",
    "Track",
    "TrackState",
    "Tracks",
    "box_iou",
    "evaluate_mot",
    "read_ignore_regions",
    "track_sequence",
]
