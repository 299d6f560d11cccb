"""3D thermal mapping app: an RGB-D(+thermal) sequence → mesh with per-vertex temperature.

:func:`run_mapping` wires the capability :mod:`thermokit.mapping` (readers, Open3D tracking +
TSDF fusion, mesh, spline thermal poses, raycast temperature fusion); :func:`write_outputs`
writes ``mesh.ply`` (float vertex properties ``temperature``, ``temperature_count``,
``temperature_spread``), ``mesh.glb``, ``render.png``, ``trajectory.txt``, ``summary.json`` and
``report.html``, ``render_highlight.png`` and the offline 3D viewer ``viewer.html``
(:func:`write_viewer`). ``thermokit map`` is the command line.
"""

from thermokit.apps.mapping._outputs import summary_dict, write_outputs, write_report
from thermokit.apps.mapping._pipeline import (
    MappingOptions,
    MappingResult,
    ThermalSummary,
    run_mapping,
    thermal_poses,
)
from thermokit.apps.mapping._viewer import viewer_html, write_viewer

__all__ = [
    "MappingOptions",
    "MappingResult",
    "ThermalSummary",
    "run_mapping",
    "summary_dict",
    "thermal_poses",
    "viewer_html",
    "write_outputs",
    "write_report",
    "write_viewer",
]
