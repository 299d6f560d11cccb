"""Claim (issue #22): thermal ↔ depth extrinsics from the bulb board reach ≤ 0.2° and ≤ 3 mm.

Data: the workcell (``thermokit.sim.Workcell``): the 5 × 6 heated-bulb board ~1.7 m from the
depth camera (640 × 480, noise σ = 1.2 mm · z², 1 mm steps) and the thermal camera
(382 × 288, radtan lens, 0.08 °C noise); 3 frame pairs per seed (t = 0.3, 0.8, 1.3 s), the
true intrinsics. Held-out seeds 100–102 (the method was tried on seed 3).

Ours: RANSAC planes (Open3D ``segment_plane``, 8 mm voxel search) → the segment of the
board's size → the board's points at full resolution (nearer-plane rule at its foot) →
area-moment placement → in-plane outline fit → ICP → bulbs ↔ thermal circle grid → PnP,
iterated. Baseline in the same run: the area-moment placement only (no outline fit, no ICP).

    python -m benchmarks.bench_thermal_depth_board [--seeds 100 101 102]
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import numpy as np

from benchmarks._common import write_result
from thermokit._errors import CalibrationError
from thermokit.calib._bulb_extrinsics import calibrate_bulb_extrinsics
from thermokit.geometry import invert_transform, rotation_angle_rad
from thermokit.sim import Workcell
from thermokit.sim._workcell_scene import BULB_BOARD

TARGET = {"rotation_deg": 0.2, "translation_mm": 3.0}


def run_seed(seed: int) -> dict[str, Any]:
    cell = Workcell(seed, 0.1)
    rng = np.random.default_rng(seed)
    frames = [(k, cell.thermal_c(t) + rng.normal(0, 0.08, (288, 382)).astype(np.float32),
               cell.depth_m(t)) for k, t in enumerate((0.3, 0.8, 1.3))]  # fmt: skip
    truth = invert_transform(cell.rig.rig_from_cam["thermal"])
    out: dict[str, Any] = {"seed": seed}
    for name, refine in (("ours", True), ("moments_only", False)):
        t0 = time.perf_counter()
        try:
            res = calibrate_bulb_extrinsics(frames, cell.cameras["thermal"], cell.cameras["depth"],
                                            BULB_BOARD, refine=refine)  # fmt: skip
        except CalibrationError as exc:
            out[name] = {"refused": str(exc)}
            continue
        delta = res.thermal_from_depth @ invert_transform(truth)
        bulbs = np.mean([np.linalg.norm(b.bulbs_depth - cell.bulb_points_depth(), axis=1).mean()
                         for b in res.boards])  # fmt: skip
        out[name] = {"rotation_deg": float(np.degrees(rotation_angle_rad(delta))),
                     "translation_mm": float(np.linalg.norm(delta[:3, 3]) * 1e3),
                     "bulbs_3d_mm": float(bulbs * 1e3), "rms_px": res.rms_px,
                     "frames": res.frames, "time_s": time.perf_counter() - t0}  # fmt: skip
    print(f"seed {seed}: " + "; ".join(
        f"{m}: " + (f"rot {out[m]['rotation_deg']:.3f}°, trans {out[m]['translation_mm']:.2f} mm, "
                    f"bulbs {out[m]['bulbs_3d_mm']:.2f} mm" if "refused" not in out[m]
                    else "refused") for m in ("ours", "moments_only")))  # fmt: skip
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[100, 101, 102])
    args = ap.parse_args()
    runs = [run_seed(s) for s in args.seeds]
    summary = {}
    for m in ("ours", "moments_only"):
        ok = [r[m] for r in runs if "refused" not in r[m]]
        summary[m] = {k: statistics.median(r[k] for r in ok) for k in (*TARGET, "bulbs_3d_mm")}
        summary[m]["refused"] = len(runs) - len(ok)
    print("median — " + " | ".join(f"{m}: " + ", ".join(f"{k} {v:.3g}" for k, v in s.items())
                                   for m, s in summary.items()))  # fmt: skip
    write_result("bench_thermal_depth_board", {
        "claim": "thermal-depth extrinsics from the bulb board: <= 0.2 deg, <= 3 mm (issue #22)",
        "target": TARGET, "seeds": args.seeds, "summary": summary, "runs": runs,
    })  # fmt: skip


if __name__ == "__main__":
    main()
