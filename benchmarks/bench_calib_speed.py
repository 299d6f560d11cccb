"""Claim: circle-grid calibration of 640×512 frames takes ≤ 3× the wall time of plain OpenCV.

Plain OpenCV is ``cv2.findCirclesGrid`` (default blob detector, the frame and then its
inverse) + ``cv2.calibrateCamera`` (radtan5), on the same frames; thermokit is
:func:`thermokit.calib.calibrate_intrinsics` (radtan5, one worker) as shipped.

Data: ``thermokit.sim`` calibration views rendered by a 640×512 camera (the PanoTherm lens,
105° HFOV, radtan5 with k1 = −0.4, at twice the resolution) of ``acircles:4x11:30mm`` and
``circles:5x6:50mm``, ``--views`` views each, the sensor's 8-bit AGC images (what users
have); cached in a temporary folder or ``--cache DIR``.

Per board and tool: views found, fx error against the true fx, wall time (warm-up, then the
median of ``--runs`` ≥ 3 runs), and thermokit's time over OpenCV's measured in the same run.

    python -m benchmarks.bench_calib_speed [--views 20] [--runs 3] [--cache DIR]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from benchmarks._common import median_time_s, write_result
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


def thermokit_calibration(images: np.ndarray, board: BoardSpec) -> tuple[int, float]:
    """thermokit: (views used, fx)."""
    result = calibrate_intrinsics(list(images), board, "radtan5")
    return len(result.views), float(result.camera.fx)


def run_board(images: np.ndarray, board: BoardSpec, runs: int) -> dict[str, Any]:
    true_fx = float(camera().fx)
    out: dict[str, Any] = {"board": str(board), "frames": len(images), "true_fx_px": true_fx}
    for name, fn in (("opencv", opencv_calibration), ("thermokit", thermokit_calibration)):
        views, fx = fn(images, board)  # also the warm-up
        seconds = median_time_s(lambda fn=fn: fn(images, board), runs=runs, warmup=0)
        out[name] = {
            "views": views,
            "fx_px": fx,
            "fx_error_pct": 100 * (fx - true_fx) / true_fx,
            "wall_s": seconds,
        }
    out["time_ratio"] = out["thermokit"]["wall_s"] / out["opencv"]["wall_s"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--views", type=int, default=20)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--cache", type=Path, default=None)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    results = {}
    with tempfile.TemporaryDirectory(prefix="tk_bench_speed_") as tmp:
        cache = args.cache or Path(tmp)
        cache.mkdir(parents=True, exist_ok=True)
        for spec in BOARDS:
            board = BoardSpec.parse(spec)
            row = run_board(rendered_views(cache, spec, args.views), board, max(args.runs, 3))
            o, t = row["opencv"], row["thermokit"]
            print(f"{spec}: views {t['views']} (OpenCV {o['views']}) of {row['frames']}, fx error "
                  f"{t['fx_error_pct']:+.3f} % (OpenCV {o['fx_error_pct']:+.3f} %), "
                  f"{t['wall_s']:.2f} s vs {o['wall_s']:.2f} s (×{row['time_ratio']:.2f})",
                  flush=True)  # fmt: skip
            results[board.kind] = row
    write_result("bench_calib_speed", {"views": args.views, "resolution_wh": list(RESOLUTION_WH),
                                       "target_ratio": 3.0, "boards": results})  # fmt: skip


if __name__ == "__main__":
    main()
