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
- Pipeline: :class:`PanoThermPipeline` (``process(frame_set) -> PipelineResult``: stitch,
  detect, track across the seam, localise, zone events), the vehicle's own body
  (:class:`VehicleShape`, :func:`vehicle_mask`), :class:`PipelineStats`; its tracking
  stage is :class:`thermokit.track.CoastingTracker` (id bridging over blind spells).
- Outputs: :class:`RunOutputs` (track CSV / JSON lines, zone events, MOT file; panorama and
  radar MP4 and Rerun through an injected :class:`PicturesFactory` — the interface layer's
  ``thermokit.viz.PanoThermPictures``, since an app never imports ``viz``).
- Runs: :class:`PanoThermRun` / :func:`run_config` (``thermokit run``), :func:`run_demo`
  (``thermokit demo``); scoring against simulated ground truth: :class:`GroundTruthBoxes`,
  :class:`RunEvaluation`.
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
from thermokit.apps.panotherm._defaults import default_detector, default_tracker
from thermokit.apps.panotherm._demo import DemoResult, DemoSettings, run_demo
from thermokit.apps.panotherm._evaluate import GroundTruthBoxes, RunEvaluation
from thermokit.apps.panotherm._outputs import (
    TRACK_FIELDS,
    PicturesFactory,
    ResultSink,
    RunOutputs,
    TrackLog,
    track_records,
)
from thermokit.apps.panotherm._pipeline import STAGES, PanoThermPipeline, PipelineResult
from thermokit.apps.panotherm._replay import (
    IterableSource,
    RecordingSource,
    ReplayClock,
    SimulatorSource,
    recording_sources,
    simulator_sources,
)
from thermokit.apps.panotherm._runner import PanoThermRun, RunSummary, run_config
from thermokit.apps.panotherm._sources import (
    FlirpySource,
    FrameSource,
    UvcSource,
    counts_from_capture,
)
from thermokit.apps.panotherm._stats import PipelineStats
from thermokit.apps.panotherm._sync import LiveSynchronizer, OfflineSynchronizer, SyncStats
from thermokit.apps.panotherm._vehicle import VehicleShape, vehicle_mask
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
    "STAGES",
    "TRACK_FIELDS",
    "ConfigError",
    "DemoResult",
    "DemoSettings",
    "FlirpySource",
    "FlirpySourceConfig",
    "FrameSource",
    "GroundTruthBoxes",
    "IterableSource",
    "LiveSynchronizer",
    "OfflineSynchronizer",
    "OutputsConfig",
    "PanoThermConfig",
    "PanoThermPipeline",
    "PanoThermRun",
    "PanoramaConfig",
    "PicturesFactory",
    "PipelineResult",
    "PipelineStats",
    "RecordingSource",
    "RecordingSourceConfig",
    "ReplayClock",
    "ResultSink",
    "RunEvaluation",
    "RunOutputs",
    "RunSummary",
    "SimulatorSource",
    "SimulatorSourceConfig",
    "StageConfig",
    "SyncConfig",
    "SyncStats",
    "TrackLog",
    "UvcSource",
    "UvcSourceConfig",
    "VehicleShape",
    "Zone",
    "ZoneEvent",
    "ZoneMonitor",
    "config_from_dict",
    "counts_from_capture",
    "default_detector",
    "default_tracker",
    "default_zones",
    "load_config",
    "recording_sources",
    "run_config",
    "run_demo",
    "simulator_sources",
    "track_records",
    "vehicle_mask",
    "zones_from_polygons",
]
