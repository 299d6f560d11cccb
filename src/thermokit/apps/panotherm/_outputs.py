"""What a PanoTherm run writes: track tables, zone events, a MOT file, the two videos, Rerun.

- :class:`TrackLog` — one row per track and frame set (CSV and / or JSON lines) and the zone
  events (CSV);
- :class:`RunOutputs` — every sink an :class:`~thermokit.apps.panotherm.OutputsConfig`
  enables, fed one :class:`~thermokit.apps.panotherm.PipelineResult` at a time.

Pictures (panorama and radar MP4, Rerun) are drawn by the interface layer, which an app never
imports (docs/architecture.md: imports go down only): the caller injects a :class:`PicturesFactory`
— ``thermokit.viz.PanoThermPictures``, which ``thermokit run`` and ``thermokit demo`` pass.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any, Protocol

import numpy as np

from thermokit._errors import ThermokitError, ThermokitIOError
from thermokit.apps.panotherm._config import OutputsConfig
from thermokit.apps.panotherm._pipeline import PipelineResult
from thermokit.detect import Detections, write_mot
from thermokit.rules import Zone
from thermokit.vehicle import VehicleShape

#: Columns of the track table (CSV header, JSON keys). Positions are the vehicle frame
#: (x forward, y left), metres; ``heading_rad`` = ``atan2(y, x)``, the bearing from the
#: vehicle origin; empty / null where the track could not be localised. ``coasted``: the
#: row is the track's prediction inside a blind sector (NUC, dropped camera), not a detection.
#: ``height_source``: ``measured`` (feet visible), ``remembered`` (feet hidden, the track's
#: own height / width from earlier frames), ``prior`` (feet hidden, never seen whole: 1.7 m).
#: ``track_*``: the track's filtered state (constant-velocity Kalman in metres): position,
#: velocity (m/s, vehicle frame) and ``track_sigma_m`` = √trace of the position covariance.
TRACK_FIELDS = (
    "time_s",
    "frame_set",
    "track_id",
    "x_m",
    "y_m",
    "distance_m",
    "heading_rad",
    "height_m",
    "confidence",
    "fallback_height",
    "coasted",
    "valid",
    "height_source",
    "track_x_m",
    "track_y_m",
    "track_vx_mps",
    "track_vy_mps",
    "track_sigma_m",
)
#: ``height_source`` codes (``thermokit.localize.HEIGHT_*``) as written.
HEIGHT_SOURCE_NAMES = ("measured", "remembered", "prior")
EVENT_FIELDS = ("time_s", "kind", "zone", "track_id", "x_m", "y_m")


def _num(value: float) -> float | None:
    return float(value) if math.isfinite(float(value)) else None


def track_records(result: PipelineResult) -> list[dict[str, Any]]:
    """One dict per tracked detection of a result, keyed by :data:`TRACK_FIELDS`."""
    d = result.detections
    n = len(d)
    data = d.data
    xy = data.get("ground_xy_m", np.full((n, 2), np.nan))
    nan = np.full(n, np.nan)
    dist, head = data.get("distance_m", nan), data.get("heading_rad", nan)
    height = data.get("height_m", nan)
    fallback = data.get("fallback_height", np.zeros(n, bool))
    valid = data.get("valid", np.zeros(n, bool))
    coasted = data.get("coasted", np.zeros(n, bool))
    source = data.get("height_source", np.where(fallback, 2, 0))
    txy = data.get("track_xy_m", np.full((n, 2), np.nan))
    tv = data.get("track_velocity_mps", np.full((n, 2), np.nan))
    ts = data.get("track_sigma_m", nan)
    return [
        {
            "time_s": result.time_s,
            "frame_set": result.index,
            "track_id": int(d.tracker_id[i]),
            "x_m": _num(xy[i, 0]),
            "y_m": _num(xy[i, 1]),
            "distance_m": _num(dist[i]),
            "heading_rad": _num(head[i]),
            "height_m": _num(height[i]),
            "confidence": float(d.confidence[i]),
            "fallback_height": bool(fallback[i]),
            "coasted": bool(coasted[i]),
            "valid": bool(valid[i]),
            "height_source": HEIGHT_SOURCE_NAMES[int(source[i])]
            if 0 <= int(source[i]) < len(HEIGHT_SOURCE_NAMES)
            else None,
            "track_x_m": _num(txy[i, 0]),
            "track_y_m": _num(txy[i, 1]),
            "track_vx_mps": _num(tv[i, 0]),
            "track_vy_mps": _num(tv[i, 1]),
            "track_sigma_m": _num(ts[i]),
        }
        for i in range(n)
    ]


def _open(path: Path) -> IO[str]:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        return path.open("w", newline="", encoding="utf-8")
    except OSError as exc:
        raise ThermokitIOError(f"cannot write {path}: {exc.strerror or exc}") from exc


class TrackLog:
    """Track rows as CSV and / or JSON lines, zone events as CSV (each file optional).

    Rows are flushed per frame set, so a crash loses at most one frame set. Floats keep 6
    decimals; a value that is not finite is written empty (CSV) / ``null`` (JSON).
    """

    def __init__(
        self,
        csv_path: Path | None = None,
        jsonl_path: Path | None = None,
        events_path: Path | None = None,
    ) -> None:
        self.paths = [p for p in (csv_path, jsonl_path, events_path) if p is not None]
        self._csv = None if csv_path is None else _open(csv_path)
        self._jsonl = None if jsonl_path is None else _open(jsonl_path)
        self._events = None if events_path is None else _open(events_path)
        self._csv_writer = None if self._csv is None else csv.writer(self._csv)
        self._event_writer = None if self._events is None else csv.writer(self._events)
        if self._csv_writer is not None:
            self._csv_writer.writerow(TRACK_FIELDS)
        if self._event_writer is not None:
            self._event_writer.writerow(EVENT_FIELDS)
        self.rows = self.events = 0

    @staticmethod
    def _cell(value: object) -> str:
        if value is None:
            return ""
        if isinstance(value, bool):
            return str(int(value))
        if isinstance(value, float):
            return f"{value:.6f}"
        return str(value)

    def write(self, result: PipelineResult) -> None:
        """Append one frame set's tracks and events."""
        records = track_records(result)
        if self._csv_writer is not None:
            for r in records:
                self._csv_writer.writerow([self._cell(r[k]) for k in TRACK_FIELDS])
            self._csv.flush()  # type: ignore[union-attr]
        if self._jsonl is not None:
            for r in records:
                self._jsonl.write(json.dumps(r) + "\n")
            self._jsonl.flush()
        if self._event_writer is not None and result.events:
            for e in result.events:
                x, y = e.position_xy_m if e.position_xy_m is not None else (None, None)
                row = (e.time_s, e.kind, e.rule, e.track_id, x, y)
                self._event_writer.writerow([self._cell(v) for v in row])
            self._events.flush()  # type: ignore[union-attr]
        self.rows += len(records)
        self.events += len(result.events)

    def close(self) -> None:
        """Close the files (idempotent)."""
        for f in (self._csv, self._jsonl, self._events):
            if f is not None:
                f.close()
        self._csv = self._jsonl = self._events = None
        self._csv_writer = self._event_writer = None


