"""PanoTherm pipeline throughput on one core, with and without the videos, against a baseline.

Claims (PanoTherm issue), all in this run, ``cv2.setNumThreads(1)``, one process:

- full pipeline — stitch (counts → °C per camera, precomputed tables), hot-spot detection,
  localisation, ByteTrack across the seam, zone monitor — no rendering: ≥ 200 frame sets/s
  (the cameras deliver 27 Hz);
- the same plus the panorama and radar views rendered and encoded to two MP4 files:
  ≥ 60 frame sets/s;
- baseline in the same run: a naive per-frame pipeline — every frame set stitched with
  OpenCV's stitching module (``cv2.PyRotationWarper('cylindrical')`` of each undistorted
  8-bit AGC frame and of its mask, ``cv2.detail_FeatherBlender``; ``bench_pano``'s
  ``OpenCvStitching``), then the same detector (8-bit mode), localiser, tracker and zones.

Frame sets are pre-rendered (a 4 s simulated ``blindspot`` recording, seed 1, read into
memory) so that only the pipeline is timed. Method: warm-up, 7 runs over all frame sets with
a fresh pipeline (tables built before timing), median. Writes
``benchmarks/results/bench_pipeline.json``.

Run: ``python -m benchmarks.bench_pipeline``
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np

from benchmarks._common import median_time_s, write_result
from benchmarks.bench_pano import OpenCvStitching
from thermokit.apps.panotherm import PanoThermPipeline
from thermokit.detect import HotSpotDetector
from thermokit.io import Recording
from thermokit.sim import simulate
from thermokit.sources import OfflineSynchronizer, recording_sources
from thermokit.thermal import FrameInfo, FrameSet, agc
from thermokit.track import BYTETRACK_REFERENCE, ByteTrack
from thermokit.viz import PanoramaView, RadarView, VideoWriter

TARGET_STAGES_PER_S = 200.0
TARGET_WITH_VIDEO_PER_S = 60.0


def frame_sets(folder: Path) -> list[FrameSet]:
    sync = OfflineSynchronizer(recording_sources(folder), rate_hz=27.0, tolerance_s=0.6 / 27)
    return [fs for fs in sync if not fs.missing()]


class NaivePipeline:
    """The baseline (see the module docstring): OpenCV's stitcher every frame set."""

    def __init__(self, reference: PanoThermPipeline) -> None:
        self.module = OpenCvStitching(
            reference.rig, reference.stitcher, warp_masks=True, undistort=True
        )
        self.detector = HotSpotDetector(wrap=True, blob=reference.detector.blob)
        self.tracker = ByteTrack(
            wrap_width=reference.camera.width, frame_rate=27.0, **BYTETRACK_REFERENCE
        )
        self.localizer = reference.localizer
        self.zones = reference.zone_monitor
        self.mask = reference.ground_mask

    def process(self, frame_set: FrameSet) -> int:
        frames8 = {c: agc(f.celsius(), "percentile") for c, f in frame_set.frames.items()}
        pano8 = self.module.compose(frames8)
        dets = self.localizer.update(self.detector(pano8, self.mask))
        tracked = self.tracker.update(dets)
        self.zones.update(tracked, FrameInfo(frame_set.index, frame_set.timestamp_s))
        return len(tracked)


def main() -> None:
    cv2.setNumThreads(1)
    with tempfile.TemporaryDirectory() as tmp:
        rec = simulate("blindspot", Path(tmp) / "rec", seed=1, duration_s=4.0)
        truth = Recording.open(rec.folder).groundtruth
        sets = frame_sets(rec.folder)
        rig, registration = truth.rig, truth.registration
        n = len(sets)
        print(f"{n} frame sets pre-rendered")

        def make() -> PanoThermPipeline:
            return PanoThermPipeline(rig=rig, vehicle_from_rig=registration)

        reference = make()
        print(f"panorama {reference.camera.resolution_wh}, {reference}")
        pipes: list[PanoThermPipeline] = []

        def stages() -> None:
            pipe = pipes.pop()
            for fs in sets:
                pipe.process(fs)

        def timed_stages() -> float:
            pipes.extend(make() for _ in range(10))  # fresh trackers; tables built untimed
            t = median_time_s(stages, runs=7, warmup=1)
            pipes.clear()
            return t

        t_stages = timed_stages()
        probe = make()
        for fs in sets:
            probe.process(fs)
        per_stage = probe.stats().stage_ms()

        videos = Path(tmp) / "videos"
        videos.mkdir()
        views: list[tuple[PanoThermPipeline, PanoramaView, RadarView]] = []

        def with_video() -> None:
            pipe, pano_view, radar_view = views.pop()
            with (
                VideoWriter(videos / "pano.mp4", 27.0) as pv,
                VideoWriter(videos / "radar.mp4", 27.0) as rv,
            ):
                for fs in sets:
                    result = pipe.process(fs)
                    pv.write(pano_view.render(result))
                    rv.write(radar_view.render(result))

        for _ in range(10):
            p = make()
            views.append((p, PanoramaView(), RadarView(p.zone_monitor.zones, p.vehicle)))
        t_video = median_time_s(with_video, runs=7, warmup=1)

        naive: list[NaivePipeline] = []

        def baseline() -> None:
            pipe = naive.pop()
            for fs in sets:
                pipe.process(fs)

        for _ in range(8):
            naive.append(NaivePipeline(make()))
        t_naive = median_time_s(baseline, runs=5, warmup=1)

    rates = {
        "ours_stages_sets_per_s": n / t_stages,
        "ours_with_video_sets_per_s": n / t_video,
        "naive_opencv_stitching_sets_per_s": n / t_naive,
    }
    rates["speedup_stages_vs_naive"] = t_naive / t_stages
    for k, v in rates.items():
        print(f"  {k:40s} {v:9.1f}")
    print("  ms per set and stage:", {k: round(v, 3) for k, v in per_stage.items()})
    payload = {
        "frame_sets": n,
        "panorama_wh": list(reference.camera.resolution_wh),
        "opencv_threads": 1,
        "processes": 1,
        "rates": rates,
        "stage_ms": per_stage,
        "render_and_encode_ms": 1e3 * (t_video - t_stages) / n,
        "targets": {
            "stages_sets_per_s": TARGET_STAGES_PER_S,
            "with_video_sets_per_s": TARGET_WITH_VIDEO_PER_S,
        },
        "targets_met": {
            "stages": bool(rates["ours_stages_sets_per_s"] >= TARGET_STAGES_PER_S),
            "with_video": bool(rates["ours_with_video_sets_per_s"] >= TARGET_WITH_VIDEO_PER_S),
        },
        "baseline": "naive per-frame pipeline: OpenCV stitching module (PyRotationWarper "
        "cylindrical + FeatherBlender, undistorted 8-bit AGC frames, masks warped per frame) "
        "then the same detector (8-bit mode), Localizer, ByteTrack and ZoneMonitor",
        "method": "pre-rendered frame sets in memory; warm-up, 7 runs (baseline 5) over all "
        "sets with a fresh pipeline each run, median",
        "frames": "simulated blindspot, seed 1, 4 s (parked 1.6 s, then driving)",
    }
    assert np.isfinite(list(rates.values())).all()
    write_result("bench_pipeline", payload)


if __name__ == "__main__":
    main()
