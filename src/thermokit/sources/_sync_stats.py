"""Statistics of frame-set assembly, shared by the live and the offline synchroniser."""

from __future__ import annotations

import logging
from array import array
from dataclasses import dataclass

from rich import box
from rich.table import Table

from thermokit.thermal import FrameSet, ThermalFrame

# the synchronisers' logger: stale warnings come from the module users configure
log = logging.getLogger("thermokit.sources._sync")


@dataclass(frozen=True)
class SyncStats:
    """What happened to the frames of a run (a snapshot; all dicts keyed by camera id).

    Attributes
    ----------
    camera_ids : tuple of str
    frame_sets : int
        Frame sets emitted.
    received : frames that reached the synchroniser.
    dropped : frames the camera skipped (gaps in ``frame_index``).
    repeated : sets that carried the same frame (same ``frame_index``) as the previous set.
    superseded : frames received but never used (overwritten before a poll, or never the
        nearest to a set time).
    nuc : frames flagged ``nuc`` (shutter / FFC in progress).
    missing : sets in which the camera's slot was None.
    stale_events : times the camera went stale.
    stale : cameras stale at the time of the snapshot.
    errors : frames the source failed to deliver (skipped and counted).
    skew_mean_s, skew_max_s : float
        Mean / max over the sets of max − min frame timestamp, seconds (0 with no sets).
    """

    camera_ids: tuple[str, ...]
    frame_sets: int
    received: dict[str, int]
    dropped: dict[str, int]
    repeated: dict[str, int]
    superseded: dict[str, int]
    nuc: dict[str, int]
    missing: dict[str, int]
    stale_events: dict[str, int]
    stale: tuple[str, ...]
    errors: dict[str, int]
    skew_mean_s: float
    skew_max_s: float

    def summary_table(self, title: str = "Frame synchronisation") -> Table:
        """A rich Table: one row per camera, skew and set count in the caption."""
        caption = (
            f"{self.frame_sets} frame sets, skew mean {1e3 * self.skew_mean_s:.1f} ms, max "
            f"{1e3 * self.skew_max_s:.1f} ms. dropped = frame-index gaps, repeated = same frame "
            "in consecutive sets, unused = received but never in a set, missing = sets "
            "without the camera, stale = times it went silent"
        )
        table = Table(
            title=title, caption=caption, box=box.SIMPLE_HEAD, pad_edge=False, collapse_padding=True
        )
        table.add_column("camera", no_wrap=True)
        for name in ("frames", "dropped", "repeated", "unused", "NUC", "missing", "stale"):
            table.add_column(name, justify="right", no_wrap=True)
        table.add_column("errors", justify="right", no_wrap=True)
        table.add_column("state", no_wrap=True)
        for cam in self.camera_ids:
            state = "[red]stale[/red]" if cam in self.stale else "[green]ok[/green]"
            table.add_row(
                cam,
                str(self.received[cam]),
                str(self.dropped[cam]),
                str(self.repeated[cam]),
                str(self.superseded[cam]),
                str(self.nuc[cam]),
                str(self.missing[cam]),
                str(self.stale_events[cam]),
                str(self.errors[cam]),
                state,
            )
        return table


class SetStats:
    """Poller-side counters (one thread only) and the stale logic shared by both modes."""

    def __init__(self, camera_ids: tuple[str, ...]) -> None:
        self.camera_ids = camera_ids
        zero = dict.fromkeys(camera_ids, 0)
        self.repeated, self.missing, self.stale_events = dict(zero), dict(zero), dict(zero)
        self.stale: set[str] = set()
        self.last_index: dict[str, int | None] = dict.fromkeys(camera_ids)
        self.skews_s = array("d")

    def slot(self, cam: str, frame: ThermalFrame | None, is_stale: bool) -> ThermalFrame | None:
        """Apply the stale rule to one camera's candidate frame; count; return what goes in."""
        if is_stale:
            if cam not in self.stale:
                self.stale.add(cam)
                self.stale_events[cam] += 1
                log.warning(
                    "camera %s is stale: no new frame, its slot is None until it recovers", cam
                )
            frame = None
        elif cam in self.stale and frame is not None:
            self.stale.discard(cam)
            log.info("camera %s recovered", cam)
        if frame is None:
            self.missing[cam] += 1
        else:
            if frame.frame_index == self.last_index[cam]:
                self.repeated[cam] += 1
            self.last_index[cam] = frame.frame_index
        return frame

    def emitted(self, frame_set: FrameSet) -> None:
        self.skews_s.append(frame_set.skew_s)

    def snapshot(self, **per_camera: dict[str, int]) -> SyncStats:
        n = len(self.skews_s)
        return SyncStats(
            camera_ids=self.camera_ids,
            frame_sets=n,
            repeated=dict(self.repeated),
            missing=dict(self.missing),
            stale_events=dict(self.stale_events),
            stale=tuple(c for c in self.camera_ids if c in self.stale),
            skew_mean_s=float(sum(self.skews_s) / n) if n else 0.0,
            skew_max_s=float(max(self.skews_s)) if n else 0.0,
            **per_camera,
        )