class ResultSink(Protocol):
    """A sink fed one :class:`PipelineResult` at a time (videos, a Rerun recording …).

    ``timings_s`` holds seconds spent so far under ``render``, ``encode`` and / or ``files``;
    ``close()`` finishes the files and returns what was written (output name → path).
    """

    timings_s: dict[str, float]

    def write(self, result: PipelineResult) -> None: ...

    def close(self) -> dict[str, Path]: ...


class PicturesFactory(Protocol):
    """Builds the picture sink of a run (``thermokit.viz.PanoThermPictures`` is one).

    Called once, after the output folder exists, with the outputs configuration, the zones
    and vehicle the radar draws, the video frame rate and the Rerun file (None = none). The
    sink it returns may also offer ``last_panorama`` / ``last_radar`` (RGB stills).
    """

    def __call__(
        self,
        outputs: OutputsConfig,
        *,
        zones: Sequence[Zone],
        vehicle: VehicleShape | None,
        frame_rate_hz: float,
        rerun: Path | None,
    ) -> ResultSink: ...


class RunOutputs:
    """Every output of a run that ``outputs`` enables.

    Parameters
    ----------
    outputs : OutputsConfig
        File per output (None = off); the folder is created.
    zones, vehicle : what the radar draws.
    frame_rate_hz : float
        Frame rate of the videos.
    rerun : Path, optional
        Overrides ``outputs.rerun`` (``--rerun FILE.rrd``).
    pictures : PicturesFactory, optional
        Draws the panorama / radar videos and the Rerun log (``thermokit.viz.PanoThermPictures``);
        needed only when one of those outputs is on.

    Raises
    ------
    ThermokitIOError
        A file or the folder cannot be created.
    ThermokitError
        Rerun output without the optional ``rerun-sdk``; video or Rerun output without
        ``pictures``.
    """

    def __init__(
        self,
        outputs: OutputsConfig,
        *,
        zones: Sequence[Zone] = (),
        vehicle: VehicleShape | None = None,
        frame_rate_hz: float = 27.0,
        rerun: Path | None = None,
        pictures: PicturesFactory | None = None,
    ) -> None:
        self.outputs = outputs
        rerun_path = rerun if rerun is not None else outputs.rerun
        if rerun_path is not None and importlib.util.find_spec("rerun") is None:
            raise ThermokitError(
                "Rerun output needs the optional extra 'viz' (rerun-sdk), which is not "
                'installed: pip install "thermokit[viz]", or drop --rerun / outputs.rerun'
            )
        drawn = [k for k in ("panorama_mp4", "radar_mp4") if getattr(outputs, k) is not None]
        drawn += ["rerun"] if rerun_path is not None else []
        if drawn and pictures is None:
            raise ThermokitError(
                f"outputs {', '.join(drawn)} need a picture renderer, which this caller did not "
                "give: pass pictures=thermokit.viz.PanoThermPictures (thermokit run and "
                "thermokit demo do), or switch those outputs off"
            )
        try:
            outputs.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ThermokitIOError(
                f"cannot create {outputs.folder}: {exc.strerror or exc}"
            ) from exc
        table = outputs.tracks_csv or outputs.tracks_jsonl
        self.events_path = None if table is None else table.parent / "events.csv"
        self.tracks = TrackLog(outputs.tracks_csv, outputs.tracks_jsonl, self.events_path)
        self._mot: dict[int, Detections] | None = {} if outputs.mot is not None else None
        self.pictures: ResultSink | None = None
        if drawn and pictures is not None:
            try:
                self.pictures = pictures(
                    outputs,
                    zones=zones,
                    vehicle=vehicle,
                    frame_rate_hz=frame_rate_hz,
                    rerun=rerun_path,
                )
            except BaseException:
                self.tracks.close()
                raise
        self._files_s = 0.0
        self._pictures_closed = False

    @property
    def timings_s(self) -> dict[str, float]:
        """Seconds spent rendering, encoding video and writing files.

        Keys ``render``, ``encode`` and ``files`` (tables, MOT, Rerun).
        """
        out = {"render": 0.0, "encode": 0.0, "files": self._files_s}
        if self.pictures is not None:
            for key, value in self.pictures.timings_s.items():
                out[key] = out.get(key, 0.0) + value
        return out

    @property
    def last_panorama(self) -> np.ndarray | None:
        """The latest annotated panorama (RGB), if the picture sink keeps one."""
        return getattr(self.pictures, "last_panorama", None)

    @property
    def last_radar(self) -> np.ndarray | None:
        """The latest radar view (RGB), if the picture sink keeps one."""
        return getattr(self.pictures, "last_radar", None)

    def write(self, result: PipelineResult) -> None:
        """Feed one frame set's result to every sink."""
        if self.pictures is not None:
            self.pictures.write(result)
        t0 = time.perf_counter()
        self.tracks.write(result)
        if self._mot is not None and len(result.detections):
            d = result.detections
            self._mot[result.index + 1] = Detections(d.xyxy, d.confidence, None, d.tracker_id)
        self._files_s += time.perf_counter() - t0

    def close(self) -> dict[str, Path]:
        """Finish every file; returns what was written (name → path)."""
        written: dict[str, Path] = {}
        if self.pictures is not None and not self._pictures_closed:
            written.update(self.pictures.close())
            self._pictures_closed = True
        self.tracks.close()
        o = self.outputs
        if self._mot is not None and o.mot is not None:
            write_mot(o.mot, self._mot)
            written["mot"] = o.mot
            self._mot = None
        for key in ("tracks_csv", "tracks_jsonl"):
            path = getattr(o, key)
            if path is not None:
                written[key] = path
        if self.events_path is not None:
            written["events"] = self.events_path
        return written
