"""Thermal SAR: replay thermal + depth recordings through :mod:`thermokit.sar` to a projector.

- Configuration: :func:`load_config` → :class:`SarConfig` (YAML, checked up front).
- Runs: :class:`SarRun` (``thermokit sar run``): the thermal frame that matches each depth
  frame (latency compensated), the projection, PNG / MP4 outputs, a borderless full-screen
  window (:class:`FullscreenDisplay`, optional extra ``sar``) and probe readings
  (``thermokit sar probe``); :class:`SarSummary`.
"""

from thermokit.apps.sar._config import (
    SCHEMA_VERSION,
    CalibrationConfig,
    ConfigError,
    DisplayConfig,
    OutputConfig,
    ProbeConfig,
    ProjectionConfig,
    SarConfig,
    SyncConfig,
    config_from_dict,
    load_config,
)
from thermokit.apps.sar._display import FullscreenDisplay
from thermokit.apps.sar._runner import SarRun, SarSummary

__all__ = [
    "SCHEMA_VERSION",
    "CalibrationConfig",
    "ConfigError",
    "DisplayConfig",
    "FullscreenDisplay",
    "OutputConfig",
    "ProbeConfig",
    "ProjectionConfig",
    "SarConfig",
    "SarRun",
    "SarSummary",
    "SyncConfig",
    "config_from_dict",
    "load_config",
]
