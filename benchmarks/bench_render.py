"""Renderer and simulator throughput: the compiled renderer vs today's in the same run.

Claims: (simulator issue) ≥ 100 camera frames/s at 320×240 with ~20 primitives on one core;
(issue 23) the simulation of ``thermokit demo`` fast enough for a one-minute demo — the
renderer several times faster than the previous one with the same frames.

Three parts, every baseline measured in the same run:

1. **bench scene** (ground + 3 people + 1 car = 20 primitives), supersample 1 and 2:
   ``Renderer()`` (compiled anti-aliasing) vs ``Renderer(reference=True)`` (the renderer
   before: sub-pixel rays, tracing, shading and the pixel response in numpy) vs the naive
   baseline (``backend="numpy", cull=False``); warm-up, 7 runs of 20 frames, median.
2. **per scenario** of :data:`thermokit.sim.SCENARIOS` (each with its own supersampling:
   calibration 8, blindspot 4, parking 2): renderer-only frames/s, fast vs reference, on the
   scenario's first frames, and whether the frames match (mean |Δ| over all pixels, max |Δ|
   on pixels ≥ 4 px from any edge, max |Δ| anywhere, °C; identical part index);
3. **simulation** (``thermokit.sim.frames`` with ground truth: render + sensor + boxes +
   corners, no disk): camera frames/s with the reference renderer (1 process), the fast one
   (1 process) and the fast one with a render process pool (one per core).

Run: ``python -m benchmarks.bench_render [--quick]``; writes
``benchmarks/results/bench_render.json``. Absolute rates depend on what else runs (the
load average is recorded); the ratios are the claim.
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

import cv2
import numpy as np

from benchmarks._common import write_result
from thermokit.sim import (
    SCENARIOS,
    GroundTexture,
    Material,
    Renderer,
    Scene,
    Stationary,
    WaypointPath,
    build_scenario,
    car,
    frames,
    ground,
    make_renderers,
    panotherm_camera,
    panotherm_rig,
    panotherm_vehicle_from_rig,
    person,
)
from thermokit.sim._kernels import edge_mask
from thermokit.sim._scenarios import Scenario, _Truth

RUNS, FRAMES = 7, 20
#: frames per scenario for parts 2 and 3 (``--quick``: a third)
SCENARIO_FRAMES = {"calibration": 24, "blindspot": 96, "parking": 60}


def bench_scene() -> Scene:
    """Ground + 3 people (4 parts each) + 1 car (7 parts) = 20 primitives."""
    scene = Scene()
    tex = GroundTexture(
        15.0, patches=(((3, -10, 30, -4), 9.0, 0.98), ((4, -0.1, 30, 0.1), 6.0, 0.9))
    )
    scene.add(ground(Material(texture=tex)))
    for k in range(3):
        path = WaypointPath(np.array([[5.0 + 2 * k, -4.0], [5.0 + 2 * k, 4.0]]), 1.2)
        scene.add(person(scene.next_id(), path))
    scene.add(car(scene.next_id(), Stationary(9.0, 3.0, 0.8)))
    return scene


def frames_per_s(renderer: Renderer, scene: Scene) -> float:
    rig, vehicle_from_rig = panotherm_rig(), panotherm_vehicle_from_rig()
    names = rig.names
    poses = [vehicle_from_rig @ rig.rig_from_cam[names[i % 4]] for i in range(FRAMES)]
    renderer.render(scene, poses[0], 0.0)  # warm-up (JIT load, caches)
    times = []
    for _ in range(RUNS):
        start = time.perf_counter()
        for i, pose in enumerate(poses):
            renderer.render(scene, pose, i / 27.0)
        times.append((time.perf_counter() - start) / FRAMES)
    return 1.0 / float(np.median(times))


def _scenario(name: str) -> Scenario:
    if name == "calibration":
        return build_scenario(name, seed=11, views=6)
    return build_scenario(name, seed=11, duration_s=6.0)


def _match(fast: Any, ref: Any) -> dict[str, float]:
    """How far the fast frame is from the reference frame (°C)."""
    diff = np.abs(fast.temperature_c.astype(np.float64) - ref.temperature_c)
    edge = np.zeros(ref.part_index.shape, np.bool_)
    edge_mask(ref.part_index, ref.temperature_c, 0.5, edge)
    near = cv2.dilate(edge.view(np.uint8), np.ones((9, 9), np.uint8)).view(np.bool_)
    return {
        "mean_abs_c": float(diff.mean()),
        "max_non_edge_c": float(diff[~near].max(initial=0.0)),
        "max_c": float(diff.max()),
        "part_index_identical": bool(np.array_equal(fast.part_index, ref.part_index)),
    }


def scenario_render(name: str, n_frames: int) -> dict[str, Any]:
    """Part 2: renderer-only frames/s on the scenario's first frames, fast vs reference."""
    scenario = _scenario(name)
    order = sorted((t.capture_s, cid) for cid, s in scenario.schedules.items() for t in s
                   if not t.dropped)[:n_frames]  # fmt: skip
    fast = make_renderers(scenario)
    ref = {cid: Renderer(r.camera, supersample=r.supersample, reference=True)
           for cid, r in fast.items()}  # fmt: skip
    jobs = [(cid, t, scenario.world_from_cam(cid, t)) for t, cid in order]
    for renderers in (fast, ref):  # warm-up: JIT load, ray tables
        cid, t, pose = jobs[0]
        renderers[cid].render(scenario.scene, pose, t)
    times, worst = {"fast": 0.0, "reference": 0.0}, {"mean_abs_c": 0.0, "max_non_edge_c": 0.0,
                                                     "max_c": 0.0}  # fmt: skip
    identical = True
    for cid, t, pose in jobs:
        t0 = time.perf_counter()
        a = fast[cid].render(scenario.scene, pose, t)
        t1 = time.perf_counter()
        b = ref[cid].render(scenario.scene, pose, t)
        t2 = time.perf_counter()
        times["fast"] += t1 - t0
        times["reference"] += t2 - t1
        m = _match(a, b)
        identical &= m.pop("part_index_identical")
        worst = {k: max(worst[k], m[k]) for k in worst}
    n = len(jobs)
    return {
        "frames": n,
        "supersample": scenario.supersample,
        "fast_fps": round(n / times["fast"], 2),
        "reference_fps": round(n / times["reference"], 2),
        "speedup": round(times["reference"] / times["fast"], 2),
        "worst_difference": worst,
        "part_index_identical": identical,
    }


