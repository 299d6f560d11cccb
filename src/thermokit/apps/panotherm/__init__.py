"""PanoTherm: four roof cameras → 360° panorama → tracked people → radar and blind-spot alerts.

- Frame sources (:class:`FrameSource`, one camera each): :class:`RecordingSource` /
  :func:`recording_sources` (a recording folder), :class:`SimulatorSource` /
  :func:`simulator_sources` (the simulated rig, rendered live), :class:`IterableSource` (any
  iterable of frames) — as fast as possible or paced by a shared :class:`ReplayClock` —;
  :class:`UvcSource` (V4L2, 16-bit Y16) and :class:`FlirpySource` (FLIR Lepton / Boson
  through the optional ``flirpy``).
- Synchronisation: :class:`LiveSynchronizer` (capture thread per camera, latest-frame slots,
  poller) and :class:`OfflineSynchronizer` (nearest-timestamp matching), both reporting
  :class:`SyncStats`.
- Zones: :class:`Zone`, :func:`default_zones`, the :class:`ZoneMonitor` stage and its
  :class:`ZoneEvent`.
- Configuration: :func:`load_config` → :class:`PanoThermConfig` (YAML, checked up front).
"""

from thermokit.apps.panotherm._config import (
    SCHEMA_VERSION,
    SOURCE_KINDS,
    ConfigError,
    FlirpySourceConfig,
    OutputsConfig,
    PanoramaConfig,
    PanoThermConfig,
    RecordingSourceConfig,
    SimulatorSourceConfig,
    StageConfig,
    SyncConfig,
    UvcSourceConfig,
    config_from_dict,
    load_config,
)
from thermokit.apps.panotherm._replay import (
    IterableSource,
    RecordingSource,
    ReplayClock,
    SimulatorSource,
    recording_sources,
    simulator_sources,
)
from thermokit.apps.panotherm._sources import (
    FlirpySource,
    FrameSource,
    UvcSource,
    counts_from_capture,
)
from thermokit.apps.panotherm._sync import LiveSynchronizer, OfflineSynchronizer, SyncStats
from thermokit.apps.panotherm._zones import (
    Zone,
    ZoneEvent,
    ZoneMonitor,
    default_zones,
    zones_from_polygons,
)

__all__ = [
    "SCHEMA_VERSION",
    "SOURCE_KINDS",
    "ConfigError",
    "FlirpySource",
    "FlirpySourceConfig",
    "FrameSource",
    "IterableSource",
    "LiveSynchronizer",
    "OfflineSynchronizer",
    "OutputsConfig",
    "PanoThermConfig",
    "PanoramaConfig",
    "RecordingSource",
    "RecordingSourceConfig",
    "ReplayClock",
    "SimulatorSource",
    "SimulatorSourceConfig",
    "StageConfig",
    "SyncConfig",
    "SyncStats",
    "UvcSource",
    "UvcSourceConfig",
    "Zone",
    "ZoneEvent",
    "ZoneMonitor",
    "config_from_dict",
    "counts_from_capture",
    "default_zones",
    "load_config",
    "recording_sources",
    "simulator_sources",
    "zones_from_polygons",
]
