"""Claim: PanoTherm intrinsics from 25 simulated views per camera meet the accuracy targets.

Focal error ≤ 0.3 %, principal point ≤ 1 px, RMS ≤ 0.15 px, dense-grid reprojection (estimated
vs true model) ≤ 0.2 px over the whole image.

Data: the ``thermokit.sim`` calibration recordings of ``bench_calib_rig`` (seeds 0, 1, 2; all
4 cameras → 12 calibrations per board; ``benchmarks._calib_common``), for every board kind
(``benchmarks._calib_common.BOARDS``: the
simulator's default ``acircles:4x11:30mm``, ``circles:5x6:50mm`` light bulbs,
``chess:9x6:30mm`` heated checkerboard, ``mask:6x4:40mm`` hole mask, and ``chess:5x4:50mm``, a
checkerboard of about the same size with fewer, larger squares: in the rig's 15° overlaps, where
the whole board must fit in two cameras at ~1.5–2 m, the 9 × 6 board's corners are only ~2 px
apart and most of its overlap views are missed; the 5 × 4 board's are ~3 px apart), cached in
a temporary folder or ``--cache DIR``.

Rows per camera, in the same run:

- ``ours``: ``calibrate_intrinsics`` on the recording's frames (detection + validation +
  outlier rejection), model radtan5;
- ``ours_exact_points``: the same calibration on the true projections of the board points
  (``groundtruth/corners.csv``, every fully visible view) + 0.1 px Gaussian noise — isolates
  the optimisation from detection. These are the images of the circles' *centres*, so the
  circle-centre bias correction (which models the bias of measured centroids) is off here;
- ``baseline``: plain OpenCV detection — ``cv2.findCirclesGrid`` (defaults) for circle grids,
  ``cv2.findChessboardCorners`` (defaults) for checkerboards — on a 1–99 % stretched 8-bit
  image and, if nothing is found, its inverse, then ``cv2.calibrateCamera`` with default
  flags: no validation, no rejection. OpenCV has no detector for mask boards (no baseline).

Dense grid: every 8th pixel ``uv`` and the outermost pixel centres (``grid_uv``) are
unprojected with the estimated model and projected with the true one; ``dense_max_px`` /
``dense_mean_px`` are |Δuv|. The board-pose gauge makes a
small common rotation of the camera frame unobservable from intrinsics alone, so
``dense_rotfree_max_px`` repeats it after the best-fitting rotation between the two ray sets
(Kabsch) — both are reported. ``dense_covered_max_px`` is the worst error over the grid
pixels inside the convex hull of the calibration's board points (the image region its views
cover; ``dense_covered_fraction`` of the grid). ``predicted_sigma_max_px`` is each calibration's own
projection uncertainty (1σ, :func:`thermokit.calib.projection_uncertainty_px`) at its worst
grid pixel: a dense-grid error of about that size is what the views allow, whatever the
solver (the test suite checks the prediction against repeated calibrations).

    python -m benchmarks.bench_calib_intrinsics [--seeds 0 1 2] [--boards KIND …] [--cache DIR]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from benchmarks._calib_common import BOARDS, merged_boards, result_name, simulated_recording
from benchmarks._common import write_result
from thermokit.boards import BoardSpec
from thermokit.calib import BoardDetection, uncertainty_grid
from thermokit.calib._uncertainty import grid_uv
from thermokit.calib._validate import validate_detection
from thermokit.camera import PinholeCamera, RadTanDistortion
from thermokit.io import Recording
from thermokit.sim import PLACEMENTS

TARGETS = {"focal_error_pct": 0.3, "principal_point_px": 1.0, "rms_px": 0.15, "dense_max_px": 0.2}
GRID_STEP_PX = 8
NOISE_PX = 0.1


def covered(uv: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Which pixels ``uv`` (M, 2) lie inside the convex hull of the board points (N, 2)."""
    hull = cv2.convexHull(points.astype(np.float32).reshape(-1, 1, 2))
    return np.array([cv2.pointPolygonTest(hull, (float(u), float(v)), False) >= 0
                     for u, v in uv])  # fmt: skip


