"""Thermal spatial augmented reality: paint measured temperatures back onto the surfaces.

- :class:`SarSetup` / :func:`load_setup`: the depth camera, thermal camera and projector (an
  inverse pinhole) with their poses; the depth camera's frame is the reference;
- :class:`SarProjection`: the per-frame stage ``(depth_m, thermal_c) -> SarFrame`` (points,
  thermal occlusion test, projector z-buffer, colour scale), compiled or numpy;
- :class:`ColourScale`: blue (cold) … red (warm) between user limits;
- :class:`ThermalSync`: picks / interpolates the thermal frame that matches a depth frame
  (latency compensation);
- probe: :class:`Probe` (nearest point within a tolerance → temperature and spread, ring in
  the projection), :func:`read_probe_csv`, :class:`ZmqProbeSource`.
"""

from thermokit.sar._colour import LUT_SIZE, STOPS_RGB, ColourScale
from thermokit.sar._latency import SYNC_MODES, ThermalSync, ThermalSyncResult
from thermokit.sar._probe import (
    Probe,
    ProbePose,
    ProbeReading,
    ZmqProbeSource,
    draw_ring,
    read_probe_csv,
)
from thermokit.sar._projection import (
    BACKENDS,
    SPLAT_MODES,
    SarFrame,
    SarProjection,
    SarStats,
    lens_params,
)
from thermokit.sar._setup import SarSetup, load_setup

__all__ = [
    "BACKENDS",
    "LUT_SIZE",
    "SPLAT_MODES",
    "STOPS_RGB",
    "SYNC_MODES",
    "ColourScale",
    "Probe",
    "ProbePose",
    "ProbeReading",
    "SarFrame",
    "SarProjection",
    "SarSetup",
    "SarStats",
    "ThermalSync",
    "ThermalSyncResult",
    "ZmqProbeSource",
    "draw_ring",
    "lens_params",
    "load_setup",
    "read_probe_csv",
]
