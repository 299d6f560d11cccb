"""Replay a recording through the SAR pipeline: frames → projector images, probe readings."""

from __future__ import annotations

import csv
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from thermokit._errors import InvalidInputError, ThermokitIOError
from thermokit.apps.sar._config import SarConfig
from thermokit.camera import load_transform
from thermokit.io import ImageFrame, Recording
from thermokit.sar import (
    ColourScale,
    Probe,
    ProbePose,
    ProbeReading,
    SarFrame,
    SarProjection,
    ThermalSync,
    ZmqProbeSource,
    load_setup,
    read_probe_csv,
)


@dataclass
class SarSummary:
    """What a run did.

    Attributes
    ----------
    frames : depth frames projected
    no_thermal : depth frames skipped because no thermal frame was close enough in time
    unreadable : frames the recording could not read (skipped), ``(file, reason)``
    nuc_skipped : thermal frames skipped during a NUC
    blank_fraction : mean share of projector pixels without a surface (black)
    no_temperature_fraction : mean share of projector pixels on a surface without a
        temperature (black: occluded from, or outside, the thermal camera)
    depth_hole_fraction : mean share of depth pixels without data
    latency_s : the configured latency
    mean_abs_offset_s : mean |thermal time used − wanted time| (0 when interpolating)
    projection_hz : frames per second of the projection stage alone
    wall_s : the whole run
    written : output name → path
    probe : ``(depth time, probe pose, reading)`` per frame with a probe pose
    """

    frames: int = 0
    no_thermal: int = 0
    unreadable: list[tuple[str, str]] = field(default_factory=list)
    nuc_skipped: int = 0
    blank_fraction: float = 0.0
    no_temperature_fraction: float = 0.0
    depth_hole_fraction: float = 0.0
    latency_s: float = 0.0
    mean_abs_offset_s: float = 0.0
    projection_hz: float = 0.0
    wall_s: float = 0.0
    written: dict[str, Path] = field(default_factory=dict)
    probe: list[tuple[float, ProbePose, ProbeReading]] = field(default_factory=list)


