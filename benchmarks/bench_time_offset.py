"""Claim: the thermal ↔ RGB time offset is found to ≤ 1 ms (RGB-D frame period 33 ms).

Data: ``tests/calib/_timesim.py`` — a hot bright blob in random cyclic 3D motion seen by a
25 Hz thermal camera (160×120, 5 cm baseline, a hot static "radiator") and a 30 Hz RGB
camera (320×240), 20 s, 3 % of the frames without the blob, each camera with its own
latency and positive exponential delivery jitter (mean 3 ms), 2 % dropped frames. The true
offset is the difference of the two latencies. Held-out seeds (the method was tuned on seeds
0–3): 100–107 by default.

Ours: per stream convex-hull de-jitter → blob track → spline NCC → parabolic peak → linear-map
fine fit (``estimate_time_offset``). Baseline in the same run, on the same tracks and
de-jittered timestamps: plain integer-lag cross-correlation of the raw x, y signals
(``integer_lag_offset``). Also, de-jitter alone: hull line vs an ordinary least-squares line
(max |corrected − true capture − minimal latency| per stream), on the rendered streams
(exponential jitter) and on 900-frame heavy-tailed streams (Pareto α = 1.5, 5 % drops;
``--dejitter-only`` runs just that part).

    python -m benchmarks.bench_time_offset [--seeds 100 101 …] [--duration 20]
"""

from __future__ import annotations

import argparse
import statistics
from typing import Any

import numpy as np
from tests.calib._timesim import make_pair

from benchmarks._common import median_time_s, write_result
from thermokit.calib import (
    dejitter_timestamps,
    estimate_time_offset,
    integer_lag_offset,
    least_squares_timestamps,
    track_blob,
)


def run_seed(seed: int, duration_s: float) -> dict[str, Any]:
    rng = np.random.default_rng(seed + 1000)
    lat_t, lat_r = rng.uniform(0.0, 0.08, 2)
    pair = make_pair(seed, duration_s=duration_s, thermal_latency_s=float(lat_t),
                     rgb_latency_s=float(lat_r), jitter_s=0.003, drop_fraction=0.02,
                     missing_fraction=0.03)  # fmt: skip
    tracks, dj_err = [], {}
    for name, s, latency in (("thermal", pair.thermal, lat_t), ("rgb", pair.rgb, lat_r)):
        hull = dejitter_timestamps(s.reported_s, s.frame_indices)
        ols = least_squares_timestamps(s.reported_s, s.frame_indices)
        true = s.capture_s + latency
        dj_err[name] = {
            "hull_max_err_s": float(np.abs(hull.timestamps_s - true).max()),
            "ols_max_err_s": float(np.abs(ols.timestamps_s - true).max()),
            "hull_period_err_rel": float(hull.period_s * (25.0 if name == "thermal" else 30.0) - 1),
        }
        tracks.append(track_blob(list(zip(hull.timestamps_s, s.images, strict=True))))
    ta, tb = tracks
    res = estimate_time_offset(ta, tb)
    base = integer_lag_offset(ta, tb)
    t_ours = median_time_s(lambda: estimate_time_offset(ta, tb), runs=5, warmup=1)
    t_base = median_time_s(lambda: integer_lag_offset(ta, tb), runs=5, warmup=1)
    truth = pair.true_offset_s
    return {
        "seed": seed,
        "true_offset_s": truth,
        "ours_offset_s": res.offset_s,
        "ours_sigma_s": res.sigma_s,
        "ours_abs_err_s": abs(res.offset_s - truth),
        "ours_z": abs(res.offset_s - truth) / res.sigma_s,
        "baseline_offset_s": base,
        "baseline_abs_err_s": abs(base - truth),
        "peak_correlation": res.peak_correlation,
        "warnings": res.warnings,
        "blob_skipped": [ta.skipped, tb.skipped],
        "time_ours_s": t_ours,
        "time_baseline_s": t_base,
        "dejitter": dj_err,
    }


