"""Per-frame SAR projection speed: 640×480 depth → 1920×1200 projector, one core.

The compiled pipeline (``SarProjection(backend="numba")``) against the straightforward numpy
formulation of the same steps (``backend="numpy"``) in the same run, on a frame of the
simulated workcell (true calibration). Target (issue #22): ≥ 60 Hz on one core (the paper:
~13 Hz). Both wall time and process CPU time are reported: the machine is shared, so the CPU
time is the better estimate of what one free core does; the ratio is the stable figure.

    python -m benchmarks.bench_sar_projection
"""

from __future__ import annotations

import os
import statistics
import time

import numpy as np

from benchmarks._common import write_result
from thermokit.sar import ColourScale, SarProjection, SarSetup
from thermokit.sim import Workcell


def _times(fn, runs: int, warmup: int = 1) -> tuple[float, float]:
    for _ in range(warmup):
        fn()
    wall, cpu = [], []
    for _ in range(max(runs, 5)):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu)


def main() -> None:
    cell = Workcell(seed=0, rgb_scale=0.1)
    setup = SarSetup.from_rig(cell.rig)
    depth = cell.depth_m(1.0)
    thermal = cell.thermal_c(1.0)
    load0 = os.getloadavg()[0]
    res: dict[str, object] = {
        "depth_wh": list(setup.depth.resolution_wh),
        "projector_wh": list(setup.projector.resolution_wh),
        "target_hz": 60.0, "paper_hz": 13.0,
    }  # fmt: skip
    print(f"SAR projection 640×480 → 1920×1200, one core, {os.cpu_count()} cores, load average "
          f"{load0:.1f}")  # fmt: skip
    for splat in ("mesh", "square"):
        fast = SarProjection(setup, ColourScale(15, 45), backend="numba", splat=splat)
        slow = SarProjection(setup, ColourScale(15, 45), backend="numpy", splat=splat)
        a, b = fast(depth, thermal), slow(depth, thermal)
        both = np.isfinite(a.temperature_c) & np.isfinite(b.temperature_c)
        agree = float(np.abs(a.temperature_c[both] - b.temperature_c[both]).max())
        fast_wall, fast_cpu = _times(lambda f=fast: f(depth, thermal), runs=21, warmup=3)
        slow_wall, slow_cpu = _times(lambda f=slow: f(depth, thermal), runs=5)
        res[splat] = {
            "drawn": a.stats.triangles,
            "numba_ms_wall": 1e3 * fast_wall, "numba_ms_cpu": 1e3 * fast_cpu,
            "numpy_ms_wall": 1e3 * slow_wall, "numpy_ms_cpu": 1e3 * slow_cpu,
            "numba_hz_cpu": 1.0 / fast_cpu, "numba_hz_wall": 1.0 / fast_wall,
            "speedup_cpu": slow_cpu / fast_cpu, "speedup_wall": slow_wall / fast_wall,
            "backends_max_diff_c": agree,
        }  # fmt: skip
        print(f"  splat={splat:6s} compiled {1e3 * fast_cpu:6.1f} ms CPU ({1 / fast_cpu:5.1f} Hz; "
              f"wall {1e3 * fast_wall:6.1f} ms) | numpy {1e3 * slow_cpu:7.1f} ms CPU | ratio "
              f"{slow_cpu / fast_cpu:.1f}× CPU, {slow_wall / fast_wall:.1f}× wall | backends "
              f"agree to {agree:.1e} °C")  # fmt: skip
    load1 = os.getloadavg()[0]
    res["load_average"] = [load0, load1]
    print(f"  target ≥ 60 Hz (paper ~13 Hz); load average {load0:.1f} → {load1:.1f}")
    write_result("bench_sar_projection", res)


if __name__ == "__main__":
    main()
