"""What a PanoTherm run writes: track tables, zone events, a MOT file, the two videos, Rerun.

- :class:`TrackLog` — one row per track and frame set (CSV and / or JSON lines) and the zone
  events (CSV);
- :class:`PanoramaView` / :class:`RadarView` — render stages (``render(result) -> RGB``): the
  annotated panorama and the top-down radar with trails, lit zones and blind sectors;
- :class:`RunOutputs` — every sink an :class:`~thermokit.apps.panotherm.OutputsConfig`
  enables, fed one :class:`~thermokit.apps.panotherm.PipelineResult` at a time.

Drawing is done by :mod:`thermokit.viz`; this module only chooses what goes into a picture.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import cv2
import numpy as np

from thermokit._errors import ThermokitError, ThermokitIOError
from thermokit.apps.panotherm._config import OutputsConfig
from thermokit.apps.panotherm._pipeline import PipelineResult
from thermokit.apps.panotherm._vehicle import VehicleShape
from thermokit.apps.panotherm._zones import Zone
from thermokit.detect import Detections, write_mot
from thermokit.thermal import agc as agc_u8
from thermokit.thermal import auto_range, palette_lut
from thermokit.viz import RerunLogger, VideoWriter, render_panorama, render_radar

#: Columns of the track table (CSV header, JSON keys). Positions are the vehicle frame
#: (x forward, y left), metres; ``heading_rad`` = ``atan2(y, x)``, the bearing from the
#: vehicle origin; empty / null where the track could not be localised.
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
    "valid",
)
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
            "valid": bool(valid[i]),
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
                row = (e.time_s, e.kind, e.zone, e.tracker_id, x, y)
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


def labels(detections: Detections) -> list[str]:
    """``#id d.d m`` per detection; ``*`` marks a distance from the fallback height (feet
    hidden: the person is assumed 1.7 m tall)."""
    dist = detections.data.get("distance_m")
    fallback = detections.data.get("fallback_height")
    out = []
    for i, tid in enumerate(detections.tracker_id):
        text = f"#{int(tid)}"
        if dist is not None and np.isfinite(dist[i]):
            approx = "*" if fallback is not None and fallback[i] else ""
            text += f" {float(dist[i]):.1f} m{approx}"
        out.append(text)
    return out


class PanoramaView:
    """Render stage: the °C panorama in a palette with boxes, ids and distances.

    The display range follows the scene slowly (percentiles of a sub-sampled panorama,
    exponentially smoothed); missing cameras' sectors and pixels of cameras in NUC are
    darkened and hatched; a status line names the time and any camera that is down.

    Parameters
    ----------
    palette : str
        A :data:`thermokit.thermal.PALETTES` name.
    smoothing : float
        Smoothing of the display range in [0, 1).
    """

    def __init__(self, palette: str = "ironbow", *, smoothing: float = 0.9) -> None:
        self.palette = palette
        self._lut = palette_lut(palette).reshape(256, 1, 3)
        self.smoothing = float(smoothing)
        self._range: tuple[float, float] | None = None

    def render(self, result: PipelineResult) -> np.ndarray:
        """(H, W, 3) uint8 RGB of one result."""
        pano = result.panorama
        image = pano.image
        sample = image[::3, ::3]
        ok = pano.valid_mask[::3, ::3]
        if ok.any():
            lo, hi = auto_range(np.where(ok, sample, np.nan), "percentile", high_pct=99.5)
            if self._range is not None:
                a = self.smoothing
                lo, hi = a * self._range[0] + (1 - a) * lo, a * self._range[1] + (1 - a) * hi
            self._range = (lo, max(hi, lo + 1.0))
        rng = self._range or (0.0, 1.0)
        grey = agc_u8(image, "percentile", range_=rng)
        rgb = cv2.LUT(cv2.merge([grey, grey, grey]), self._lut)  # = apply_palette, 10× faster
        invalid = ~pano.valid_mask
        if result.nuc_cameras and pano.source_camera is not None:
            nuc = [pano.camera_ids.index(c) for c in result.nuc_cameras]
            invalid = invalid | np.isin(pano.source_camera, nuc)
        out = render_panorama(rgb, result.detections, labels(result.detections), invalid)
        status = f"t = {result.time_s:6.2f} s"
        if result.missing_cameras:
            status += "   no frame: " + ", ".join(result.missing_cameras)
        if result.nuc_cameras:
            status += "   NUC: " + ", ".join(result.nuc_cameras)
        _outlined(out, status, (6, 14))
        return out


def _outlined(image: np.ndarray, text: str, org: tuple[int, int], scale: float = 0.42) -> None:
    """White text with a black outline drawn as offset copies of the thin stroke (a thicker
    Hershey stroke advances its glyphs further and would not line up with the text)."""
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            if dx or dy:
                cv2.putText(image, text, (org[0] + dx, org[1] + dy), cv2.FONT_HERSHEY_SIMPLEX,
                            scale, (0, 0, 0), 1, cv2.LINE_AA)  # fmt: skip
    cv2.putText(image, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (235, 238, 245), 1, cv2.LINE_AA)


@dataclass
class RadarView:
    """Render stage: tracks around the car seen from above (:func:`thermokit.viz.render_radar`).

    Parameters
    ----------
    zones : sequence of Zone
        Outlined; lit while occupied.
    vehicle : VehicleShape
        Outline drawn to scale.
    size_px, range_m : int, float
        Image side (pixels) and the range of the outer ring (metres).
    trail_s : float
        Seconds of past positions drawn behind each track.
    max_step_m : float
        A position this far from the track's previous trail point (within half a second) is
        left out of the trail as an outlier; the track's dot is still drawn there.
    frame_rate_hz : float
        Frame sets per second (trail length in frame sets).
    """

    zones: Sequence[Zone] = ()
    vehicle: VehicleShape = field(default_factory=VehicleShape)
    size_px: int = 640
    range_m: float = 20.0
    trail_s: float = 3.0
    frame_rate_hz: float = 27.0
    max_step_m: float = 1.5
    _trails: dict[int, deque] = field(default_factory=dict, init=False, repr=False)
    _seen: dict[int, int] = field(default_factory=dict, init=False, repr=False)
    _count: int = field(default=0, init=False, repr=False)

    def render(self, result: PipelineResult) -> np.ndarray:
        """(size_px, size_px, 3) uint8 RGB of one result."""
        d = result.detections
        valid = d.data.get("valid", np.zeros(len(d), bool))
        xy = d.data.get("ground_xy_m", np.full((len(d), 2), np.nan))[valid]
        ids = d.tracker_id[valid]
        keep = max(2, int(self.trail_s * self.frame_rate_hz))
        self._count += 1
        for tid, p in zip(ids, xy, strict=True):
            trail = self._trails.setdefault(int(tid), deque(maxlen=keep))
            recent = self._count - self._seen.get(int(tid), -keep) <= self.frame_rate_hz / 2
            if trail and recent and np.hypot(*(p - trail[-1])) > self.max_step_m:
                continue  # an outlier (feet hidden by another object): not in the trail
            trail.append(p.copy())
            self._seen[int(tid)] = self._count
        for tid in [t for t, c in self._seen.items() if self._count - c > keep]:
            self._trails.pop(tid, None)
            self._seen.pop(tid, None)
        trails = {t: np.array(q) for t, q in self._trails.items() if len(q) > 1}
        dist = d.data.get("distance_m")
        # a short title: render_radar's outlined text drifts on long strings, and an occupied
        # zone is lit and labelled on the radar itself
        status = f"t = {result.time_s:.1f} s"
        return render_radar(
            xy,
            ids,
            self.zones,
            result.occupied,
            result.blind_sectors_rad + result.nuc_sectors_rad,
            trails,
            distances_m=None if dist is None else dist[valid],
            size_px=self.size_px,
            range_m=self.range_m,
            car_length_m=self.vehicle.length_m,
            car_width_m=self.vehicle.width_m,
            sector_origin_xy_m=result.rig_xy_m,
            title=status,
        )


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

    Raises
    ------
    ThermokitIOError
        A file or the folder cannot be created.
    ThermokitError
        Rerun output without the optional ``rerun-sdk``.
    """

    def __init__(
        self,
        outputs: OutputsConfig,
        *,
        zones: Sequence[Zone] = (),
        vehicle: VehicleShape | None = None,
        frame_rate_hz: float = 27.0,
        rerun: Path | None = None,
    ) -> None:
        self.outputs = outputs
        rerun_path = rerun if rerun is not None else outputs.rerun
        if rerun_path is not None and importlib.util.find_spec("rerun") is None:
            raise ThermokitError(
                "Rerun output needs the optional extra 'viz' (rerun-sdk), which is not "
                'installed: pip install "thermokit[viz]", or drop --rerun / outputs.rerun'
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
        self.rerun = None if rerun_path is None else RerunLogger(rerun_path)
        wants_panorama = outputs.panorama_mp4 is not None or self.rerun is not None
        wants_radar = outputs.radar_mp4 is not None or self.rerun is not None
        self.panorama_view = PanoramaView() if wants_panorama else None
        self.radar_view = (
            RadarView(zones, vehicle or VehicleShape(), frame_rate_hz=frame_rate_hz)
            if wants_radar
            else None
        )
        self._videos = {
            key: VideoWriter(path, frame_rate_hz)
            for key, path in (("panorama", outputs.panorama_mp4), ("radar", outputs.radar_mp4))
            if path is not None
        }
        self.timings_s: dict[str, float] = {"render": 0.0, "encode": 0.0, "files": 0.0}
        self.last_panorama: np.ndarray | None = None
        self.last_radar: np.ndarray | None = None

    def write(self, result: PipelineResult) -> None:
        """Feed one frame set's result to every sink."""
        t0 = time.perf_counter()
        pano = radar = None
        if self.panorama_view is not None:
            pano = self.last_panorama = self.panorama_view.render(result)
        if self.radar_view is not None:
            radar = self.last_radar = self.radar_view.render(result)
        t1 = time.perf_counter()
        if pano is not None and "panorama" in self._videos:
            self._videos["panorama"].write(pano)
        if radar is not None and "radar" in self._videos:
            self._videos["radar"].write(radar)
        t2 = time.perf_counter()
        self.tracks.write(result)
        if self._mot is not None and len(result.detections):
            d = result.detections
            self._mot[result.index + 1] = Detections(d.xyxy, d.confidence, None, d.tracker_id)
        if self.rerun is not None:
            d = result.detections
            valid = d.data.get("valid", np.zeros(len(d), bool))
            self.rerun.log(
                result.index,
                result.time_s,
                panorama_rgb=pano,
                detections=d,
                labels=labels(d),
                tracks_xy_m=d.data["ground_xy_m"][valid],
                ids=d.tracker_id[valid],
                zones=self.radar_view.zones if self.radar_view else (),
                occupied=result.occupied,
                radar_rgb=radar,
            )
        t3 = time.perf_counter()
        self.timings_s["render"] += t1 - t0
        self.timings_s["encode"] += t2 - t1
        self.timings_s["files"] += t3 - t2

    def close(self) -> dict[str, Path]:
        """Finish every file; returns what was written (name → path)."""
        for video in self._videos.values():
            video.close()
        self.tracks.close()
        written: dict[str, Path] = {}
        o = self.outputs
        if self._mot is not None and o.mot is not None:
            write_mot(o.mot, self._mot)
            written["mot"] = o.mot
            self._mot = None
        if self.rerun is not None:
            self.rerun.close()
            written["rerun"] = self.rerun.path
        for key in ("tracks_csv", "tracks_jsonl", "panorama_mp4", "radar_mp4"):
            path = getattr(o, key)
            if path is not None:
                written[key] = path
        if self.events_path is not None:
            written["events"] = self.events_path
        return written
