"""Claim: circle-grid calibration of 640×512 frames takes ≤ 3× the wall time of plain OpenCV.

Plain OpenCV is ``cv2.findCirclesGrid`` (default blob detector, the frame and then its
inverse) + ``cv2.calibrateCamera`` (radtan5), on the same frames; thermokit is
:func:`thermokit.calib.calibrate_intrinsics` (radtan5) as shipped, with one worker (the
target: OpenCV uses one core) and with two detection workers (threads; stated separately).

Data: ``thermokit.sim`` calibration views rendered by a 640×512 camera (the PanoTherm lens,
105° HFOV, radtan5 with k1 = −0.4, at twice the resolution) of ``acircles:4x11:30mm`` and
``circles:5x6:50mm``, ``--views`` views each, the sensor's 8-bit AGC images (what users
have); cached in a temporary folder or ``--cache DIR``. Seed 1 holds the frames the speed
work was profiled on; seed 2 (and any other ``--seeds``) is held out.

Per seed, board and tool: views found, fx error against the true fx, wall time and CPU time
(the median of ``--runs`` ≥ 3 runs after a warm-up; the tools take turns within each run, so
that load from other processes on a shared machine falls on all of them), and thermokit's
time over OpenCV's measured in the same run.

    python -m benchmarks.bench_calib_speed [--views 20] [--runs 3] [--seeds 1 2] [--cache DIR]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from benchmarks._common import write_result
from thermokit.boards import BoardSpec
from thermokit.calib import calibrate_intrinsics
from thermokit.camera import PinholeCamera, RadTanDistortion
from thermokit.sim import (
    PANOTHERM_DISTORTION,
    PANOTHERM_HFOV_DEG,
    _rigs,
    calibration_scenario,
    frames,
)

RESOLUTION_WH = (640, 512)
BOARDS = ("acircles:4x11:30mm", "circles:5x6:50mm")


def camera() -> PinholeCamera:
    """The 640×512 camera: the PanoTherm lens at twice the resolution."""
    return PinholeCamera.from_hfov(
        RESOLUTION_WH, PANOTHERM_HFOV_DEG, RadTanDistortion(PANOTHERM_DISTORTION)
    )


def rendered_views(cache: Path, board: str, views: int, seed: int = 1) -> np.ndarray:
    """(views, 512, 640) uint8 AGC frames of ``board`` seen by :func:`camera` (cached)."""
    path = cache / f"calib_speed_{board.replace(':', '_')}_v{views}_s{seed}.npy"
    if path.is_file():
        return np.load(path)
    t0 = time.perf_counter()
    saved = _rigs.panotherm_camera
    _rigs.panotherm_camera = camera  # the scenario's rig is built from this camera
    try:
        scenario = calibration_scenario(seed, board, views)
    finally:
        _rigs.panotherm_camera = saved
    scenario.schedules = {"cam0": scenario.schedules["cam0"][:views]}  # cam0's own views
    scenario.sensors = {"cam0": scenario.sensors["cam0"]}
    images = np.stack([f.output.agc_u8 for f in frames(scenario)])
    np.save(path, images)
    print(f"  rendered {board} in {time.perf_counter() - t0:.0f} s -> {path}", flush=True)
    return images


def opencv_calibration(images: np.ndarray, board: BoardSpec) -> tuple[int, float]:
    """Plain OpenCV: (views found, fx)."""
    flags = (
        cv2.CALIB_CB_ASYMMETRIC_GRID if board.kind == "acircles" else cv2.CALIB_CB_SYMMETRIC_GRID
    )
    obj = board.object_points().astype(np.float32)
    obj_pts, img_pts = [], []
    for im in images:
        for view in (im, 255 - im):
            found, centres = cv2.findCirclesGrid(view, board.pattern_size, None, flags)
            if found:
                obj_pts.append(obj)
                img_pts.append(centres.astype(np.float32))
                break
    if len(img_pts) < 3:
        return len(img_pts), float("nan")
    h, w = images.shape[1:]
    _, k, _, _, _ = cv2.calibrateCamera(obj_pts, img_pts, (w, h), None, None)  # type: ignore[call-overload]
    return len(img_pts), float(k[0, 0])


def thermokit_calibration(
    images: np.ndarray, board: BoardSpec, workers: int = 1
) -> tuple[int, float]:
    """thermokit: (views used, fx)."""
    result = calibrate_intrinsics(list(images), board, "radtan5", workers=workers)
    return len(result.views), float(result.camera.fx)


TOOLS: dict[str, Callable[[np.ndarray, BoardSpec], tuple[int, float]]] = {
    "opencv": opencv_calibration,
    "thermokit": thermokit_calibration,
    "thermokit_2_workers": lambda images, board: thermokit_calibration(images, board, 2),
}


def run_board(images: np.ndarray, board: BoardSpec, runs: int) -> dict[str, Any]:
    true_fx = float(camera().fx)
    out: dict[str, Any] = {"board": str(board), "frames": len(images), "true_fx_px": true_fx}
    found = {name: fn(images, board) for name, fn in TOOLS.items()}  # also the warm-up
    wall: dict[str, list[float]] = {name: [] for name in TOOLS}
    cpu: dict[str, list[float]] = {name: [] for name in TOOLS}
    for _ in range(runs):  # the tools take turns: load from other processes hits them alike
        for name, fn in TOOLS.items():
            t0, c0 = time.perf_counter(), time.process_time()
            fn(images, board)
            wall[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
    for name in TOOLS:
        views, fx = found[name]
        out[name] = {
            "views": views,
            "fx_px": fx,
            "fx_error_pct": 100 * (fx - true_fx) / true_fx,
            "wall_s": statistics.median(wall[name]),
            "cpu_s": statistics.median(cpu[name]),
        }
    ocv = out["opencv"]
    out["time_ratio"] = out["thermokit"]["wall_s"] / ocv["wall_s"]
    out["time_ratio_2_workers"] = out["thermokit_2_workers"]["wall_s"] / ocv["wall_s"]
    out["cpu_ratio"] = out["thermokit"]["cpu_s"] / ocv["cpu_s"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--views", type=int, default=20)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--cache", type=Path, default=None)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    results: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory(prefix="tk_bench_speed_") as tmp:
        cache = args.cache or Path(tmp)
        cache.mkdir(parents=True, exist_ok=True)
        for seed in args.seeds:
            for spec in BOARDS:
                board = BoardSpec.parse(spec)
                images = rendered_views(cache, spec, args.views, seed)
                row = run_board(images, board, max(args.runs, 3))
                o, t = row["opencv"], row["thermokit"]
                print(f"seed {seed} {spec}: views {t['views']} (OpenCV {o['views']}) of "
                      f"{row['frames']}, fx error {t['fx_error_pct']:+.3f} % (OpenCV "
                      f"{o['fx_error_pct']:+.3f} %), {t['wall_s']:.2f} s vs {o['wall_s']:.2f} s "
                      f"(×{row['time_ratio']:.2f}; 2 workers ×{row['time_ratio_2_workers']:.2f};"
                      f" CPU ×{row['cpu_ratio']:.2f})", flush=True)  # fmt: skip
                results.setdefault(f"seed_{seed}", {})[board.kind] = row
    write_result("bench_calib_speed", {"views": args.views, "resolution_wh": list(RESOLUTION_WH),
                                       "target_ratio": 3.0, "tuned_seed": 1,
                                       "seeds": results})  # fmt: skip


if __name__ == "__main__":
    main()