class SarRun:
    """A prepared run (configuration checked, files read, stages built).

    Parameters
    ----------
    cfg : the configuration.
    display_factory : builds the projector window from ``(resolution_wh, display)``
        (default: :class:`thermokit.apps.sar.FullscreenDisplay`; tests inject their own).
    """

    def __init__(self, cfg: SarConfig, display_factory: Callable[..., Any] | None = None) -> None:
        self.cfg = cfg
        c = cfg.calibration
        self.setup = load_setup(rig=c.rig, depth=c.depth, thermal=c.thermal, projector=c.projector,
                                thermal_from_depth=c.thermal_from_depth,
                                projector_from_depth=c.projector_from_depth,
                                ids=(c.depth_id, c.thermal_id, c.projector_id))  # fmt: skip
        self.rec = Recording.open(cfg.recording)
        for cid, kind in ((cfg.thermal_camera, "thermal"), (cfg.depth_camera, "depth")):
            if cid not in self.rec.camera_ids:
                raise ThermokitIOError(
                    f"recording {cfg.recording} has no camera {cid!r} (cameras: "
                    f"{', '.join(self.rec.camera_ids)}): set cameras.{kind}"
                )
            if self.rec.kind(cid) != kind:
                raise ThermokitIOError(
                    f"camera {cid!r} of {cfg.recording} is a {self.rec.kind(cid)} camera, not "
                    f"{kind}: set cameras.{kind} to the {kind} camera's id"
                )
        p = cfg.projection
        self.projection = SarProjection(
            self.setup, ColourScale(cfg.colour_low_c, cfg.colour_high_c),
            min_depth_m=p.min_depth_m, max_depth_m=p.max_depth_m,
            occlusion_abs_m=p.occlusion_abs_m, occlusion_rel=p.occlusion_rel,
            discontinuity_rel=p.discontinuity_rel, max_triangle_px=p.max_triangle_px,
            backend=p.backend, projector_resolution_wh=p.projector_resolution_wh, splat=p.splat,
        )  # fmt: skip
        self.sync_cfg = cfg.sync
        self.probe: Probe | None = None
        self.probe_poses: list[ProbePose] = []
        self.zmq: ZmqProbeSource | None = None
        if cfg.probe is not None:
            pr = cfg.probe
            tracker = None
            if pr.depth_from_tracker is not None:
                tracker = load_transform(pr.depth_from_tracker, "depth_from_tracker")
            self.probe = Probe(self.setup.depth, self.setup.projector,
                               self.setup.projector_from_depth, tolerance_m=pr.tolerance_m,
                               radius_m=pr.radius_m, depth_from_tracker=tracker)  # fmt: skip
            if pr.csv is not None:
                self.probe_poses = read_probe_csv(pr.csv)
            if pr.zmq is not None:
                self.zmq = ZmqProbeSource(pr.zmq, pr.topic)
        self._display_factory = display_factory
        self.expected_frames = self._count_depth_frames()

    def _count_depth_frames(self) -> int:
        """Depth frames listed in the recording's ``frames.csv`` (for progress bars)."""
        try:
            with (self.cfg.recording / "frames.csv").open(newline="", encoding="utf-8") as f:
                return sum(1 for row in csv.DictReader(f)
                           if row.get("camera_id") == self.cfg.depth_camera)  # fmt: skip
        except OSError:
            return 0

    def set_probe_poses(self, poses: list[ProbePose]) -> None:
        """Replace the probe poses (e.g. ``thermokit sar probe --probe poses.csv``)."""
        if self.probe is None:
            self.probe = Probe(self.setup.depth, self.setup.projector,
                               self.setup.projector_from_depth)  # fmt: skip
        self.probe_poses = sorted(poses, key=lambda p: p.time_s)

    def _pose_at(self, t: float, max_age_s: float) -> ProbePose | None:
        """The newest CSV pose at or before ``t`` and not older than ``max_age_s``."""
        times = [p.time_s for p in self.probe_poses]
        k = int(np.searchsorted(times, t, side="right")) - 1
        if k < 0 or t - times[k] > max_age_s:
            return None
        return self.probe_poses[k]

    def frames(
        self, max_frames: int | None = None, summary: SarSummary | None = None
    ) -> Iterator[tuple[ImageFrame, SarFrame]]:
        """Projected frames in depth-time order (``summary`` collects the counts)."""
        s = summary if summary is not None else SarSummary()
        sc = self.sync_cfg
        sync = ThermalSync(sc.latency_s, sc.mode, sc.max_gap_s)
        s.latency_s = sc.latency_s
        thermal = self.rec.images(self.cfg.thermal_camera)
        pending: ImageFrame | None = next(thermal, None)
        offsets: list[float] = []
        proj_s = 0.0
        sums = np.zeros(3)
        for depth in self.rec.images(self.cfg.depth_camera):
            if max_frames is not None and s.frames >= max_frames:
                break
            horizon = sync.target(depth.timestamp_s) + sc.max_gap_s
            while pending is not None and pending.timestamp_s <= horizon:
                sync.add(pending.timestamp_s, pending.image, pending.nuc)
                pending = next(thermal, None)
            match = sync.at(depth.timestamp_s)
            if match is None:
                s.no_thermal += 1
                continue
            offsets.append(abs(match.offset_s))
            t0 = time.perf_counter()
            out = self.projection(depth.image, match.image_c)
            proj_s += time.perf_counter() - t0
            st = out.stats
            n_proj = out.image_rgb.shape[0] * out.image_rgb.shape[1]
            sums += (st.blank_pixels / n_proj, st.no_temperature_pixels / n_proj,
                     st.depth_holes / depth.image.size)  # fmt: skip
            s.frames += 1
            yield depth, out
        s.nuc_skipped = sync.skipped_nuc
        s.unreadable = list(self.rec.skipped)
        if s.frames:
            s.blank_fraction, s.no_temperature_fraction, s.depth_hole_fraction = (
                float(v) for v in sums / s.frames
            )
            s.mean_abs_offset_s = float(np.mean(offsets))
            s.projection_hz = s.frames / max(proj_s, 1e-9)

    def run(
        self, max_frames: int | None = None, progress: Callable[[SarFrame], None] | None = None
    ) -> SarSummary:
        """Replay the recording: write / show every projected frame, read the probe."""
        cfg = self.cfg
        s = SarSummary()
        start = time.perf_counter()
        out = cfg.output
        if out.folder is not None:
            out.folder.mkdir(parents=True, exist_ok=True)
        writer = None
        display = None
        probe_rows: list[list[Any]] = []
        w, h = self.setup.projector.resolution_wh
        try:
            if out.mp4 is not None:
                out.mp4.parent.mkdir(parents=True, exist_ok=True)
                writer = cv2.VideoWriter(str(out.mp4), cv2.VideoWriter.fourcc(*"mp4v"), out.fps,
                                         (w, h))  # fmt: skip
                if not writer.isOpened():
                    raise ThermokitIOError(f"cannot write the video {out.mp4} (OpenCV VideoWriter)")
            if cfg.display.enabled:
                factory = self._display_factory
                if factory is None:
                    from thermokit.apps.sar._display import FullscreenDisplay

                    factory = FullscreenDisplay
                display = factory((w, h), cfg.display.display)
            for depth, frame in self.frames(max_frames, s):
                image = frame.image_rgb
                pose = self._next_pose(depth.timestamp_s)
                if pose is not None and self.probe is not None:
                    reading = self.probe.read(frame, pose.point)
                    image = self.probe.highlight(image, reading)
                    s.probe.append((depth.timestamp_s, pose, reading))
                    probe_rows.append(
                        [
                            depth.timestamp_s,
                            pose.time_s,
                            *pose.point,
                            int(reading.found),
                            reading.temperature_c,
                            reading.spread_c,
                            reading.n_points,
                            reading.message,
                        ]
                    )
                if out.png and out.folder is not None:
                    path = out.folder / f"sar_{depth.frame_index:06d}.png"
                    if not cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
                        raise ThermokitIOError(f"cannot write {path}")
                if writer is not None:
                    writer.write(cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
                if display is not None and not display.show(image):
                    break
                if progress is not None:
                    progress(frame)
        finally:
            if writer is not None:
                writer.release()
            if display is not None:
                display.close()
            if self.zmq is not None:
                self.zmq.close()
        if out.png and out.folder is not None:
            s.written["png frames"] = out.folder
        if out.mp4 is not None:
            s.written["mp4"] = out.mp4
        if probe_rows and out.folder is not None:
            path = out.folder / "probe.csv"
            with path.open("w", newline="", encoding="utf-8") as f:
                wr = csv.writer(f)
                wr.writerow(["depth_time_s", "pose_time_s", "x_m", "y_m", "z_m", "found",
                             "temperature_c", "spread_c", "n_points", "message"])  # fmt: skip
                wr.writerows(probe_rows)
            s.written["probe readings"] = path
        s.wall_s = time.perf_counter() - start
        return s

    def _next_pose(self, t: float) -> ProbePose | None:
        max_age = self.cfg.probe.max_age_s if self.cfg.probe is not None else 0.2
        pose = self.zmq.poll(0) if self.zmq is not None else None
        if pose is not None:
            self._zmq_last = pose
            return pose
        if self.probe_poses:
            return self._pose_at(t, max_age)
        return getattr(self, "_zmq_last", None)

    def probe_readings(self, poses: list[ProbePose]) -> list[tuple[ProbePose, float, ProbeReading]]:
        """For each pose: the depth frame nearest in time, projected, and the reading there.

        Returns ``(pose, depth time, reading)``; frames are projected once each.
        """
        if not poses:
            raise InvalidInputError("no probe poses: the pose file holds no rows")
        self.set_probe_poses(poses)
        assert self.probe is not None
        times = np.array([p.time_s for p in self.probe_poses])
        out: list[tuple[ProbePose, float, ProbeReading]] = []
        frames = list(self.frames())
        if not frames:
            raise ThermokitIOError(f"recording {self.cfg.recording} gave no projectable frame")
        depth_t = np.array([d.timestamp_s for d, _ in frames])
        for pose, t in zip(self.probe_poses, times, strict=True):
            k = int(np.argmin(np.abs(depth_t - t)))
            out.append((pose, float(depth_t[k]), self.probe.read(frames[k][1], pose.point)))
        return out