def dense_errors(
    estimated: PinholeCamera, truth: PinholeCamera, points: np.ndarray | None = None
) -> dict[str, float]:
    # every 8th pixel and the outermost pixel centres (the image corners are the worst)
    uu, vv = np.meshgrid(*grid_uv(truth.resolution_wh, GRID_STEP_PX))
    uv = np.stack([uu.ravel(), vv.ravel()], 1)
    rays, ok = estimated.unproject(uv, return_valid=True)
    out: dict[str, float] = {"dense_valid_fraction": float(ok.mean())}
    proj, ok2 = truth.project(np.where(ok[:, None], rays, [0, 0, 1.0]), return_valid=True)
    good = ok & ok2
    err = np.linalg.norm(proj[good] - uv[good], axis=1)
    out["dense_max_px"], out["dense_mean_px"] = float(err.max()), float(err.mean())
    if points is not None and len(points) >= 3:
        inside = covered(uv[good], points)
        out["dense_covered_fraction"] = float(inside.mean())
        out["dense_covered_max_px"] = float(err[inside].max()) if inside.any() else float("nan")
    # best rotation true_from_est between the ray sets (Kabsch)
    rays_true = truth.unproject(uv[good])
    a = rays[good] / np.linalg.norm(rays[good], axis=1, keepdims=True)
    b = rays_true / np.linalg.norm(rays_true, axis=1, keepdims=True)
    u, _, vt = np.linalg.svd(a.T @ b)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    rot = vt.T @ np.diag([1, 1, d]) @ u.T
    proj, ok3 = truth.project(a @ rot.T, return_valid=True)
    err = np.linalg.norm(proj[ok3] - uv[good][ok3], axis=1)
    out["dense_rotfree_max_px"], out["dense_rotfree_mean_px"] = float(err.max()), float(err.mean())
    return out


def _metrics(
    camera: PinholeCamera, truth: PinholeCamera, rms_px: float, points: np.ndarray | None = None
) -> dict[str, Any]:
    return {
        "focal_error_pct": float(
            100 * max(abs(camera.fx / truth.fx - 1), abs(camera.fy / truth.fy - 1))
        ),
        "principal_point_px": float(np.hypot(camera.cx - truth.cx, camera.cy - truth.cy)),
        "rms_px": float(rms_px),
        **dense_errors(camera, truth, points),
    }


def _points(result: Any) -> np.ndarray:
    """All image points of the views a calibration used, (N, 2)."""
    return np.concatenate([v.image_points for v in result.views])


def _predicted(result: Any) -> dict[str, float]:
    """The calibration's own projection uncertainty (1σ) over the dense grid."""
    if result.covariance is None:
        return {}
    sigma = uncertainty_grid(result, GRID_STEP_PX)[2]
    return {"predicted_sigma_max_px": float(np.nanmax(sigma)),
            "predicted_sigma_median_px": float(np.nanmedian(sigma))}  # fmt: skip


def _u8(image: np.ndarray) -> np.ndarray:
    lo, hi = np.percentile(image, (1, 99))
    scaled = (image.astype(np.float64) - lo) / max(hi - lo, 1) * 255
    return np.clip(scaled, 0, 255).astype(np.uint8)


def baseline(frames: list[Any], board: BoardSpec, truth: PinholeCamera) -> dict[str, Any]:
    if board.kind == "mask":
        return {"error": "OpenCV has no detector for mask boards"}
    obj = board.object_points().astype(np.float32)
    img = []
    t0 = time.perf_counter()
    flags = {"acircles": cv2.CALIB_CB_ASYMMETRIC_GRID, "circles": cv2.CALIB_CB_SYMMETRIC_GRID}
    for f in frames:
        u8 = _u8(f.image)
        for candidate in (u8, 255 - u8):
            if board.kind == "chess":
                found, centres = cv2.findChessboardCorners(candidate, board.pattern_size)
            else:
                found, centres = cv2.findCirclesGrid(candidate, board.pattern_size,
                                                     flags=flags[board.kind])  # fmt: skip
            if found:
                img.append(np.asarray(centres, np.float32).reshape(-1, 2))
                break
    if len(img) < 3:
        detector = "findChessboardCorners" if board.kind == "chess" else "findCirclesGrid"
        return {"error": f"{detector} found the board in {len(img)} of {len(frames)} frames"}
    try:
        rms, k, dist, _, _ = cv2.calibrateCamera([obj] * len(img), img, truth.resolution_wh,
                                                 None, None)  # fmt: skip
    except cv2.error as exc:
        return {"error": str(exc).strip().splitlines()[-1]}
    cam = PinholeCamera(k, truth.resolution_wh, RadTanDistortion(np.ravel(dist)[:5]))
    return {"views": len(img), "wall_time_s": time.perf_counter() - t0,
            **_metrics(cam, truth, rms)}  # fmt: skip


