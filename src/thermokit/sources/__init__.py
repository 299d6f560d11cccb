"""Frame sources, replay and synchronisation: where the frames of a rig come from.

A **source** yields the :class:`~thermokit.thermal.ThermalFrame` objects of *one* camera, in
order: ``read()`` returns the next frame (blocking until it arrives) or None once the stream
has ended; a source is also an iterator of frames and a context manager (``close()``).
A **synchroniser** is one stage: it takes a ``{camera_id: source}`` dict and yields
:class:`~thermokit.thermal.FrameSet` objects (one frame or None per camera, with their skew),
reporting :class:`SyncStats`.

- Sources (:class:`FrameSource`): :class:`UvcSource` (V4L2, 16-bit Y16; the layouts OpenCV
  returns are decoded by :func:`counts_from_capture`), :class:`FlirpySource` (FLIR Lepton /
  Boson through the optional ``flirpy``), :class:`IterableSource` (any iterable of frames),
  :class:`RecordingSource` / :func:`recording_sources` (a recording folder),
  :class:`SimulatorSource` / :func:`simulator_sources` (the simulated rig, rendered live;
  :func:`simulator_scenario` builds one of :data:`SIMULATOR_SCENARIOS`). Replayed streams go
  as fast as possible or paced by a shared :class:`ReplayClock`.
- Synchronisers: :class:`LiveSynchronizer` (capture thread per camera, latest-frame slots,
  poller) and :class:`OfflineSynchronizer` (nearest-timestamp matching, window
  :data:`DEFAULT_TOLERANCE_PERIODS` grid periods by default).
"""

from thermokit.sources._replay import (
    SIMULATOR_SCENARIOS,
    IterableSource,
    RecordingSource,
    ReplayClock,
    SimulatorSource,
    recording_sources,
    simulator_scenario,
    simulator_sources,
)
from thermokit.sources._sources import FlirpySource, FrameSource, UvcSource, counts_from_capture
from thermokit.sources._sync import (
    DEFAULT_TOLERANCE_PERIODS,
    LiveSynchronizer,
    OfflineSynchronizer,
)
from thermokit.sources._sync_stats import SyncStats

__all__ = [
    "DEFAULT_TOLERANCE_PERIODS",
    "SIMULATOR_SCENARIOS",
    "FlirpySource",
    "FrameSource",
    "IterableSource",
    "LiveSynchronizer",
    "OfflineSynchronizer",
    "RecordingSource",
    "ReplayClock",
    "SimulatorSource",
    "SyncStats",
    "UvcSource",
    "counts_from_capture",
    "recording_sources",
    "simulator_scenario",
    "simulator_sources",
]
