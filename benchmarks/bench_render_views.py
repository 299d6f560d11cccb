"""Claim: the PanoTherm views sustain >= 60 frame sets/s on one core.

Per frame set: ``render_radar`` (8 tracks with trails, 4 default zones, one blind sector) +
``render_panorama`` (8 labelled boxes, one wrapping the seam, an invalid sector, on a
1440x240 ironbow panorama) + writing both to mp4v videos. Baseline in the same run: the same
radar drawn with matplotlib (Agg, artists updated in place, one ``canvas.draw`` per frame),
with the same panorama overlay and video writing.

Method: pinned to one core (``sched_setaffinity``, ``cv2.setNumThreads(1)``), one warm-up
run, then ``--runs`` (>= 5) runs of ``--frames`` frame sets each; the median per-set time is
reported. Run: ``python -m benchmarks.bench_render_views``. Writes
``benchmarks/results/bench_render_views.json``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.patches import Circle, Polygon, Rectangle

from benchmarks._common import write_result
from thermokit.apps.panotherm import default_zones
from thermokit.detect import Detections
from thermokit.thermal import colorize
from thermokit.vehicle import DEFAULT_VEHICLE
from thermokit.viz import VideoWriter, render_panorama, render_radar

PANO_WH = (1440, 240)
RADAR_PX = 640
N_TRACKS = 8
TRAIL = 30


def pin_to_one_core() -> str:
    cv2.setNumThreads(1)
    if hasattr(os, "sched_setaffinity"):
        core = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {core})
        return f"pinned to core {core}"
    return "not pinned (no sched_setaffinity)"


class Scene:
    """Deterministic moving tracks around the car and a fixed panorama."""

    def __init__(self, rng: np.random.Generator) -> None:
        w, h = PANO_WH
        temp = (12.0 + rng.normal(0.0, 0.6, (h, w))).astype(np.float32)
        for u in rng.integers(0, w, 10):
            temp[110:200, u : u + 14] = 33.0
        self.pano_rgb = colorize(temp)
        self.invalid = np.zeros((h, w), bool)
        self.invalid[:, 700:760] = True
        self.zones = default_zones(DEFAULT_VEHICLE.length_m, DEFAULT_VEHICLE.width_m)
        self.radius_m = rng.uniform(3.0, 18.0, N_TRACKS)
        self.phase = rng.uniform(0.0, 2 * np.pi, N_TRACKS)
        self.speed = rng.uniform(0.2, 0.8, N_TRACKS) * rng.choice([-1, 1], N_TRACKS)
        self.ids = np.arange(1, N_TRACKS + 1)
        self.history: list[np.ndarray] = []

    def at(self, k: int) -> tuple[np.ndarray, dict[int, np.ndarray], Detections]:
        angle = self.phase + self.speed * k / 27.0
        xy = np.stack([self.radius_m * np.cos(angle), self.radius_m * np.sin(angle)], axis=1)
        self.history = [*self.history[-(TRAIL - 1) :], xy]
        trails = {int(t): np.array([h[i] for h in self.history]) for i, t in enumerate(self.ids)}
        w = PANO_WH[0]
        u = np.mod(np.pi - angle, 2 * np.pi) * w / (2 * np.pi)
        u[0] = w - 8.0  # one box always straddles the seam
        half = 600.0 / self.radius_m
        xyxy = np.stack([u - half / 2, 200 - 3 * half, u + half / 2, np.full_like(u, 200)], axis=1)
        xyxy[:, 1] = np.maximum(xyxy[:, 1], 5.0)
        dets = Detections(
            xyxy.astype(np.float32),
            tracker_id=self.ids,
            data={"distance_m": np.hypot(xy[:, 0], xy[:, 1])},
        )
        return xy, trails, dets


def opencv_radar(scene: Scene, xy: np.ndarray, trails: dict[int, np.ndarray]) -> np.ndarray:
    occupied = {z.name for z in scene.zones if z.contains(xy).any()}
    return render_radar(
        xy,
        scene.ids,
        scene.zones,
        occupied,
        blind_sectors=[(np.radians(-135.0), np.radians(-45.0))],
        trails=trails,
        size_px=RADAR_PX,
        title="PanoTherm",
    )


class MatplotlibRadar:
    """The baseline: the same content with matplotlib artists, updated in place."""

    def __init__(self, scene: Scene) -> None:
        dpi = 100
        self.fig = plt.figure(figsize=(RADAR_PX / dpi, RADAR_PX / dpi), dpi=dpi)
        ax = self.fig.add_axes((0, 0, 1, 1))
        ax.set_xlim(-22, 22)
        ax.set_ylim(-22, 22)
        ax.set_aspect("equal")
        ax.axis("off")
        self.fig.patch.set_facecolor("#0e121a")
        for r in (5, 10, 15, 20):
            ax.add_patch(Circle((0, 0), r, fill=False, color="#3a465a"))
            ax.text(r * 0.57, r * 0.82, f"{r} m", color="#96a2b6", fontsize=8)
        length, width = DEFAULT_VEHICLE.length_m, DEFAULT_VEHICLE.width_m
        ax.add_patch(Rectangle((-width / 2, -length / 2), width, length,
                               facecolor="#3e4452", edgecolor="white"))  # fmt: skip
        # plot axes: horizontal = -y (left is left), vertical = x (forward is up)
        self.zone_patches = []
        for z in scene.zones:
            poly = np.stack([-z.polygon_xy_m[:, 1], z.polygon_xy_m[:, 0]], axis=1)
            p = Polygon(poly, closed=True, facecolor="none", edgecolor="#ffbe00")
            ax.add_patch(p)
            self.zone_patches.append(p)
        wedge = np.radians(np.linspace(-135, -45, 30))
        sector = np.vstack([[0, 0], np.stack([-20 * np.sin(wedge), 20 * np.cos(wedge)], axis=1)])
        ax.add_patch(Polygon(sector, closed=True, facecolor="#5f5f64", alpha=0.6, hatch="//"))
        self.trails = [ax.plot([], [], lw=2)[0] for _ in range(N_TRACKS)]
        self.dots = ax.scatter(np.zeros(N_TRACKS), np.zeros(N_TRACKS), s=60, c="#00ebff")
        self.labels = [ax.text(0, 0, "", color="#00ebff", fontsize=8) for _ in range(N_TRACKS)]
        self.scene = scene

    def __call__(self, xy: np.ndarray, trails: dict[int, np.ndarray]) -> np.ndarray:
        for patch, zone in zip(self.zone_patches, self.scene.zones, strict=True):
            patch.set_facecolor("#ff3c28" if zone.contains(xy).any() else "none")
        plot_xy = np.stack([-xy[:, 1], xy[:, 0]], axis=1)
        self.dots.set_offsets(plot_xy)
        for k, tid in enumerate(self.scene.ids):
            trail = trails[int(tid)]
            self.trails[k].set_data(-trail[:, 1], trail[:, 0])
            self.labels[k].set_position((plot_xy[k, 0] + 0.6, plot_xy[k, 1]))
            self.labels[k].set_text(f"#{tid} {np.hypot(*xy[k]):.1f} m")
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[:, :, :3].copy()


def run_once(
    radar: Callable[[np.ndarray, dict[int, np.ndarray]], np.ndarray],
    scene: Scene,
    frames: int,
    folder: Path,
) -> float:
    """Median-free single run: seconds per frame set over ``frames`` sets."""
    scene.history = []
    with (
        VideoWriter(folder / "pano.mp4", 27.0) as pano_video,
        VideoWriter(folder / "radar.mp4", 27.0) as radar_video,
    ):
        start = time.perf_counter()
        for k in range(frames):
            xy, trails, dets = scene.at(k)
            radar_video.write(radar(xy, trails))
            pano_video.write(render_panorama(scene.pano_rgb, dets, invalid_mask=scene.invalid))
        return (time.perf_counter() - start) / frames


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    runs = max(5, args.runs)
    pinned = pin_to_one_core()
    scene = Scene(np.random.default_rng(7))
    mpl = MatplotlibRadar(scene)
    candidates = {
        "opencv": lambda xy, trails: opencv_radar(scene, xy, trails),
        "matplotlib_baseline": mpl,
    }
    results: dict[str, dict[str, float | list[float]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, radar in candidates.items():
            run_once(radar, scene, 10, Path(tmp))  # warm-up (caches, codec start-up)
            times = [run_once(radar, scene, args.frames, Path(tmp)) for _ in range(runs)]
            median = statistics.median(times)
            results[name] = {
                "median_ms_per_set": 1e3 * median,
                "sets_per_s": 1.0 / median,
                "runs_ms_per_set": [1e3 * t for t in times],
            }
        # the parts of the OpenCV pipeline, for the record (median of the same number of runs)
        parts: dict[str, float] = {}
        xy, trails, dets = scene.at(0)
        for part, fn in {
            "radar": lambda: opencv_radar(scene, xy, trails),
            "panorama_overlay": lambda: render_panorama(
                scene.pano_rgb, dets, invalid_mask=scene.invalid
            ),
            "colorize_panorama (not in the loop)": lambda: colorize(
                np.zeros(PANO_WH[::-1], np.float32)
            ),
        }.items():
            fn()
            per_run = []
            for _ in range(runs):
                start = time.perf_counter()
                for _ in range(50):
                    fn()
                per_run.append((time.perf_counter() - start) / 50)
            parts[part] = 1e3 * statistics.median(per_run)
    ratio = (
        results["matplotlib_baseline"]["median_ms_per_set"] / results["opencv"]["median_ms_per_set"]
    )
    met = results["opencv"]["sets_per_s"] >= 60.0
    print(f"machine: {os.cpu_count()} cores, 1 used ({pinned})")
    for name, r in results.items():
        print(f"{name:>20}: {r['median_ms_per_set']:6.2f} ms/set = {r['sets_per_s']:6.1f} sets/s")
    for part, ms in parts.items():
        print(f"{'':>20}  {part}: {ms:.2f} ms")
    print(f"speed-up vs matplotlib: {ratio:.1f}x; claim (>= 60 sets/s on one core) met: {met}")
    write_result(
        "bench_render_views",
        {
            "claim": "radar + panorama overlay + 2 video writes >= 60 frame sets/s on one core",
            "cores_used": 1,
            "affinity": pinned,
            "setup": {
                "panorama_wh": PANO_WH,
                "radar_px": RADAR_PX,
                "tracks": N_TRACKS,
                "trail_points": TRAIL,
                "frames_per_run": args.frames,
                "runs": runs,
                "baseline": "same radar in matplotlib (Agg), same overlay and video writing",
            },
            "results": results,
            "opencv_parts_ms": parts,
            "speedup_vs_matplotlib": ratio,
            "claim_met": met,
        },
    )


if __name__ == "__main__":
    main()
