"""What the demo takes and what it returns: :class:`DemoSettings`, :class:`DemoResult`.

Both the run (:mod:`._run`) and the report (:mod:`._report`) read these, so they live here
and the imports go one way: ``_run`` → ``_report`` → ``_types``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from thermokit._errors import InvalidInputError
from thermokit.apps.panotherm._stats import PipelineStats
from thermokit.sources import SyncStats

#: Progress callback: ``progress(stage, done, total)``; stages ``simulate drive``,
#: ``simulate calibration``, ``detect boards``, ``calibrate``, ``register``, ``pipeline``.
Progress = Callable[[str, int, int | None], None]


@dataclass(frozen=True)
class DemoSettings:
    """What the demo simulates.

    Parameters
    ----------
    seed : int
        Seed of both simulations.
    views : int
        Calibration views per camera (≥ 6, the fewest the intrinsic calibration accepts).
    overlap_views : int
        Calibration views per neighbouring pair (both cameras see the board).
    duration_s : float
        Length of the blind-spot drive, seconds.
    """

    seed: int = 0
    views: int = 15
    overlap_views: int = 10
    duration_s: float = 16.0

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InvalidInputError(f"seed must be an int >= 0, got {self.seed!r}")
        if not isinstance(self.views, int) or self.views < 6:
            raise InvalidInputError(f"views must be an int >= 6, got {self.views!r}")
        if not isinstance(self.overlap_views, int) or self.overlap_views < 1:
            raise InvalidInputError(
                f"overlap_views must be an int >= 1, got {self.overlap_views!r}"
            )
        if not 1.0 <= float(self.duration_s) <= 120.0:
            raise InvalidInputError(f"duration_s must be within 1 … 120 s, got {self.duration_s}")


@dataclass
class DemoResult:
    """Everything the demo measured (all numbers also in ``report.html``).

    Attributes
    ----------
    out : Path
    files : dict[str, Path]
        Output name → file.
    calibration : dict
        Intrinsics per camera, rig pairs, RMS and loop closure (see :mod:`._calib`).
    registration : dict
        ``rms_residual_deg``, ``views``, ``camera``, and the errors of every camera's
        ``vehicle_from_cam`` against the truth: ``max_rotation_error_deg``,
        ``max_translation_error_mm``.
    tracking : dict
        :meth:`RunEvaluation.summary` (HOTA, MOTA, IDF1 …, seam crossings, localisation).
    pipeline : PipelineStats
    sync : SyncStats
    rates : dict[str, float]
        ``pipeline_sets_per_s`` (stages only) and ``with_video_sets_per_s`` (stages +
        rendering + encoding).
    stage_seconds : dict[str, float]
        Wall time of the demo's own steps.
    events : list of dict
        Zone events (time, kind, zone, track).
    wall_s : float
    notes : list of str
    """

    out: Path
    files: dict[str, Path]
    calibration: dict[str, Any]
    registration: dict[str, Any]
    tracking: dict[str, Any]
    pipeline: PipelineStats
    sync: SyncStats
    rates: dict[str, float]
    stage_seconds: dict[str, float]
    events: list[dict[str, Any]] = field(default_factory=list)
    wall_s: float = 0.0
    notes: list[str] = field(default_factory=list)