def scenario_simulation(name: str, n_frames: int, workers: int) -> dict[str, Any]:
    """Part 3: camera frames/s of ``frames()`` with ground truth (no disk)."""

    def rate(reference: bool, n_workers: int) -> tuple[float, list[np.ndarray]]:
        scenario = _scenario(name)  # fresh sensors: the same frames every time
        renderers = make_renderers(scenario)
        if reference:
            renderers = {cid: Renderer(r.camera, supersample=r.supersample, reference=True)
                         for cid, r in renderers.items()}  # fmt: skip
        images = []
        start = time.perf_counter()
        for frame in frames(scenario, renderers=renderers, truth=_Truth(), workers=n_workers):
            images.append(frame.output.frame.image)
            if len(images) >= n_frames:
                break
        return len(images) / (time.perf_counter() - start), images

    ref_fps, ref_images = rate(True, 1)
    fast_fps, fast_images = rate(False, 1)
    pool_fps, pool_images = rate(False, workers)
    return {
        "frames": len(ref_images),
        "reference_1_process_fps": round(ref_fps, 2),
        "fast_1_process_fps": round(fast_fps, 2),
        f"fast_{workers}_processes_fps": round(pool_fps, 2),
        "speedup_1_process": round(fast_fps / ref_fps, 2),
        f"speedup_{workers}_processes": round(pool_fps / ref_fps, 2),
        "raw_counts_identical_to_reference": all(
            np.array_equal(a, b) for a, b in zip(ref_images, fast_images, strict=True)
        ),
        "pool_raw_counts_identical": all(
            np.array_equal(a, b) for a, b in zip(fast_images, pool_images, strict=True)
        ),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a third of the scenario frames")
    parser.add_argument(
        "--workers", type=int, default=os.cpu_count() or 1,
        help="render processes for the pool case (default: one per core)",
    )  # fmt: skip
    args = parser.parse_args()
    load_before = os.getloadavg()
    cam, scene = panotherm_camera(), bench_scene()
    n_parts = len(scene.posed_parts(0.0))
    results: dict[str, Any] = {"resolution_wh": list(cam.resolution_wh), "primitives": n_parts,
                               "cases": {}, "scenarios": {}}  # fmt: skip
    for ss in (1, 2):
        fast = frames_per_s(Renderer(cam, supersample=ss), scene)
        ref = frames_per_s(Renderer(cam, supersample=ss, reference=True), scene)
        naive = frames_per_s(Renderer(cam, supersample=ss, backend="numpy", cull=False), scene)
        results["cases"][f"supersample_{ss}"] = {
            "thermokit_fps": round(fast, 1),
            "reference_fps": round(ref, 1),
            "naive_numpy_fps": round(naive, 1),
            "speedup_vs_reference": round(fast / ref, 2),
            "speedup_vs_naive": round(fast / naive, 2),
            "claim_100_fps_met": fast >= 100.0,
        }
        print(f"bench scene, supersample {ss}: fast {fast:6.1f} | reference {ref:6.1f} "
              f"({fast / ref:4.1f}x) | naive numpy {naive:5.1f} ({fast / naive:4.1f}x) "
              f"frames/s | >= 100 fps: {fast >= 100}")  # fmt: skip
    for name in SCENARIOS:
        n = SCENARIO_FRAMES[name] // (3 if args.quick else 1)
        render = scenario_render(name, n)
        sim = scenario_simulation(name, n, args.workers)
        results["scenarios"][name] = {"render": render, "simulation": sim}
        w = render["worst_difference"]
        print(f"{name:>11} (supersample {render['supersample']}): render fast "
              f"{render['fast_fps']:6.1f} | reference {render['reference_fps']:6.1f} frames/s "
              f"({render['speedup']:.1f}x); |Δ| mean {w['mean_abs_c']:.1e}, non-edge max "
              f"{w['max_non_edge_c']:.1e}, max {w['max_c']:.1e} °C")  # fmt: skip
        print(f"{'':>11} simulation (truth, no disk): reference "
              f"{sim['reference_1_process_fps']:6.1f} | fast {sim['fast_1_process_fps']:6.1f} "
              f"| fast, {args.workers} processes {sim[f'fast_{args.workers}_processes_fps']:6.1f}"
              f" camera frames/s; counts identical: {sim['raw_counts_identical_to_reference']}"
              f" / {sim['pool_raw_counts_identical']}")  # fmt: skip
    results["load_average_before_after"] = [list(load_before), list(os.getloadavg())]
    print(f"{n_parts} primitives in the bench scene, 320×240; load average "
          f"{load_before[0]:.1f} → {os.getloadavg()[0]:.1f}")  # fmt: skip
    write_result("bench_render", results)


if __name__ == "__main__":
    main()
