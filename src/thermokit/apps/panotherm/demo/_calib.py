"""The demo's calibration session: simulate board views, calibrate each camera, then the rig.

Runs in a worker process (:func:`calibration_worker`) while the main process renders the
drive. The simulated session is :func:`thermokit.sim.calibration_scenario`; a camera records
only the views meant for it (its own views and the overlap views of its two pairs) — the
others would show the empty room. Calibration uses :mod:`thermokit.calib` only: board
detection on every frame, per-camera intrinsics, then the rig extrinsics from the overlap
views with the rig frame set by the *nominal* (design) mounting of ``cam0``
(:func:`thermokit.sim.panotherm_rig` without mounting errors), so that the rig's z axis is
about vertical as the panorama needs; the registration then fixes the rest.
"""

from __future__ import annotations

import dataclasses
import traceback
from pathlib import Path
from typing import Any

import numpy as np

from thermokit.boards import BoardSpec
from thermokit.calib import (
    BoardDetection,
    calibrate_detections,
    calibrate_rig,
    detect_views,
    reprojection_difference_px,
)
from thermokit.geometry import invert_transform, rotation_angle_rad
from thermokit.io import Recording
from thermokit.sim import calibration_scenario, panotherm_rig, run

INTRINSICS_MODEL = "radtan5"


def simulate_session(
    folder: Path, seed: int, views: int, overlap_views: int, progress, workers: int = 1
) -> Recording:
    """Render the calibration session to ``folder`` (see the module docstring).

    ``workers`` render processes (the recording does not depend on it).
    """
    scenario = calibration_scenario(seed, views=views, overlap_views=overlap_views)
    used = scenario.tables["board_poses"]["cameras"]
    for cam, schedule in scenario.schedules.items():
        scenario.schedules[cam] = [
            dataclasses.replace(t, dropped=cam not in used[i].split("+"))
            for i, t in enumerate(schedule)
        ]
    return run(scenario, folder, overwrite=True, progress=progress, workers=workers)


def _pose_error(truth: np.ndarray, estimate: np.ndarray) -> tuple[float, float]:
    """(rotation degrees, translation millimetres) of ``inv(truth) @ estimate``."""
    err = invert_transform(truth) @ estimate
    return float(np.rad2deg(rotation_angle_rad(err))), float(1e3 * np.linalg.norm(err[:3, 3]))


def calibrate_session(recording: Recording, out: Path, progress) -> dict[str, Any]:
    """Detect, calibrate, save ``out/cam*.yaml`` and ``out/rig.yaml``; compare with the truth.

    Returns a plain dict (it crosses a process boundary) with ``rig_path`` and the tables.
    """
    board = BoardSpec.parse(recording.metadata["board"])
    frames = list(recording.frames())
    detections, rejected = detect_views(
        frames, board, workers=1, progress=lambda d, t: progress("detect", d, t)
    )
    by_cam: dict[str, list[BoardDetection]] = {c: [] for c in recording.camera_ids}
    instants: dict[int, dict[str, BoardDetection]] = {}
    for d in detections:
        cam, index = d.source.split("/")
        by_cam[cam].append(d)
        instants.setdefault(int(index), {})[cam] = d
    truth = recording.groundtruth
    true_cams, true_rig = truth.cameras or {}, truth.rig
    out.mkdir(parents=True, exist_ok=True)
    cameras, intrinsics, results = {}, [], {}
    for cam in recording.camera_ids:
        res = calibrate_detections(
            by_cam[cam], INTRINSICS_MODEL, n_frames=sum(f.camera_id == cam for f in frames)
        )
        res.save(out / f"{cam}.yaml", camera_id=cam)
        cameras[cam] = res.camera
        results[cam] = res
        row: dict[str, Any] = {
            "camera": cam,
            "views": len(res.views),
            "rms_px": res.rms_px,
            "fx": res.camera.fx,
            "fy": res.camera.fy,
            "warnings": list(res.warnings),
        }
        if cam in true_cams:
            diff = reprojection_difference_px(res.camera, true_cams[cam])
            row.update(
                fx_error_px=res.camera.fx - true_cams[cam].fx,
                model_diff_median_px=float(np.nanmedian(diff)),
                model_diff_max_px=float(np.nanmax(diff)),
            )
        intrinsics.append(row)
        progress("intrinsics", len(intrinsics), len(recording.camera_ids))
    nominal = panotherm_rig().rig_from_cam[recording.camera_ids[0]]
    rig = calibrate_rig(
        list(instants.values()),
        board,
        cameras,
        recording.camera_ids[0],
        rig_from_reference=nominal,
        intrinsics={c: r for c, r in results.items() if r.covariance is not None},
    )
    rig_path = rig.save(out / "rig.yaml")
    names = recording.camera_ids
    pairs = []
    for a, b in zip(names, names[1:] + names[:1], strict=True):
        row = {
            "pair": f"{a}+{b}",
            "views": rig.pair_views.get(f"{a}+{b}", rig.pair_views.get(f"{b}+{a}", 0)),
        }
        if true_rig is not None:
            deg, mm = _pose_error(true_rig.cam_from_cam(a, b), rig.rig.cam_from_cam(a, b))
            row.update(rotation_error_deg=deg, translation_error_mm=mm)
        pairs.append(row)
    return {
        "rig_path": str(rig_path),
        "model": INTRINSICS_MODEL,
        "board": str(board),
        "frames": len(frames),
        "views_detected": len(detections),
        "frames_rejected": len(rejected),
        "intrinsics": intrinsics,
        "rig_rms_px": rig.rms_px,
        "rig_per_camera_rms_px": dict(rig.per_camera_rms_px),
        "loop_closure_deg": None
        if rig.loop_closure_after_rad is None
        else float(np.rad2deg(rig.loop_closure_after_rad)),
        "pairs": pairs,
        "rig_warnings": list(rig.warnings),
    }


def calibration_worker(
    folder: str, seed: int, views: int, overlap_views: int, queue, workers: int = 1
) -> None:
    """Process entry point: simulate (``workers`` render processes), calibrate, report.

    Reports on ``queue``.

    Messages: ``("progress", stage, done, total)``, then ``("done", result_dict)`` or
    ``("error", message, traceback)``.
    """

    def progress(stage: str, done: int, total: int) -> None:
        queue.put(("progress", stage, done, total))

    try:
        root = Path(folder)
        rec = simulate_session(
            root / "recordings" / "calibration",
            seed,
            views,
            overlap_views,
            lambda d, t: progress("simulate", d, t),
            workers,
        )
        rec = Recording.open(rec.folder)
        queue.put(("done", calibrate_session(rec, root / "calibration", progress)))
    except Exception as exc:
        queue.put(("error", f"{type(exc).__name__}: {exc}", traceback.format_exc()))
