"""Ground calibration on the simulated parking lot: leave-one-out error per plane (issue #19).

Target: ≤ 0.1 m LOO median from ≥ 6 buckets per plane, on seeds the code was not tuned on
(it was developed on the drawn survey of tests/calib/_ground_drawn.py and one sim seed, 11).
Baseline in the same run, on the *same correspondences*: plain ``cv2.findHomography``
(method 0, least squares) on the raw blob centres — no bucket-height correction, no
RANSAC, no LM on the pixel error — with the same leave-one-out.

    python -m benchmarks.bench_ground_calibration [--seeds 21 22] [--keep DIR]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

from benchmarks._common import machine, write_result
from thermokit.calib import calibrate_ground


def baseline_loo_m(uv: np.ndarray, xyz: np.ndarray, height: np.ndarray) -> np.ndarray:
    out = np.full(len(uv), np.nan)
    for i in range(len(uv)):
        keep = np.arange(len(uv)) != i
        h, _ = cv2.findHomography(uv[keep], xyz[keep, :2], 0)
        if h is None:
            continue
        p = h @ np.r_[uv[i], 1.0]
        xy = p[:2] / p[2]
        out[i] = float(np.linalg.norm(np.r_[xy, height[:2] @ xy + height[2]] - xyz[i]))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[21, 22])
    ap.add_argument("--keep", type=Path, default=None, help="keep the simulated lots here")
    args = ap.parse_args()
    root = args.keep or Path(tempfile.mkdtemp(prefix="bench_ground_"))
    rows = []
    for seed in args.seeds:
        rec = root / f"R{seed}"
        if not (rec / "survey" / "points.csv").is_file():
            subprocess.run(
                [sys.executable, "-c", "from thermokit.cli import main; main()", "sim",
                 "parking", "--out", str(rec), "--seed", str(seed), "--duration", "1",
                 "--color-scale", "1.0", "--overwrite"],
                check=True,
            )  # fmt: skip
        gc = calibrate_ground(rec / "survey", ["thermal", "hdr", "color"], skip_bad_planes=True)
        for cid in gc.cameras:
            for name in gc.planes(cid):
                p = gc.plane(cid, name)
                inl = p.inlier
                ours = gc.loo_error_m(cid, name)
                base = baseline_loo_m(p.uv[inl], p.xyz_m[inl], p.height)
                rows.append({
                    "seed": seed, "camera": cid, "plane": name, "points": int(inl.sum()),
                    "kind": "bucket" if cid == "thermal" else "mark",
                    "rms_m": p.rms_m, "loo_median_m": float(np.nanmedian(ours)),
                    "baseline_loo_median_m": float(np.nanmedian(base)),
                })  # fmt: skip
                r = rows[-1]
                print(f"seed {seed} {cid:8s} {name:9s} n={r['points']:2d}  LOO median "
                      f"{r['loo_median_m']:.3f} m  (findHomography "
                      f"{r['baseline_loo_median_m']:.3f} m)")  # fmt: skip
    therm = [r for r in rows if r["camera"] == "thermal" and r["points"] >= 6]
    summary = {
        "thermal_planes_with_6_buckets": len(therm),
        "thermal_worst_loo_median_m": max((r["loo_median_m"] for r in therm), default=None),
        "thermal_worst_baseline_loo_median_m": max(
            (r["baseline_loo_median_m"] for r in therm), default=None
        ),
        "target_m": 0.1,
    }
    print(summary)
    path = write_result("bench_ground_calibration", {"machine": machine(), "rows": rows,
                                                      "summary": summary})  # fmt: skip
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