def exact_views(rec: Recording, cid: str, board: BoardSpec, rng: np.random.Generator) -> list:
    c = rec.groundtruth.corners
    assert c is not None
    m = (c["camera_id"] == cid) & (c["target"] == "board") & (c["visible"] == 1)
    views = []
    for fi in np.unique(c["frame_index"][m]):
        mm = m & (c["frame_index"] == fi)
        if mm.sum() != board.n_points:
            continue
        order = np.argsort(c["point_index"][mm])
        uv = np.stack([c["u_px"][mm][order], c["v_px"][mm][order]], 1)
        uv = uv + rng.normal(0, NOISE_PX, uv.shape)
        wh = rec.groundtruth.cameras[cid].resolution_wh
        views.append(BoardDetection(board, uv, wh, "exact", "exact",
                                    validate_detection(board, uv), f"{cid}/{int(fi)}"))  # fmt: skip
    return views


def run_camera(rec: Recording, cid: str, board: BoardSpec, seed: int) -> dict[str, Any]:
    from thermokit.calib._intrinsics import calibrate_detections, calibrate_intrinsics

    truth = rec.groundtruth.cameras[cid]
    frames = list(rec.frames(cid))
    out: dict[str, Any] = {}
    t0 = time.perf_counter()
    try:
        r = calibrate_intrinsics(frames, board, "radtan5", workers=2)
        out["ours"] = {
            "views_used": len(r.views), "views_rejected": len(r.rejected),
            "warnings": r.warnings, "wall_time_s": time.perf_counter() - t0,
            "std_fx_px": r.std.get("fx"),
            **_metrics(r.camera, truth, r.rms_px, _points(r)),
            **_predicted(r),
        }  # fmt: skip
    except Exception as exc:  # record, do not die
        out["ours"] = {"error": f"{type(exc).__name__}: {exc}"}
    views = exact_views(rec, cid, board, np.random.default_rng(1000 * seed + int(cid[-1])))
    try:
        # true centre projections carry no centroid bias: correcting them would add one
        r = calibrate_detections(views, "radtan5", circle_bias=False)
        out["ours_exact_points"] = {"views_used": len(r.views), **_predicted(r),
                                    **_metrics(r.camera, truth, r.rms_px, _points(r))}  # fmt: skip
    except Exception as exc:
        out["ours_exact_points"] = {"error": f"{type(exc).__name__}: {exc}"}
    out["baseline"] = baseline(frames, board, truth)
    return out


def _summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [r for r in rows if "error" not in r]
    out: dict[str, Any] = {"calibrations": len(ok), "failed": len(rows) - len(ok)}
    for m in ("focal_error_pct", "principal_point_px", "rms_px", "dense_max_px",
              "dense_covered_max_px", "dense_rotfree_max_px",
              "predicted_sigma_max_px"):  # fmt: skip
        vals = [r[m] for r in ok if m in r]
        if vals:
            out[m] = {"mean": float(np.mean(vals)), "worst": float(np.max(vals))}
    return out


def _line(row: dict[str, Any]) -> str:
    if "error" in row:
        return str(row["error"])
    return (f"f {row['focal_error_pct']:.3f} %, pp {row['principal_point_px']:.2f} px, rms "
            f"{row['rms_px']:.3f}, dense {row['dense_max_px']:.2f} px")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--boards", nargs="+", default=list(BOARDS), choices=list(BOARDS))
    parser.add_argument("--cache", type=Path, default=None)
    parser.add_argument("--placement", default="edges", choices=list(PLACEMENTS),
                        help="how the simulated views are placed (thermokit.sim)")  # fmt: skip
    args = parser.parse_args()
    results: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="tk_bench_intr_") as tmp:
        cache = args.cache or Path(tmp)
        for kind in args.boards:
            board = BoardSpec.parse(BOARDS[kind])
            per: dict[str, dict[str, Any]] = {}
            for seed in args.seeds:
                rec = simulated_recording(cache, seed, str(board), args.placement)
                for cid in rec.camera_ids:
                    per[f"s{seed}/{cid}"] = run_camera(rec, cid, board, seed)
                    row = per[f"s{seed}/{cid}"]
                    print(f"{board} seed {seed} {cid}: "
                          + "; ".join(f"{k}: {_line(v)}" for k, v in row.items()),
                          flush=True)  # fmt: skip
            summary = {k: _summary([r[k] for r in per.values()])
                       for k in ("ours", "ours_exact_points", "baseline")}  # fmt: skip
            print(f"summary {board}:", summary, flush=True)
            results[kind] = {"board": str(board), "summary": summary, "cameras": per}
    name = result_name("calib_intrinsics", args.placement)
    write_result(name, {"placement": args.placement, "targets": TARGETS, "seeds": args.seeds,
                        "boards": merged_boards(name, results)})  # fmt: skip


if __name__ == "__main__":
    main()
