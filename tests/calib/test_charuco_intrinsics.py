"""Intrinsics from ChArUco views that hold different numbers of points (partial views).

Ground truth: the simulator's calibration session (placement ``partial``) and true camera;
the fast cases use the exact projections of the corners inside the image plus noise, the
slow one the simulator's renders through ``thermokit sim`` and ``thermokit calibrate``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from tests.tolerances import INTR_FOCAL_REL, INTR_PP_PX
from thermokit.boards import BoardSpec
from thermokit.calib import BoardDetection, calibrate_detections, uncertainty_grid, write_report
from thermokit.calib._validate import validate_detection
from thermokit.camera import load
from thermokit.cli import app
from thermokit.geometry import apply_transform

BOARD = BoardSpec.parse("charuco:7x5:60mm:45mm:DICT_4X4_50")
runner = CliRunner(env={"COLUMNS": "200"})


def _exact_views(seed: int, n_views: int, noise_px: float):  # type: ignore[no-untyped-def]
    from thermokit.sim import calibration_scenario

    scenario = calibration_scenario(seed, BOARD, n_views, overlap_views=0, placement="partial")
    table = scenario.tables["board_poses"]
    camera = scenario.rig["cam0"]
    rng = np.random.default_rng(seed)
    views = []
    for k, cams in enumerate(table["cameras"]):
        if cams != "cam0":
            continue
        pose = np.eye(4)
        for i in range(3):
            for j in range(4):
                pose[i, j] = table[f"m{i}{j}"][k]
        cam_from_board = scenario.rig.cam_from_rig("cam0") @ pose
        uv, ok = camera.project(apply_transform(cam_from_board, BOARD.object_points()),
                                return_valid=True)  # fmt: skip
        ids = np.flatnonzero(ok & camera.in_image(np.nan_to_num(uv, nan=-1e9), 1.0))
        if len(ids) < 6:
            continue
        seen = uv[ids] + rng.normal(0, noise_px, (len(ids), 2))
        scores = validate_detection(BOARD, seen, ids)
        views.append(BoardDetection(BOARD, seen, camera.resolution_wh, "exact", "exact",
                                    scores, f"view {k}", ids=ids))  # fmt: skip
    return camera, views


def test_views_with_different_point_counts_calibrate(tmp_path: Path) -> None:
    camera, views = _exact_views(5, 18, 0.1)
    counts = {len(v) for v in views}
    assert len(counts) > 2 and max(counts) == BOARD.n_points  # partial and whole views
    assert sum(v.partial for v in views) >= len(views) // 2
    result = calibrate_detections(views, "radtan5")
    assert len(result.views) >= len(views) - 2
    assert abs(result.camera.fx / camera.fx - 1) <= INTR_FOCAL_REL
    assert abs(result.camera.fy / camera.fy - 1) <= INTR_FOCAL_REL
    assert abs(result.camera.cx - camera.cx) <= INTR_PP_PX
    assert abs(result.camera.cy - camera.cy) <= INTR_PP_PX
    for view, mask in zip(result.views, result.point_masks, strict=True):
        assert mask.shape == (len(view),)
    # the uncertainty uses each view's own object points
    _, _, sigma = uncertainty_grid(result, 40.0)
    assert np.all(np.isfinite(sigma)) and sigma.max() < 5.0
    write_report(result, tmp_path / "report")  # the same report as for whole views
    summary = (tmp_path / "report" / "summary.md").read_text()
    assert str(BOARD) in summary
    assert (tmp_path / "report" / "uncertainty.png").stat().st_size > 0


def test_validation_of_a_partial_view_catches_a_swapped_pair() -> None:
    _, views = _exact_views(5, 9, 0.05)
    view = next(v for v in views if v.partial and len(v) >= 10)
    assert view.scores.problem() is None
    bad = view.image_points.copy()
    bad[[2, 3]] = bad[[3, 2]]
    assert validate_detection(BOARD, bad, view.ids).problem() is not None


@pytest.mark.slow
def test_cli_sim_then_calibrate_recovers_the_camera(tmp_path: Path) -> None:
    """``thermokit sim calibration --board charuco:…`` then ``thermokit calibrate intrinsics``."""
    rec = tmp_path / "rec"
    args = ["--board", str(BOARD), "--views", "15", "--placement", "partial", "--seed", "1"]
    out = runner.invoke(app, ["sim", "calibration", "-o", str(rec), *args])
    assert out.exit_code == 0, out.output
    yaml = tmp_path / "cam0.yaml"
    out = runner.invoke(app, ["calibrate", "intrinsics", str(rec), "--camera", "cam0",
                              "--board", str(BOARD), "-o", str(yaml),
                              "--report", str(tmp_path / "report")])  # fmt: skip
    assert out.exit_code == 0, out.output
    # the console counts the rejections by reason, whatever the number of corners
    assert "× grid found but rejected: fewer than 6 ChArUco corners identified\n" in out.output
    truth, est = load(rec / "groundtruth" / "cameras" / "cam0.yaml"), load(yaml)
    # measured: fx 0.19 %, fy 0.26 %, cx 0.14 px, cy 0.12 px from 11 views (seed 1)
    assert abs(est.fx / truth.fx - 1) <= 2 * INTR_FOCAL_REL
    assert abs(est.fy / truth.fy - 1) <= 2 * INTR_FOCAL_REL
    assert abs(est.cx - truth.cx) <= INTR_PP_PX
    assert abs(est.cy - truth.cy) <= INTR_PP_PX
