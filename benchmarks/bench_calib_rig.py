"""Claim: the 4-camera PanoTherm rig is recovered to ≤ 0.1° / ≤ 2 mm per camera (relative to cam0).

Loop closure after the joint step ≤ 0.05°, in ≤ 60 s on 2 cores (excluding simulation).

Data: ``thermokit.sim`` calibration recordings (PanoTherm lens and noise, 25 views per
camera, 12 overlap views per pair), seeds 0, 1, 2, for every board kind (the boards of
``benchmarks._calib_common.BOARDS``), simulated once into a temporary folder (or
``--cache DIR``, reused when present).

Ours, two ways: (a) ``calibrate_rig`` with the *true* intrinsics (isolates the extrinsics
step); (b) the full ``thermokit calibrate rig`` pipeline: detection, per-camera intrinsics
from the same recording, then the rig with those intrinsics refined jointly under their
own covariance prior (``calibrate_rig(intrinsics=…)``, the CLI's default), and the same
with the intrinsics fixed (``ours_full_pipeline_fixed_intrinsics``). Baseline in the same
run: OpenCV 5's ``cv2.calibrateMultiview`` on the same detections (it calibrates intrinsics too; its
fixed-intrinsics path is tried first and its error recorded when it fails).
Errors compare relative poses ``cam0_from_cam_i`` with the ground truth, so the choice of
rig frame does not matter.

    python -m benchmarks.bench_calib_rig [--seeds 0 1 2] [--boards KIND …] [--cache DIR]

The joint solution describes each camera by one pose, so its loop closure is ~1e-15° by
construction; ``edge_disagreement_deg`` says how far each overlap's own pairwise estimate
is from the closed ring.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from benchmarks._calib_common import BOARDS, VIEWS, merged_boards, result_name, simulated_recording
from benchmarks._common import median_time_s, write_result
from thermokit.boards import BoardSpec
from thermokit.calib import calibrate_rig, detect_instants
from thermokit.camera import Rig
from thermokit.geometry import invert_transform, rotation_angle_rad, transform_from
from thermokit.io import Recording
from thermokit.sim import PLACEMENTS

TARGETS = {"rotation_deg": 0.1, "translation_mm": 2.0, "loop_closure_after_deg": 0.05,
           "wall_time_s": 60.0}  # fmt: skip


def pose_errors(estimated: dict[str, np.ndarray], truth: Rig) -> dict[str, dict[str, float]]:
    """Per camera: rotation (deg) / translation (mm) error of ``cam0_from_cam_i``.

    ``estimated`` maps camera id → estimated ``cam0_from_cam_i``.
    """
    ref = truth.names[0]
    out = {}
    for c, est in estimated.items():
        true = truth.cam_from_cam(ref, c)
        out[c] = {
            "rotation_deg": float(np.rad2deg(rotation_angle_rad(invert_transform(true) @ est))),
            "translation_mm": float(1000 * np.linalg.norm(est[:3, 3] - true[:3, 3])),
        }
    return out


def _worst(errors: dict[str, dict[str, float]]) -> dict[str, float]:
    return {k: max(e[k] for e in errors.values()) for k in ("rotation_deg", "translation_mm")}


def multiview_baseline(
    instants: list[dict[str, Any]], board: BoardSpec, truth: Rig, names: list[str]
) -> dict[str, Any]:
    """cv2.calibrateMultiview on the same detections; cam_i_from_cam0 = (Rs[i], Ts[i])."""
    frames = [v for v in instants if v]
    obj = board.object_points().astype(np.float32)
    img = np.zeros((len(names), len(frames), len(obj), 2), np.float32)
    mask = np.zeros((len(names), len(frames)), np.uint8)
    for j, views in enumerate(frames):
        for i, c in enumerate(names):
            if c in views:
                img[i, j] = views[c].image_points
                mask[i, j] = 1
    sizes = np.array([truth[c].resolution_wh for c in names], np.int32)
    models = np.zeros(len(names), np.uint8)  # pinhole (radtan) for every camera
    ks = [np.array(truth[c].K, np.float64) for c in names]
    dists = [np.asarray(truth[c].distortion.coefficients, np.float64).reshape(1, -1)
             for c in names]  # fmt: skip
    out: dict[str, Any] = {}
    attempts = {"fixed_true_intrinsics": cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_INTRINSIC,
                "own_intrinsics": 0}  # fmt: skip
    for label, flag in attempts.items():
        t0 = time.perf_counter()
        try:
            res = cv2.calibrateMultiview(
                [obj] * len(frames), [list(x) for x in img], sizes, mask, models,
                [k.copy() for k in ks], [d.copy() for d in dists], None, None,
                flagsForIntrinsics=np.full(len(names), flag, np.int32),
            )  # fmt: skip
        except cv2.error as exc:
            out[label] = {"error": str(exc).strip().splitlines()[-1]}
            continue
        wall = time.perf_counter() - t0
        rms, _ks, _d, rs, ts = res[:5]
        est = {}
        for i, c in enumerate(names):
            r = np.asarray(rs[i], np.float64)
            rot = cv2.Rodrigues(r)[0] if r.size == 3 else r.reshape(3, 3)
            est[c] = invert_transform(transform_from(rot, np.ravel(ts[i])))  # cam0_from_cam_i
        errs = pose_errors(est, truth)
        out[label] = {"rms_px": float(rms), "wall_time_s": wall, "per_camera": errs,
                      "worst": _worst(errs)}  # fmt: skip
    return out


def _deg(rad: float | None) -> float:
    return float("nan") if rad is None else float(np.rad2deg(rad))


def run_seed(rec: Recording, board: BoardSpec) -> dict[str, Any]:
    gt = rec.groundtruth
    truth = gt.rig
    names = rec.camera_ids
    true_cams = {c: truth[c] for c in names}
    res: dict[str, Any] = {}

    t0 = time.perf_counter()
    instants, rejected = detect_instants(rec, board, workers=2)
    t_detect = time.perf_counter() - t0
    res["detection"] = {
        "wall_time_s": t_detect,
        "frames": len(rec),
        "frames_without_board_view": len(rejected),
        "views_found": {c: sum(c in v for v in instants) for c in names},
        "instants_with_2_cameras": sum(len(v) >= 2 for v in instants),
    }

    # (a) extrinsics only, true intrinsics
    result = calibrate_rig(instants, board, true_cams, names[0])
    t_rig = median_time_s(lambda: calibrate_rig(instants, board, true_cams, names[0]),
                          runs=5, warmup=1)  # fmt: skip
    errs = pose_errors({c: result.rig.cam_from_cam(names[0], c) for c in names}, truth)
    res["ours_true_intrinsics"] = {
        "rms_px": result.rms_px,
        "per_camera": errs,
        "worst": _worst(errs),
        "loop_closure_before_deg": _deg(result.loop_closure_before_rad),
        "loop_closure_after_deg": _deg(result.loop_closure_after_rad),
        "pair_views": result.pair_views,
        "edge_disagreement_deg": {
            k: float(np.rad2deg(v)) for k, v in result.edge_disagreement_rad.items()
        },
        "median_time_s": t_rig,
        "warnings": result.warnings,
    }

    # (b) full pipeline: intrinsics from the recording, then the rig — with the intrinsics
    # refined jointly under their own prior (the default of `thermokit calibrate rig`), and
    # with them fixed
    from thermokit.calib._intrinsics import calibrate_detections

    t0 = time.perf_counter()
    try:
        intr = {}
        for c in names:
            views = [v[c] for v in instants if c in v]
            intr[c] = calibrate_detections(views, "radtan5")  # type: ignore[arg-type]
        cams = {c: r.camera for c, r in intr.items()}
        t_intr = time.perf_counter() - t0
        for key, kwargs in (("ours_full_pipeline", {"intrinsics": intr}),
                            ("ours_full_pipeline_fixed_intrinsics", {})):  # fmt: skip
            t1 = time.perf_counter()
            full = calibrate_rig(instants, board, cams, names[0], **kwargs)
            t_full = time.perf_counter() - t1 + t_intr + t_detect
            errs = pose_errors({c: full.rig.cam_from_cam(names[0], c) for c in names}, truth)
            res[key] = {
                "rms_px": full.rms_px, "per_camera": errs, "worst": _worst(errs),
                "loop_closure_after_deg": _deg(full.loop_closure_after_rad),
                "edge_disagreement_deg": {
                    k: float(np.rad2deg(v)) for k, v in full.edge_disagreement_rad.items()
                },
                "wall_time_s_incl_detection": t_full,
                "focal_error_rel": {c: abs(full.rig[c].fx / truth[c].fx - 1) for c in names},
            }  # fmt: skip
    except Exception as exc:  # a benchmark records failures instead of dying
        res["ours_full_pipeline"] = {"error": f"{type(exc).__name__}: {exc}"}

    res["baseline_calibrateMultiview"] = multiview_baseline(instants, board, truth, names)
    return res


def _summary(per_seed: dict[int, dict[str, Any]], key: str) -> dict[str, Any]:
    rows = [r[key] for r in per_seed.values() if "worst" in r.get(key, {})]
    if not rows:
        return {}
    out: dict[str, Any] = {}
    for m in ("rotation_deg", "translation_mm"):
        vals = [e[m] for r in rows for c, e in r["per_camera"].items() if e[m] > 0]
        out[m] = {"mean": float(np.mean(vals)), "worst": float(np.max(vals))}
    if "loop_closure_after_deg" in rows[0]:
        vals = [r["loop_closure_after_deg"] for r in rows]
        out["loop_closure_after_deg"] = {"mean": float(np.mean(vals)), "worst": float(np.max(vals))}
    return out


def main() -> None:

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--boards", nargs="+", default=list(BOARDS), choices=list(BOARDS))
    parser.add_argument("--cache", type=Path, default=None)
    parser.add_argument("--placement", default="edges", choices=list(PLACEMENTS),
                        help="how the simulated views are placed (thermokit.sim)")  # fmt: skip
    args = parser.parse_args()
    results: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="tk_bench_rig_") as tmp:
        cache = args.cache or Path(tmp)
        for kind in args.boards:
            board = BoardSpec.parse(BOARDS[kind])
            per_seed = {}
            for seed in args.seeds:
                rec = simulated_recording(cache, seed, str(board), args.placement)
                per_seed[seed] = run_seed(rec, board)
                r = per_seed[seed]
                print(f"{board} seed {seed}: ours (true K) worst "
                      f"{r['ours_true_intrinsics']['worst']}, loop before "
                      f"{r['ours_true_intrinsics']['loop_closure_before_deg']:.4f}° after "
                      f"{r['ours_true_intrinsics']['loop_closure_after_deg']:.2e}°; full "
                      f"{r['ours_full_pipeline'].get('worst', r['ours_full_pipeline'])}; "
                      f"multiview {r['baseline_calibrateMultiview']}", flush=True)  # fmt: skip
            summary = {k: _summary(per_seed, k)
                       for k in ("ours_true_intrinsics", "ours_full_pipeline",
                                 "ours_full_pipeline_fixed_intrinsics")}  # fmt: skip
            mv = [r["baseline_calibrateMultiview"].get("own_intrinsics", {})
                  for r in per_seed.values()]  # fmt: skip
            summary["baseline_calibrateMultiview_own_intrinsics"] = _summary(
                {i: {"x": m} for i, m in enumerate(mv)}, "x"
            )
            walls = [r["ours_full_pipeline"].get("wall_time_s_incl_detection", np.nan)
                     for r in per_seed.values()]  # fmt: skip
            summary["full_pipeline_wall_time_s"] = {"mean": float(np.nanmean(walls)),
                                                    "worst": float(np.nanmax(walls))}  # fmt: skip
            print(f"summary {board}:", summary, flush=True)
            results[kind] = {"board": str(board), "summary": summary, "seeds": per_seed}
    name = result_name("calib_rig", args.placement)
    write_result(name, {"views_per_camera": VIEWS, "placement": args.placement, "targets": TARGETS,
                        "seeds": args.seeds, "boards": merged_boards(name, results)})  # fmt: skip


if __name__ == "__main__":
    main()