def dejitter_heavy_tail(seed: int, n: int = 900) -> dict[str, float]:
    """Hull vs OLS on heavy-tailed jitter: Pareto(α = 1.5) · 3 ms + 2 ms latency, 5 % drops."""
    rng = np.random.default_rng(seed)
    idx = np.arange(n)[rng.random(n) >= 0.05]
    period = 1 / 25.0 * (1 + rng.normal(0, 1e-4))
    true = 50.0 + idx * period + 0.002
    arrival = true + rng.pareto(1.5, len(idx)) * 0.003
    hull = dejitter_timestamps(arrival, idx)
    ols = least_squares_timestamps(arrival, idx)
    return {
        "hull_max_err_s": float(np.abs(hull.timestamps_s - true).max()),
        "ols_max_err_s": float(np.abs(ols.timestamps_s - true).max()),
        "hull_period_z": float(abs(hull.period_s - period) / hull.period_sigma_s),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(100, 108)))
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument(
        "--dejitter-only", action="store_true", help="only the heavy-tailed de-jitter part"
    )
    args = parser.parse_args()
    heavy = [dejitter_heavy_tail(s) for s in args.seeds]
    heavy_summary = {
        "hull_median_max_err_s": statistics.median(h["hull_max_err_s"] for h in heavy),
        "ols_median_max_err_s": statistics.median(h["ols_max_err_s"] for h in heavy),
        "hull_median_period_z": statistics.median(h["hull_period_z"] for h in heavy),
    }
    heavy_summary["error_ratio_ols_over_hull"] = (
        heavy_summary["ols_median_max_err_s"] / heavy_summary["hull_median_max_err_s"]
    )
    print("heavy-tailed de-jitter:", {k: f"{v:.4g}" for k, v in heavy_summary.items()})
    if args.dejitter_only:
        write_result("bench_dejitter_heavy_tail", {"summary": heavy_summary, "per_seed": heavy})
        return
    rows = []
    for seed in args.seeds:
        row = run_seed(seed, args.duration)
        rows.append(row)
        ours_ms, sigma_ms = row["ours_abs_err_s"] * 1e3, row["ours_sigma_s"] * 1e3
        base_ms = row["baseline_abs_err_s"] * 1e3
        print(f"seed {seed}: ours {ours_ms:.3f} ms (σ {sigma_ms:.3f}), baseline {base_ms:.2f} ms")
    ours = [r["ours_abs_err_s"] for r in rows]
    base = [r["baseline_abs_err_s"] for r in rows]
    hull = [r["dejitter"][k]["hull_max_err_s"] for r in rows for k in ("thermal", "rgb")]
    ols = [r["dejitter"][k]["ols_max_err_s"] for r in rows for k in ("thermal", "rgb")]
    summary = {
        "target_s": 1e-3,
        "ours_median_abs_err_s": statistics.median(ours),
        "ours_max_abs_err_s": max(ours),
        "baseline_median_abs_err_s": statistics.median(base),
        "baseline_max_abs_err_s": max(base),
        "error_ratio_baseline_over_ours_median": statistics.median(base) / statistics.median(ours),
        "ours_within_target": sum(e <= 1e-3 for e in ours),
        "seeds": len(rows),
        "ours_median_z": statistics.median(r["ours_z"] for r in rows),
        "time_ratio_ours_over_baseline": statistics.median(
            r["time_ours_s"] / r["time_baseline_s"] for r in rows
        ),
        "dejitter_hull_median_max_err_s": statistics.median(hull),
        "dejitter_ols_median_max_err_s": statistics.median(ols),
        "dejitter_error_ratio_ols_over_hull": statistics.median(ols) / statistics.median(hull),
    }
    for k, v in summary.items():
        print(f"{k}: {v:.6g}" if isinstance(v, float) else f"{k}: {v}")
    summary["dejitter_heavy_tail"] = heavy_summary
    write_result("bench_time_offset", {"summary": summary, "per_seed": rows,
                                       "duration_s": args.duration})  # fmt: skip


if __name__ == "__main__":
    main()
