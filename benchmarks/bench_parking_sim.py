"""Claim (issue #19 item 1): the parking test bed renders its three cameras fast enough.

Target: ``thermokit sim parking --duration 30`` (300 triggers, the three cameras each) within
a few minutes on this machine's 2 cores at the default colour scale. Measured per camera
and frame, in one process, at colour scales 1 (the full 6 MP camera), 0.5 (the default) and
0.125 (tests), against the thermal camera alone (the baseline: what the thermal-only
scenario renders per frame) in the same run; the 30 s estimate is
``300 · Σ cameras / 2 render processes``, and the sensors' per-frame cost (in the main
process) is measured too.

    python -m benchmarks.bench_parking_sim [--frames 6] [--scales 1 0.5 0.125]
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from benchmarks._common import write_result
from thermokit.sim import build_parking
from thermokit.sim._parking_light import HdrSensor
from thermokit.sim._parking_run import _make_shadow, _render_trigger, make_parking_renderers
from thermokit.sim._visible import ColorSensor, ColorSensorParams


def per_camera(scale: float, frames: int, lighting: str) -> dict[str, Any]:
    sc = build_parking(0, 30.0, color_scale=scale, lighting=lighting)
    renderers = make_parking_renderers(sc.cameras)
    shadow = _make_shadow(sc)
    schedule = sc.schedule[:: max(1, len(sc.schedule) // frames)][:frames]
    _render_trigger(sc, renderers, shadow, schedule[0])  # warm-up (compile, caches)
    seconds: dict[str, list[float]] = {}
    sensors: list[float] = []
    hdr = HdrSensor(np.random.default_rng(0))
    color = ColorSensor(np.random.default_rng(1), ColorSensorParams(blur_px=0.7))
    for timing in schedule:
        trig = _render_trigger(sc, renderers, shadow, timing)
        for key, value in trig.seconds.items():
            seconds.setdefault(key, []).append(value)
        t0 = time.perf_counter()
        hdr.capture(trig.hdr)
        color.capture(trig.color)
        sensors.append(time.perf_counter() - t0)
    ms = {k: 1000 * float(np.median(v)) for k, v in seconds.items()}
    trigger_ms = sum(ms.values())
    return {
        "color_wh": list(sc.cameras["color"].resolution_wh),
        "ms_per_frame": ms,
        "visible_sensors_ms": 1000 * float(np.median(sensors)),
        "trigger_ms": trigger_ms,
        "trigger_vs_thermal_alone": trigger_ms / ms["thermal"],
        "estimate_30s_on_2_processes_s": 300 * trigger_ms / 1000 / 2,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=6)
    parser.add_argument("--scales", type=float, nargs="+", default=[1.0, 0.5, 0.125])
    parser.add_argument("--lighting", default="sun")
    args = parser.parse_args()
    result: dict[str, Any] = {"target_30s_recording_s": 300.0, "lighting": args.lighting,
                              "frames": args.frames, "scales": {}}  # fmt: skip
    for scale in args.scales:
        row = per_camera(scale, args.frames, args.lighting)
        result["scales"][str(scale)] = row
        ms = row["ms_per_frame"]
        print(f"colour scale {scale} ({row['color_wh'][0]}x{row['color_wh'][1]}): "
              + ", ".join(f"{k} {v:.0f} ms" for k, v in ms.items())
              + f"; trigger {row['trigger_ms']:.0f} ms = x{row['trigger_vs_thermal_alone']:.1f}"
              f" the thermal camera alone; 30 s on 2 processes ~ "
              f"{row['estimate_30s_on_2_processes_s']:.0f} s", flush=True)  # fmt: skip
    write_result("bench_parking_sim", result)


if __name__ == "__main__":
    main()
