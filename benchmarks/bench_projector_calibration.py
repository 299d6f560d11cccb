"""Claim: Gray-code projector calibration: focal ≤ 0.5 %, rotation ≤ 0.1°, translation ≤ 2 mm.

Data: the workcell's projector-calibration session (``thermokit sim workcell``: a 9 × 6
chessboard, 40 mm squares, at 8 poses 1–1.6 m from the 1920 × 1200 projector, tilted
30–40°, the full Gray-code sequence + white + black per pose seen by the 1280 × 1024 colour
camera: projector defocus σ 1.2 px, 20 % ambient light, camera noise σ 2, black squares at
4 % albedo, a rod shadowing corners in some poses). Held-out seeds 200–202 (the method and
its thresholds were tried on seeds 0, 5 and 11).

Ours: corners decoded by **local homographies** (one RANSAC homography per corner, from
the decoded pixels of a patch around it; Moreno–Taubin), then ``calibrateCamera`` for
camera and projector and a joint ``stereoCalibrate``; projector ↔ depth through the RGB-D
camera's factory ``rgb_from_depth``. Baseline in the same run, on the same decoded pixels:
**one global homography per view** (all decoded pixels of the board) instead.

Errors against ``groundtruth``: focal |fx/fx_true − 1| and |fy/fy_true − 1| (the larger),
the rotation angle and translation norm of ``projector_from_depth · inv(truth)``.

    python -m benchmarks.bench_projector_calibration [--seeds 200 201 202] [--poses 8]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks._common import write_result
from thermokit.calib._projector import decode_session, solve_projector
from thermokit.calib._projector_session import open_session
from thermokit.geometry import invert_transform, rotation_angle_rad
from thermokit.sim import Workcell
from thermokit.sim._workcell_calibration import write_projector_calibration

TARGET = {"focal_rel": 0.005, "rotation_deg": 0.1, "translation_mm": 2.0}


def _errors(result: Any, cell: Workcell) -> dict[str, float]:
    truth = cell.cameras["projector"]
    p_from_d = invert_transform(cell.rig.rig_from_cam["projector"])
    delta = result.projector_from_depth @ invert_transform(p_from_d)
    k = result.projector.K
    return {
        "focal_rel": float(max(abs(k[0, 0] / truth.K[0, 0] - 1), abs(k[1, 1] / truth.K[1, 1] - 1))),
        "principal_point_px": float(np.hypot(k[0, 2] - truth.K[0, 2], k[1, 2] - truth.K[1, 2])),
        "rotation_deg": float(np.degrees(rotation_angle_rad(delta))),
        "translation_mm": float(np.linalg.norm(delta[:3, 3]) * 1e3),
        "rms_projector_px": result.rms_projector_px,
        "rms_camera_px": result.rms_camera_px,
    }


def run_seed(seed: int, poses: int, folder: Path) -> dict[str, Any]:
    cell = Workcell(seed)
    t0 = time.perf_counter()
    write_projector_calibration(cell, folder / f"s{seed}", poses)
    t_sim = time.perf_counter() - t0
    session = open_session(folder / f"s{seed}")
    t0 = time.perf_counter()
    views, wh = decode_session(session)
    t_decode = time.perf_counter() - t0
    out: dict[str, Any] = {
        "seed": seed, "poses": poses, "views": len(views), "skipped": session.skipped,
        "sim_s": t_sim, "decode_s": t_decode,
    }  # fmt: skip
    for method in ("local", "global"):
        res = solve_projector(session, views, wh, homography=method)
        out[method] = _errors(res, cell)
    ok = all(out["local"][k] <= v for k, v in TARGET.items())
    out["local_meets_target"] = ok
    print(f"seed {seed}: {len(views)} views, "
          + "; ".join(f"{m}: focal {out[m]['focal_rel'] * 100:.3f} %, rot "
                      f"{out[m]['rotation_deg']:.3f}°, trans {out[m]['translation_mm']:.2f} mm, "
                      f"RMS {out[m]['rms_projector_px']:.3f}/{out[m]['rms_camera_px']:.3f} px"
                      for m in ("local", "global")))  # fmt: skip
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[200, 201, 202])
    ap.add_argument("--poses", type=int, default=8)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_projector_") as tmp:
        runs = [run_seed(s, args.poses, Path(tmp)) for s in args.seeds]
    summary: dict[str, Any] = {}
    for m in ("local", "global"):
        summary[m] = {k: statistics.median(r[m][k] for r in runs) for k in runs[0][m]}
        summary[m]["worst"] = {k: max(r[m][k] for r in runs) for k in TARGET}
    ratio = {k: summary["global"][k] / max(summary["local"][k], 1e-12) for k in TARGET}
    print("median over seeds — local: "
          + ", ".join(f"{k} {summary['local'][k]:.4g}" for k in TARGET)
          + " | global: " + ", ".join(f"{k} {summary['global'][k]:.4g}" for k in TARGET)
          + " | global / local: "
          + ", ".join(f"{k} ×{v:.2f}" for k, v in ratio.items()))  # fmt: skip
    print(
        f"target: {TARGET}; seeds meeting it (local): "
        f"{sum(r['local_meets_target'] for r in runs)}/{len(runs)}"
    )
    write_result("bench_projector_calibration", {
        "claim": "projector calibration vs truth: focal <= 0.5 %, rotation <= 0.1 deg, "
                 "translation <= 2 mm (issue #22)",
        "target": TARGET, "seeds": args.seeds, "summary": summary,
        "baseline_over_ours": ratio, "runs": runs,
    })  # fmt: skip


if __name__ == "__main__":
    main()
