"""Claim: ChArUco boards keep the views that cut the image border; chess loses them.

On the same poses, a ChArUco board gives more views and an intrinsic calibration at least as
accurate as a checkerboard of the same squares, and its partial views are as accurate as its
whole ones.

Data: :func:`thermokit.sim.calibration_scenario` with placement ``partial`` (close, tilted
views; in the 8 edge and corner cells of a 3 × 3 image grid the board is slid 15–50 % past
the image border, the centre cell's view is whole), camera ``cam0`` (320×240, 105°, radtan5
k1 = −0.4), rendered with 0.05 °C noise. Two boards with the *same* inner corners and the
same poses (same seed: the placement depends only on the pattern's extent and points):

- ``ours``: ``charuco:7x5:60mm:45mm:DICT_4X4_50`` (6 × 4 inner corners, identified by the
  markers: partial views are kept);
- ``baseline``: ``chess:6x4:60mm`` (the same 7 × 5 squares without markers: only whole views).

Per board and seed: views found (board wholly in the image / cut by its border, from the
truth) of the views rendered, the detected corners' RMS against the true projections (the
two kinds of view apart), and the
calibration's focal-length and principal-point errors and its dense-grid difference from the
true lens (:func:`thermokit.calib.reprojection_difference_px`, mean / max). The detector's
parameters were chosen on seeds 1 and 3 (tests/calib/test_charuco.py); the default seeds
11–13 are held out.

    python -m benchmarks.bench_calib_charuco [--seeds 11 12 13] [--views 27]
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from benchmarks._common import write_result
from thermokit import CalibrationError
from thermokit.boards import BoardSpec
from thermokit.calib import (
    BoardDetection,
    calibrate_detections,
    find_board,
    reprojection_difference_px,
)
from thermokit.geometry import apply_transform

CHARUCO = "charuco:7x5:60mm:45mm:DICT_4X4_50"
CHESS = "chess:6x4:60mm"
CAMERA = "cam0"
NOISE_C = 0.05


def _pose(table: dict[str, list[Any]], k: int) -> np.ndarray:
    pose = np.eye(4)
    for i in range(3):
        for j in range(4):
            pose[i, j] = table[f"m{i}{j}"][k]
    return pose


def run_board(text: str, seed: int, views: int) -> tuple[dict[str, Any], np.ndarray]:
    from thermokit.sim import calibration_scenario, make_renderers

    spec = BoardSpec.parse(text)
    scenario = calibration_scenario(seed, spec, views, overlap_views=0, placement="partial")
    table = scenario.tables["board_poses"]
    renderer = make_renderers(scenario)[CAMERA]
    camera = scenario.rig[CAMERA]
    detections, cut, n_cut, errors = [], [], 0, {"whole": [], "cut": []}
    ks = [k for k, c in enumerate(table["cameras"]) if c == CAMERA]
    poses = np.stack([_pose(table, k) for k in ks])
    t0 = time.perf_counter()
    for k in ks:
        cam_from_board = scenario.rig.cam_from_rig(CAMERA) @ _pose(table, k)
        uv, ok = camera.project(apply_transform(cam_from_board, spec.object_points()),
                                return_valid=True)  # fmt: skip
        visible = ok & camera.in_image(np.nan_to_num(uv, nan=-1e9))
        n_cut += not visible.all()
        t = float(table["time_s"][k]) + 0.1
        temp = renderer.render(scenario.scene, scenario.world_from_cam(CAMERA, t), t)
        noise = np.random.default_rng([seed, k]).normal(0, NOISE_C, temp.temperature_c.shape)
        det = find_board((temp.temperature_c + noise).astype(np.float32), spec, source=f"v{k}")
        if not isinstance(det, BoardDetection):
            continue
        detections.append(det)
        cut.append(not visible.all())
        ids = det.ids if det.ids is not None else np.arange(spec.n_points)
        e = np.linalg.norm(det.image_points - uv[ids], axis=1)
        errors["cut" if cut[-1] else "whole"].append(e)
    elapsed = time.perf_counter() - t0
    out: dict[str, Any] = {
        "views_rendered": len(ks),
        "views_cut_by_border": n_cut,
        "found_whole": len(cut) - sum(cut),
        "found_cut": sum(cut),
        "found_with_all_corners": sum(not d.partial for d in detections),
        "points_used": int(sum(len(d) for d in detections)),
        "render_and_detect_s": elapsed,
    }
    for kind, errs in errors.items():
        if errs:
            allp = np.concatenate(errs)
            out[f"corner_rms_{kind}_px"] = float(np.sqrt(np.mean(allp**2)))
            out[f"corner_max_{kind}_px"] = float(allp.max())
    try:
        result = calibrate_detections(detections, "radtan5")
    except CalibrationError as exc:
        out["calibration"] = f"failed: {exc}"
        return out, poses
    cam = result.camera
    dense = reprojection_difference_px(cam, camera)
    out.update(
        views_used=len(result.views),
        rms_px=result.rms_px,
        fx_error_rel=float(cam.fx / camera.fx - 1),
        fy_error_rel=float(cam.fy / camera.fy - 1),
        cx_error_px=float(cam.cx - camera.cx),
        cy_error_px=float(cam.cy - camera.cy),
        dense_mean_px=float(np.nanmean(dense)),
        dense_max_px=float(np.nanmax(dense)),
    )
    return out, poses


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[11, 12, 13])
    ap.add_argument("--views", type=int, default=27, help="views per camera (cam0 is rendered)")
    args = ap.parse_args()
    per_seed: dict[str, Any] = {}
    for seed in args.seeds:
        ours, poses_a = run_board(CHARUCO, seed, args.views)
        base, poses_b = run_board(CHESS, seed, args.views)
        assert np.allclose(poses_a, poses_b), "the two boards must be seen in the same poses"
        per_seed[str(seed)] = {"ours": ours, "baseline": base}
        print(seed, {k: ours.get(k) for k in ("found_whole", "found_cut", "fx_error_rel",
                                               "dense_max_px")},
              {k: base.get(k) for k in ("found_whole", "found_cut", "fx_error_rel",
                                        "dense_max_px")})  # fmt: skip

    def summary(variant: str) -> dict[str, Any]:
        rows = [per_seed[s][variant] for s in per_seed]
        ok = [r for r in rows if "fx_error_rel" in r]
        agg: dict[str, Any] = {
            "views_found": int(sum(r["found_whole"] + r["found_cut"] for r in rows)),
            "views_rendered": int(sum(r["views_rendered"] for r in rows)),
            "calibrations": f"{len(ok)} of {len(rows)}",
        }
        if ok:
            agg["focal_error_max_rel"] = max(
                max(abs(r["fx_error_rel"]), abs(r["fy_error_rel"])) for r in ok
            )
            agg["pp_error_max_px"] = max(max(abs(r["cx_error_px"]), abs(r["cy_error_px"]))
                                         for r in ok)  # fmt: skip
            agg["dense_mean_px"] = float(np.mean([r["dense_mean_px"] for r in ok]))
            agg["dense_max_px"] = max(r["dense_max_px"] for r in ok)
        return agg

    ours, base = summary("ours"), summary("baseline")
    payload = {
        "claim": "ChArUco keeps views cut by the image border; same poses as a checkerboard",
        "boards": {"ours": CHARUCO, "baseline": CHESS},
        "placement": "partial",
        "views_per_camera": args.views,
        "seeds_held_out": args.seeds,
        "noise_c": NOISE_C,
        "summary": {
            "ours": ours,
            "baseline": base,
            "views_found_ratio": ours["views_found"] / max(base["views_found"], 1),
        },
        "per_seed": per_seed,
    }
    write_result("calib_charuco", payload)


if __name__ == "__main__":
    main()
