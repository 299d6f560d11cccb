"""PanoTherm pictures: the annotated panorama, the radar, their videos and the Rerun log.

The app (:mod:`thermokit.apps.panotherm`) decides *what* a run writes and never draws; the
interface layer injects :class:`PanoThermPictures` into
:class:`~thermokit.apps.panotherm.RunOutputs` (``thermokit run`` and ``thermokit demo`` do),
so the layers keep pointing down (docs/architecture.md: interfaces → apps → capabilities → core).

- :class:`PanoramaView` / :class:`RadarView` — render stages (``render(result) -> RGB``);
- :class:`PanoThermPictures` — both views feeding the MP4 files and / or a Rerun recording,
  one :class:`~thermokit.apps.panotherm.PipelineResult` at a time.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from thermokit.detect import Detections
from thermokit.thermal import agc as agc_u8
from thermokit.thermal import apply_palette, auto_range
from thermokit.vehicle import VehicleShape
from thermokit.viz._panorama import render_panorama
from thermokit.viz._radar import render_radar
from thermokit.viz._rerun import RerunLogger
from thermokit.viz._video import VideoWriter

if TYPE_CHECKING:
    from thermokit.apps.panotherm import OutputsConfig, PipelineResult
    from thermokit.rules import Zone


def track_labels(detections: Detections) -> list[str]:
    """``#id d.d m`` per detection; ``*`` marks a distance from the fallback height.

    The fallback is used when the feet are hidden: the person is assumed 1.7 m tall.
    """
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
        apply_palette(np.zeros((1, 1), np.uint8), palette)  # an unknown palette fails here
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
        rgb = apply_palette(agc_u8(image, "percentile", range_=rng), self.palette)
        invalid = ~pano.valid_mask
        if result.nuc_cameras and pano.source_camera is not None:
            nuc = [pano.camera_ids.index(c) for c in result.nuc_cameras]
            invalid = invalid | np.isin(pano.source_camera, nuc)
        out = render_panorama(rgb, result.detections, track_labels(result.detections), invalid)
        status = f"t = {result.time_s:6.2f} s"
        if result.missing_cameras:
            status += "   no frame: " + ", ".join(result.missing_cameras)
        if result.nuc_cameras:
            status += "   NUC: " + ", ".join(result.nuc_cameras)
        _outlined(out, status, (6, 14))
        return out


def _outlined(image: np.ndarray, text: str, org: tuple[int, int], scale: float = 0.42) -> None:
    """White text with a black outline drawn as offset copies of the thin stroke.

    A thicker Hershey stroke advances its glyphs further and would not line up with the text.
    """
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            if dx or dy:
                cv2.putText(image, text, (org[0] + dx, org[1] + dy), cv2.FONT_HERSHEY_SIMPLEX,
                            scale, (0, 0, 0), 1, cv2.LINE_AA)  # fmt: skip
    cv2.putText(image, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (235, 238, 245), 1, cv2.LINE_AA)


@dataclass
class RadarView:
    """Render stage: tracks around the car seen from above (:func:`render_radar`).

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
        Without filtered tracks: a position this far from the track's previous trail point
        (within half a second) is left out of the trail as an outlier; the track's dot is
        still drawn there. (Filtered tracks have no such jumps.)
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
        """(size_px, size_px, 3) uint8 RGB of one result.

        Tracks are drawn at their filtered position (``data["track_xy_m"]``, with a velocity
        arrow and a trail of past filtered positions) where the pipeline filters them, else
        at the Localizer's per-frame position.
        """
        d = result.detections
        n = len(d)
        filtered = d.data.get("track_xy_m")
        if filtered is not None:
            valid = np.all(np.isfinite(filtered), axis=1)
            xy = filtered[valid]
            vel = d.data.get("track_velocity_mps", np.full((n, 2), np.nan))[valid]
            dist = np.hypot(xy[:, 0], xy[:, 1])
        else:
            valid = d.data.get("valid", np.zeros(n, bool))
            xy = d.data.get("ground_xy_m", np.full((n, 2), np.nan))[valid]
            vel = None
            raw = d.data.get("distance_m")
            dist = None if raw is None else raw[valid]
        ids = d.tracker_id[valid]
        keep = max(2, int(self.trail_s * self.frame_rate_hz))
        self._count += 1
        for tid, p in zip(ids, xy, strict=True):
            trail = self._trails.setdefault(int(tid), deque(maxlen=keep))
            recent = self._count - self._seen.get(int(tid), -keep) <= self.frame_rate_hz / 2
            if (
                filtered is None
                and trail
                and recent
                and np.hypot(*(p - trail[-1])) > self.max_step_m
            ):
                continue  # an outlier (feet hidden by another object): not in the trail
            trail.append(p.copy())
            self._seen[int(tid)] = self._count
        for tid in [t for t, c in self._seen.items() if self._count - c > keep]:
            self._trails.pop(tid, None)
            self._seen.pop(tid, None)
        trails = {t: np.array(q) for t, q in self._trails.items() if len(q) > 1}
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
            distances_m=dist,
            velocities_mps=vel,
            size_px=self.size_px,
            range_m=self.range_m,
            car_length_m=self.vehicle.length_m,
            car_width_m=self.vehicle.width_m,
            sector_origin_xy_m=result.rig_xy_m,
            title=status,
        )


