"""Renderer throughput: camera frames/s at 320×240 with ~20 primitives on one core.

Claim (simulator issue): ≥ 100 frames/s. Baseline in the same run: the naive renderer —
per-primitive vectorised numpy intersections over every pixel, no bounding-sphere culling
(``Renderer(backend="numpy", cull=False)``). Method: warm-up, 7 runs of 20 frames each
(the camera pans, objects move), median; writes ``benchmarks/results/bench_render.json``.

Run: ``python -m benchmarks.bench_render``
"""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from thermokit.sim import (
    GroundTexture,
    Material,
    Renderer,
    Scene,
    Stationary,
    WaypointPath,
    car,
    ground,
    panotherm_camera,
    panotherm_rig,
    panotherm_vehicle_from_rig,
    person,
)

RUNS, FRAMES = 7, 20
OUT = Path(__file__).resolve().parent / "results" / "bench_render.json"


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


def main() -> None:
    cam, scene = panotherm_camera(), bench_scene()
    n_parts = len(scene.posed_parts(0.0))
    results = {
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version()},
        "resolution_wh": list(cam.resolution_wh),
        "primitives": n_parts,
        "cases": {},
    }
    for ss in (1, 2):
        fast = frames_per_s(Renderer(cam, supersample=ss), scene)
        naive = frames_per_s(Renderer(cam, supersample=ss, backend="numpy", cull=False), scene)
        results["cases"][f"supersample_{ss}"] = {
            "thermokit_fps": round(fast, 1),
            "naive_numpy_fps": round(naive, 1),
            "speedup": round(fast / naive, 2),
            "claim_100_fps_met": fast >= 100.0,
        }
        print(
            f"supersample {ss}: thermokit {fast:7.1f} frames/s | naive numpy {naive:6.1f} "
            f"frames/s | ratio {fast / naive:5.1f}x | ≥ 100 fps: {fast >= 100}"
        )
    print(f"{n_parts} primitives, 320×240, 1 thread, machine has {os.cpu_count()} cores")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
