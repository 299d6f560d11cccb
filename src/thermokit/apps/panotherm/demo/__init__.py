"""PanoTherm's demo and its scoring: the simulator end to end, measured against ground truth.

Not part of the product pipeline (:mod:`thermokit.apps.panotherm`): this package only
*uses* it — the pipeline, runner and outputs never import the demo.

- :func:`run_demo` (``thermokit demo``) with :class:`DemoSettings` → :class:`DemoResult`:
  simulate a calibration session and a blind-spot drive, calibrate, register on the hood
  marker, run the pipeline, score and write ``report.html``.
- Scoring a run against a simulated recording: :class:`GroundTruthBoxes` (the true people in
  the run's panorama) and :class:`RunEvaluation` (HOTA / CLEAR / identity, seam crossings,
  localisation error); :data:`PEOPLE_CLASSES`, :data:`IGNORED_CLASSES`; :class:`SeamDoubling`
  (people in an overlap strip near the car: whole, doubled, cut or missed).
- :func:`register`: ``vehicle_from_rig`` from the hood marker in a drive's parked frame sets.
"""

from thermokit.apps.panotherm.demo._evaluate import (
    IGNORED_CLASSES,
    PEOPLE_CLASSES,
    GroundTruthBoxes,
    RunEvaluation,
)
from thermokit.apps.panotherm.demo._run import Progress, register, run_demo
from thermokit.apps.panotherm.demo._seams import SeamDoubling
from thermokit.apps.panotherm.demo._types import DemoResult, DemoSettings

__all__ = [
    "IGNORED_CLASSES",
    "PEOPLE_CLASSES",
    "DemoResult",
    "DemoSettings",
    "GroundTruthBoxes",
    "Progress",
    "RunEvaluation",
    "SeamDoubling",
    "register",
    "run_demo",
]
