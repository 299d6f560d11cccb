"""Claim: thermal ↔ depth extrinsics from natural lines reach ≤ 0.3° and ≤ 5 mm.

Data: ``tests/calib/_boxroom.py`` — a ray-cast box room with a cupboard (every face its own
temperature), a depth camera (320×240, 62°, 2 mm depth noise) and a thermal camera
(320×240, 58°, anti-aliased, 0.03 °C noise) on a rig with a random ``thermal_from_depth``
(≈1.5° rotation, ≈5 cm baseline), 3 views per seed. Held-out seeds 100–109 (the
method was tried on seeds 0–2).

Ours: ``depth_lines`` (RANSAC planes → intersections) + ``thermal_lines`` (LSD + sub-pixel
refit) → ``calibrate_from_lines`` from the identity guess (pairing, robust refinement,
re-pairing); a solution whose 1-σ exceeds 0.3° / 10 mm is refused (counted separately,
never scored as a success). Baselines in the same run: (a) the identity guess itself (what
one assumes without calibration); (b) the same pairs refined with a plain (non-robust)
linear loss and no outlier refit; ``ours_given_pairs`` isolates the detectors: pairing
from the true transform with a 3 px gate.

    python -m benchmarks.bench_extrinsics_lines [--seeds 100 …] [--views 3]
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation
from tests.calib._boxroom import make_room

from benchmarks._common import write_result
from thermokit._errors import CalibrationError
from thermokit.calib import calibrate_from_lines, depth_lines, thermal_lines
from thermokit.calib._lines import _lines_uv, _residuals, _samples
from thermokit.geometry import rotation_angle_rad, transform_from


def _errors(estimate: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    delta = np.linalg.inv(truth) @ estimate
    return float(np.degrees(rotation_angle_rad(delta))), float(np.linalg.norm(delta[:3, 3]))


def _plain_refine(seg3: np.ndarray, seg2: np.ndarray, k: np.ndarray) -> np.ndarray:
    sol = least_squares(_residuals, np.zeros(6), args=(_samples(seg3), _lines_uv(seg2), k))
    return transform_from(Rotation.from_rotvec(sol.x[:3]).as_matrix(), sol.x[3:])


def run_seed(seed: int, views: int) -> dict[str, Any]:
    room = make_room(seed, n_views=views)
    t0 = time.perf_counter()
    s3 = [depth_lines(v.depth_m, room.depth_camera) for v in room.views]
    s2 = [thermal_lines(v.thermal_c) for v in room.views]
    t_detect = time.perf_counter() - t0
    k = room.thermal_camera.K
    t0 = time.perf_counter()
    try:
        res = calibrate_from_lines(s3, s2, k)
    except CalibrationError as exc:  # refused (too weak): counted, not a wrong answer
        return {"seed": seed, "refused": str(exc), "lines_3d": [len(s) for s in s3],
                "lines_2d": [len(s) for s in s2]}  # fmt: skip
    t_solve = time.perf_counter() - t0
    ours = _errors(res.thermal_from_depth, room.thermal_from_depth)
    ident = _errors(np.eye(4), room.thermal_from_depth)
    seg3 = np.stack([s3[f][i] for f, i, _ in res.pairs])
    seg2 = np.stack([s2[f][j] for f, _, j in res.pairs])
    plain = _errors(_plain_refine(seg3, seg2, k), room.thermal_from_depth)
    given = calibrate_from_lines(s3, s2, k, room.thermal_from_depth, max_distance_px=3.0)
    given_err = _errors(given.thermal_from_depth, room.thermal_from_depth)
    return {
        "seed": seed,
        "lines_3d": [len(s) for s in s3],
        "lines_2d": [len(s) for s in s2],
        "pairs": len(res.pairs),
        "inliers": int(res.inliers.sum()),
        "rms_px": res.rms_px,
        "ours_rotation_deg": ours[0],
        "ours_translation_m": ours[1],
        "ours_rotation_sigma_deg": res.rotation_sigma_deg,
        "ours_translation_sigma_m": res.translation_sigma_m,
        "identity_rotation_deg": ident[0],
        "identity_translation_m": ident[1],
        "plain_loss_rotation_deg": plain[0],
        "plain_loss_translation_m": plain[1],
        "ours_given_pairs_rotation_deg": given_err[0],
        "ours_given_pairs_translation_m": given_err[1],
        "time_detect_s": t_detect,
        "time_solve_s": t_solve,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(100, 110)))
    parser.add_argument("--views", type=int, default=3)
    args = parser.parse_args()
    rows: list[dict[str, Any]] = []
    refused: list[dict[str, Any]] = []
    for seed in args.seeds:
        r = run_seed(seed, args.views)
        if "refused" in r:
            refused.append(r)
            print(f"seed {seed}: refused — {r['refused']}")
            continue
        rows.append(r)
        print(
            f"seed {seed}: {r['pairs']} pairs ({r['inliers']} fit), ours "
            f"{r['ours_rotation_deg']:.4f}° {r['ours_translation_m'] * 1e3:.2f} mm; plain loss "
            f"{r['plain_loss_rotation_deg']:.4f}° {r['plain_loss_translation_m'] * 1e3:.2f} mm"
        )

    def med(key: str) -> float:
        return float(statistics.median(r[key] for r in rows))

    def worst(key: str) -> float:
        return float(max(r[key] for r in rows))

    summary = {
        "target_rotation_deg": 0.3,
        "target_translation_m": 0.005,
        "seeds": len(args.seeds),
        "solved": len(rows),
        "refused_weak": len(refused),
        "within_target": sum(
            r["ours_rotation_deg"] <= 0.3 and r["ours_translation_m"] <= 0.005 for r in rows
        ),
        **{
            f"median_{k}": med(k)
            for k in (
                "ours_rotation_deg",
                "ours_translation_m",
                "plain_loss_rotation_deg",
                "plain_loss_translation_m",
                "identity_rotation_deg",
                "identity_translation_m",
            )
        },
        "max_ours_rotation_deg": worst("ours_rotation_deg"),
        "max_ours_translation_m": worst("ours_translation_m"),
        "max_plain_loss_rotation_deg": worst("plain_loss_rotation_deg"),
        "max_plain_loss_translation_m": worst("plain_loss_translation_m"),
        "translation_ratio_plain_over_ours_max": worst("plain_loss_translation_m")
        / worst("ours_translation_m"),
    }
    for k, v in summary.items():
        print(f"{k}: {v:.6g}" if isinstance(v, float) else f"{k}: {v}")
    payload = {"summary": summary, "per_seed": rows, "refused": refused, "views": args.views}
    write_result("bench_extrinsics_lines", payload)


if __name__ == "__main__":
    main()
