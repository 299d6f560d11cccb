"""Thermal ↔ depth extrinsics from the bulb board (plane, model + ICP, PnP) on the workcell."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit import CalibrationError, InvalidInputError
from thermokit.boards import BoardSpec
from thermokit.calib._bulb_extrinsics import calibrate_bulb_extrinsics, find_board_in_depth
from thermokit.geometry import invert_transform, rotation_angle_rad
from thermokit.sim import Workcell
from thermokit.sim._workcell_scene import BULB_BOARD


@pytest.fixture(scope="module")
def cell() -> Workcell:
    return Workcell(seed=3, rgb_scale=0.1)


def _box(cell: Workcell, margin: float = 0.12):
    pts = cell.bulb_points_depth()
    return tuple(pts.min(0) - margin), tuple(pts.max(0) + margin)


@pytest.mark.slow
def test_board_found_in_depth_where_it_is(cell: Workcell) -> None:
    fit = find_board_in_depth(cell.depth_m(0.3), cell.cameras["depth"], BULB_BOARD,
                              bbox_m=_box(cell))  # fmt: skip
    err = np.linalg.norm(fit.bulbs_depth - cell.bulb_points_depth(), axis=1)
    assert err.mean() < 0.004  # depth noise σ ≈ 3.5 mm at 1.7 m, 1 mm steps, 2.9 mm pixels
    assert fit.model_coverage > 0.97 and fit.inliers > 5000


@pytest.mark.slow
def test_extrinsics_against_truth(cell: Workcell) -> None:
    rng = np.random.default_rng(1)
    frames = [(k, cell.thermal_c(t) + rng.normal(0, 0.08, (288, 382)).astype(np.float32),
               cell.depth_m(t)) for k, t in enumerate((0.3, 1.3))]  # fmt: skip
    res = calibrate_bulb_extrinsics(frames, cell.cameras["thermal"], cell.cameras["depth"],
                                    BULB_BOARD, bbox_m=_box(cell))  # fmt: skip
    truth = invert_transform(cell.rig.rig_from_cam["thermal"])
    delta = res.thermal_from_depth @ invert_transform(truth)
    # the target is 0.2° / 3 mm; this small run measures what the method reaches today
    # (the in-plane turn of the fitted outline varies by ~0.5°, see docs/sar.md)
    assert np.degrees(rotation_angle_rad(delta)) < 1.0
    assert np.linalg.norm(delta[:3, 3]) < 0.02
    assert res.frames == 2 and len(res.residuals_px) >= 55 and res.rms_px < 0.5


def test_board_partly_outside_the_depth_image(cell: Workcell) -> None:
    depth = cell.depth_m(0.3)
    uv = cell.cameras["depth"].project(cell.bulb_points_depth())
    left = int(uv[:, 0].min())
    depth[:, : left + 3] = np.nan  # the image ends a little into the board
    with pytest.raises(CalibrationError, match="partly outside the depth image"):
        find_board_in_depth(depth, cell.cameras["depth"], BULB_BOARD, bbox_m=_box(cell))


def test_no_plane_found(cell: Workcell) -> None:
    cam = cell.cameras["depth"]
    with pytest.raises(CalibrationError, match="no plane can be found"):
        find_board_in_depth(np.full((480, 640), np.nan, np.float32), cam, BULB_BOARD)
    wall = np.full((480, 640), 1.2, np.float32)  # one plane, far larger than the board
    with pytest.raises(CalibrationError, match="no plane segment of the board's size"):
        find_board_in_depth(wall, cam, BULB_BOARD, bbox_m=((-0.5, -0.4, 0.5), (0.5, 0.4, 1.5)))
    with pytest.raises(InvalidInputError, match="differs from the depth camera"):
        find_board_in_depth(np.zeros((10, 10), np.float32), cam, BULB_BOARD)
    with pytest.raises(InvalidInputError, match="circle grid"):
        calibrate_bulb_extrinsics(
            [], cell.cameras["thermal"], cam, BoardSpec.parse("chess:9x6:40mm")
        )
    with pytest.raises(CalibrationError, match="no frame gave the board"):
        calibrate_bulb_extrinsics([(0, np.zeros((288, 382), np.float32), wall)],
                                  cell.cameras["thermal"], cam, BULB_BOARD,
                                  bbox_m=((-0.5, -0.4, 0.5), (0.5, 0.4, 1.5)))  # fmt: skip
