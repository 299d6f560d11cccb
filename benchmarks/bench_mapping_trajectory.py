"""ATE of thermokit tracking on livingroom1_micro vs its trajectory.log, beside plain Open3D.

Claim (issue #21): on ``../shared/data/rgbd/livingroom1_micro`` (211 rendered ICL-NUIM frames;
the reference is Open3D's own reconstruction-system estimate, not ground truth) thermokit's
trajectory lies within 1 cm (ATE RMSE) of the reference, and is no worse than Open3D's plain
pipeline on the same frames.

Runs, on the same frames:

- ``thermokit`` — ``thermokit.mapping.reconstruct`` with its defaults (frame-to-frame,
  hybrid with per-frame gain normalisation, 30/20/10 iterations, depth ≤ 4 m, 1 cm voxels);
- ``thermokit f2m`` — the same odometry frame-to-model (the alternative the default was
  chosen against);
- ``open3d plain`` — Open3D's tensor ``rgbd_odometry_multi_scale`` frame-to-frame with its
  default settings (hybrid, 10/5/3 iterations, depth ≤ 3 m), poses chained.

The default (frame-to-frame vs frame-to-model) was chosen on the first half (frames 0–104);
both halves are reported, the second (105–210, its own first frame = identity) is held out.
ATE is reported unaligned (both trajectories relative to the first frame) and after a rigid
Umeyama alignment (the TUM ``evaluate_ate`` convention).

    python -m benchmarks.bench_mapping_trajectory [--frames N]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks._common import write_result

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "rgbd" / "livingroom1_micro"


def _plain_open3d(frames: list[Any]) -> tuple[np.ndarray, float]:
    import open3d as o3d

    k = o3d.core.Tensor(frames[0].camera.K)
    poses = [np.eye(4)]
    prev = None
    t0 = time.perf_counter()
    for f in frames:
        cur = o3d.t.geometry.RGBDImage(o3d.t.geometry.Image(f.rgb), o3d.t.geometry.Image(f.depth_m))
        if prev is not None:
            res = o3d.t.pipelines.odometry.rgbd_odometry_multi_scale(
                cur, prev, k, o3d.core.Tensor(np.eye(4)), 1.0
            )
            poses.append(poses[-1] @ res.transformation.numpy())
        prev = cur
    return np.array(poses), (time.perf_counter() - t0) / len(frames)


def _ate(poses: np.ndarray, index: np.ndarray, reference: Any) -> dict[str, float]:
    from thermokit.mapping import Trajectory, absolute_trajectory_error

    est = Trajectory(index / 30.0, poses, index)
    return {
        "unaligned_rmse_m": absolute_trajectory_error(est, reference)["rmse_m"],
        "aligned_rmse_m": absolute_trajectory_error(est, reference, align=True)["rmse_m"],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=211)
    args = ap.parse_args(argv)
    folder = DATA
    if not folder.is_dir():
        print(f"skipped: {DATA} is absent (real data, only on the team's machines)")
        return 0
    from thermokit.mapping import ReconstructionConfig, open_rgbd, reconstruct

    seq = open_rgbd(folder)
    frames = list(seq)[: args.frames]
    assert seq.reference is not None
    half = len(frames) // 2
    splits = {"first_half_selection": frames[:half], "second_half_held_out": frames[half:]}
    out: dict[str, Any] = {"data": str(folder), "frames": len(frames), "splits": {}}
    for name, part in splits.items():
        idx = np.array([f.frame_index for f in part])
        rows: dict[str, Any] = {}
        for label, cfg in (
            ("thermokit", ReconstructionConfig()),
            ("thermokit f2m", ReconstructionConfig(tracking="frame-to-model")),
        ):
            t0 = time.perf_counter()
            rec = reconstruct(part, cfg)
            per_frame = (time.perf_counter() - t0) / len(part)
            tracked = rec.trajectory
            rows[label] = {
                **_ate(tracked.world_from_cam, np.asarray(tracked.frame_index), seq.reference),
                "seconds_per_frame": per_frame,
                "frames_lost": rec.frames_lost,
            }
            print(name, label, rows[label], flush=True)
        poses, per_frame = _plain_open3d(part)
        rows["open3d plain"] = {**_ate(poses, idx, seq.reference), "seconds_per_frame": per_frame}
        print(name, "open3d plain", rows["open3d plain"], flush=True)
        base = rows["open3d plain"]["aligned_rmse_m"]
        for label in ("thermokit", "thermokit f2m"):
            rows[label]["aligned_ratio_to_open3d_plain"] = rows[label]["aligned_rmse_m"] / base
        out["splits"][name] = rows
    held = out["splits"]["second_half_held_out"]["thermokit"]
    out["target"] = "ATE RMSE within 1 cm of trajectory.log; no worse than Open3D plain"
    out["held_out_thermokit_aligned_cm"] = 100 * held["aligned_rmse_m"]
    out["held_out_thermokit_unaligned_cm"] = 100 * held["unaligned_rmse_m"]
    out["met_1cm_aligned"] = bool(held["aligned_rmse_m"] <= 0.01)
    write_result("bench_mapping_trajectory", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
