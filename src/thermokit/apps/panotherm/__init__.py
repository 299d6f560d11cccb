"""PanoTherm: four roof cameras → 360° panorama → tracked people → radar and blind-spot alerts.

- Frames come from the capability :mod:`thermokit.sources` (frame sources, replay and the
  live / offline synchronisers); the app configures and wires them.
- Blind-spot alerts: :func:`default_zones` (the car's four zones, built from
  :mod:`thermokit.rules`, whose ``ZoneMonitor`` stage turns tracks into ``Event`` s).
- Configuration: :func:`load_config` → :class:`PanoThermConfig` (YAML, checked up front).
- Pipeline: :class:`PanoThermPipeline` (``process(frame_set) -> PipelineResult``: stitch,
  detect, track across the seam, localise, zone events), the vehicle's own body
  (:func:`vehicle_mask` of a :class:`thermokit.vehicle.VehicleShape`), :class:`PipelineStats`;
  its tracking stage is :class:`thermokit.track.CoastingTracker` (id bridging over blind
  spells); ego-motion (:class:`EgoMotion`: the vehicle's yaw from ``vehicle.csv`` or the
  panorama's own shift, :class:`PanoramaShift`) keeps tracks through turns.
- Outputs: :class:`RunOutputs` (track CSV / JSON lines, zone events, MOT file; panorama and
  radar MP4 and Rerun through an injected :class:`PicturesFactory` — the interface layer's
  ``thermokit.viz.PanoThermPictures``, since an app never imports ``viz``).
- Runs: :class:`PanoThermRun` / :func:`run_config` (``thermokit run``).

The demo (``thermokit demo``) and the scoring against simulated ground truth live apart from
the product pipeline, in :mod:`thermokit.apps.panotherm.demo`.
"""

from thermokit.apps.panotherm._alerts import default_zones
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
from thermokit.apps.panotherm._ego import EGO_MOTION_MODES, EgoMotion, PanoramaShift
from thermokit.apps.panotherm._outputs import (
    TRACK_FIELDS,
    PicturesFactory,
    ResultSink,
    RunOutputs,
    TrackLog,
    track_records,
)
from thermokit.apps.panotherm._pipeline import STAGES, PanoThermPipeline, PipelineResult
from thermokit.apps.panotherm._runner import PanoThermRun, RunSummary, run_config
from thermokit.apps.panotherm._stats import PipelineStats
from thermokit.apps.panotherm._vehicle import vehicle_mask

__all__ = [
    "EGO_MOTION_MODES",
    "SCHEMA_VERSION",
    "SOURCE_KINDS",
    "STAGES",
    "TRACK_FIELDS",
    "ConfigError",
    "EgoMotion",
    "FlirpySourceConfig",
    "OutputsConfig",
    "PanoThermConfig",
    "PanoThermPipeline",
    "PanoThermRun",
    "PanoramaConfig",
    "PanoramaShift",
    "PicturesFactory",
    "PipelineResult",
    "PipelineStats",
    "RecordingSourceConfig",
    "ResultSink",
    "RunOutputs",
    "RunSummary",
    "SimulatorSourceConfig",
    "StageConfig",
    "SyncConfig",
    "TrackLog",
    "UvcSourceConfig",
    "config_from_dict",
    "default_detector",
    "default_tracker",
    "default_zones",
    "load_config",
    "run_config",
    "track_records",
    "vehicle_mask",
]
