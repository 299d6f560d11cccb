"""What a PanoTherm pipeline did: per-camera gaps, tracks, events and stage timings."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from rich import box
from rich.table import Table

from thermokit.rules import Event

# the pipeline's logger: its warnings come from the module users configure
log = logging.getLogger("thermokit.apps.panotherm._pipeline")


@dataclass(frozen=True)
class PipelineStats:
    """A snapshot of a pipeline run (dicts keyed by camera id or stage name).

    Attributes
    ----------
    frame_sets : int
    camera_ids : tuple of str
    missing : frame sets without a frame of the camera (dropped, stale, unreadable file).
    nuc : frame sets in which the camera was in NUC (its pixels ignored by the detector).
    bad_frames : frames dropped because they did not fit the rig camera (size / dtype).
    tracked_rows : tracked detections output, summed over frame sets.
    track_ids : distinct track ids output.
    enter_events, leave_events : zone events.
    stage_total_s : seconds spent per stage in total.
    """

    frame_sets: int
    camera_ids: tuple[str, ...]
    missing: dict[str, int]
    nuc: dict[str, int]
    bad_frames: dict[str, int]
    tracked_rows: int
    track_ids: int
    enter_events: int
    leave_events: int
    stage_total_s: dict[str, float]

    @property
    def total_s(self) -> float:
        """Seconds spent in all stages together."""
        return float(sum(self.stage_total_s.values()))

    @property
    def frame_sets_per_s(self) -> float:
        """Throughput of the stages (frame sets per second of pipeline time; 0 if none)."""
        return self.frame_sets / self.total_s if self.total_s > 0 else 0.0

    def stage_ms(self) -> dict[str, float]:
        """Mean milliseconds per frame set and stage."""
        n = max(self.frame_sets, 1)
        return {k: 1e3 * v / n for k, v in self.stage_total_s.items()}

    def summary_table(self, title: str = "PanoTherm pipeline") -> Table:
        """A rich Table: mean time per stage, then per-camera gaps."""
        table = Table(title=title, box=box.SIMPLE_HEAD, pad_edge=False, collapse_padding=True)
        table.add_column("stage", no_wrap=True)
        table.add_column("ms / set", justify="right", no_wrap=True)
        ms = self.stage_ms()
        for stage, value in ms.items():
            table.add_row(stage, f"{value:.2f}")
        table.add_row(
            "[bold]total[/bold]",
            f"[bold]{sum(ms.values()):.2f}[/bold] ({self.frame_sets_per_s:.0f} sets/s)",
        )
        for c in self.camera_ids:
            if self.missing[c] or self.nuc[c] or self.bad_frames[c]:
                table.add_row(
                    c, f"{self.missing[c]} missing, {self.nuc[c]} NUC, {self.bad_frames[c]} bad"
                )
        return table


class StatsCounter:
    """Mutable counters behind :class:`PipelineStats` (one pipeline, one thread)."""

    def __init__(self, camera_ids: tuple[str, ...], stages: Sequence[str]) -> None:
        self.camera_ids = camera_ids
        zero = dict.fromkeys(camera_ids, 0)
        self._missing, self._nuc, self._bad = dict(zero), dict(zero), dict(zero)
        self._warned_missing: set[str] = set()
        self._warned_bad: set[str] = set()
        self._stage = dict.fromkeys(stages, 0.0)
        self._sets = self._rows = self._enter = self._leave = 0
        self._ids: set[int] = set()

    def missing(self, cam: str) -> None:
        self._missing[cam] += 1
        if cam not in self._warned_missing:
            self._warned_missing.add(cam)
            log.warning(
                "camera %s delivered no frame (frame set %d): its sector is blind until it "
                "returns; further gaps are counted, not reported",
                cam,
                self._sets,
            )

    def bad(self, cam: str, shape: tuple[int, ...], dtype: np.dtype) -> None:
        self._bad[cam] += 1
        if cam not in self._warned_bad:
            self._warned_bad.add(cam)
            log.warning(
                "camera %s: a frame of shape %s %s does not fit the rig camera; it is skipped "
                "(check that the rig file belongs to this camera); further ones are counted",
                cam,
                shape,
                dtype,
            )

    def frame_set(
        self,
        timings: dict[str, float],
        rows: int,
        ids: np.ndarray,
        events: Sequence[Event],
        nuc: Sequence[str],
    ) -> None:
        self._sets += 1
        for stage, seconds in timings.items():
            self._stage[stage] += seconds
        self._rows += rows
        self._ids.update(int(i) for i in ids)
        for e in events:
            if e.kind == "enter":
                self._enter += 1
            elif e.kind == "leave":
                self._leave += 1
        for cam in nuc:
            self._nuc[cam] += 1

    def snapshot(self) -> PipelineStats:
        return PipelineStats(
            frame_sets=self._sets,
            camera_ids=self.camera_ids,
            missing=dict(self._missing),
            nuc=dict(self._nuc),
            bad_frames=dict(self._bad),
            tracked_rows=self._rows,
            track_ids=len(self._ids),
            enter_events=self._enter,
            leave_events=self._leave,
            stage_total_s=dict(self._stage),
        )