class PanoThermPictures:
    """The picture outputs of a run: panorama and radar MP4 files and a Rerun recording.

    Matches :class:`thermokit.apps.panotherm.PicturesFactory`: pass the class itself as
    ``pictures=`` to :class:`~thermokit.apps.panotherm.RunOutputs`,
    :class:`~thermokit.apps.panotherm.PanoThermRun` or
    :func:`~thermokit.apps.panotherm.demo.run_demo`.

    Parameters
    ----------
    outputs : OutputsConfig
        ``panorama_mp4`` / ``radar_mp4`` (None = off); their folder must exist.
    zones, vehicle : what the radar draws.
    frame_rate_hz : float
        Frame rate of the videos.
    rerun : Path, optional
        Also log every frame set to this Rerun ``.rrd`` file (optional extra ``viz``).

    Attributes
    ----------
    last_panorama, last_radar : (H, W, 3) uint8 RGB or None
        The latest pictures (for stills in a report).
    timings_s : dict[str, float]
        Seconds spent rendering (``render``), encoding video (``encode``) and logging to
        Rerun (``files``).

    Raises
    ------
    ThermokitIOError
        A video or Rerun file cannot be created.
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
        self.rerun = None if rerun is None else RerunLogger(rerun)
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
            for key, path in (
                ("panorama_mp4", outputs.panorama_mp4),
                ("radar_mp4", outputs.radar_mp4),
            )
            if path is not None
        }
        self.timings_s: dict[str, float] = {"render": 0.0, "encode": 0.0, "files": 0.0}
        self.last_panorama: np.ndarray | None = None
        self.last_radar: np.ndarray | None = None

    def write(self, result: PipelineResult) -> None:
        """Render one frame set's result and feed it to every picture output."""
        t0 = time.perf_counter()
        pano = radar = None
        if self.panorama_view is not None:
            pano = self.last_panorama = self.panorama_view.render(result)
        if self.radar_view is not None:
            radar = self.last_radar = self.radar_view.render(result)
        t1 = time.perf_counter()
        if pano is not None and "panorama_mp4" in self._videos:
            self._videos["panorama_mp4"].write(pano)
        if radar is not None and "radar_mp4" in self._videos:
            self._videos["radar_mp4"].write(radar)
        t2 = time.perf_counter()
        if self.rerun is not None:
            d = result.detections
            valid = d.data.get("valid", np.zeros(len(d), bool))
            self.rerun.log(
                result.index,
                result.time_s,
                panorama_rgb=pano,
                detections=d,
                labels=track_labels(d),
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
        written: dict[str, Path] = {}
        for key, video in self._videos.items():
            video.close()
            written[key] = video.path
        if self.rerun is not None:
            self.rerun.close()
            written["rerun"] = self.rerun.path
        return written
