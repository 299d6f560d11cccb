"""Cost of the ``room`` scenario (issue 21 item 1): the default 20 s run in about 2 min per core.

Two parts, baselines in the same run:

1. **per camera** (median of 5 runs over frames spread along the route, after a warm-up):
   the depth frame (trace + hit geometry + Kinect noise), the colour frame (trace + hit
   geometry + albedo + lighting) and the thermal frame (render without sub-pixel
   anti-aliasing, 0.7 px blur) against the baseline of the other scenarios' renderer
   (``Renderer(camera)`` defaults: 2 × 2 anti-aliasing at edges, 0.5 px PSF) on the same
   thermal views;
2. **pipeline** (``room_frames`` in one process: render + sensors, no disk) over the first
   ``--seconds`` of the route: camera frames per wall second and per CPU second
   (``time.process_time``, robust to other load), and the CPU seconds the default 20 s run
   (1701 frames) needs at that rate.

Run: ``python -m benchmarks.bench_room_sim [--seconds 1.0]``; writes
``benchmarks/results/bench_room_sim.json``. The load average is recorded.
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

from benchmarks._common import median_time_s, write_result
from thermokit.sim import Renderer, build_room_scenario, room_frames
from thermokit.sim._room_run import make_room_renderers, render_depth, render_rgb, render_thermal


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.0, help="pipeline part: route seconds")
    args = parser.parse_args()
    sc = build_room_scenario(seed=0, duration_s=20.0)
    renderers = make_room_renderers(sc)
    baseline = Renderer(sc.rig.cameras["thermal"])  # type: ignore[arg-type]
    picks = {cid: sc.schedules[cid][:: max(1, len(sc.schedules[cid]) // 6)][:6]
             for cid in ("depth", "rgb", "thermal")}  # fmt: skip
    fns = {
        "depth": lambda: [render_depth(sc, renderers["depth"], t) for t in picks["depth"]],
        "rgb": lambda: [render_rgb(sc, renderers["rgb"], t) for t in picks["rgb"]],
        "thermal": lambda: [render_thermal(sc, renderers["thermal"], t) for t in picks["thermal"]],
        "thermal_baseline_renderer": lambda: [
            baseline.render(sc.room.scene, sc.site_from_cam("thermal", t.capture_s), t.capture_s)
            for t in picks["thermal"]
        ],
    }
    per_frame_ms = {k: 1000 * median_time_s(fn, runs=5, warmup=1) / 6 for k, fn in fns.items()}
    for k, v in per_frame_ms.items():
        print(f"{k:28s} {v:7.1f} ms/frame")
    ratio = per_frame_ms["thermal_baseline_renderer"] / per_frame_ms["thermal"]
    print(f"thermal: baseline renderer / room thermal render = {ratio:.2f}x")

    short = build_room_scenario(seed=0, duration_s=args.seconds)
    list(room_frames(build_room_scenario(seed=0, duration_s=0.05)))  # compile / warm up
    wall0, cpu0 = time.perf_counter(), time.process_time()
    n = sum(1 for _ in room_frames(short, workers=1))
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    default_frames = sc.frame_count()
    result: dict[str, Any] = {
        "load_average": os.getloadavg(),
        "per_frame_ms": per_frame_ms,
        "thermal_speedup_vs_default_renderer": ratio,
        "pipeline": {
            "route_seconds": args.seconds,
            "frames": n,
            "frames_per_wall_s": n / wall,
            "frames_per_cpu_s": n / cpu,
            "default_run_frames": default_frames,
            "default_run_cpu_s_estimate": default_frames / (n / cpu),
        },
    }
    print(
        f"pipeline: {n} frames, {n / wall:.1f} frames/s wall, {n / cpu:.1f} frames/s CPU; "
        f"default 20 s run ({default_frames} frames) ≈ {default_frames * cpu / n:.0f} CPU s"
    )
    write_result("bench_room_sim", result)


if __name__ == "__main__":
    main()
