"""Thermal ↔ depth extrinsics from natural lines (thermokit.calib, box-room ground truth)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.calib._boxroom import make_room
from tests.tolerances import LINES_ROTATION_DEG, LINES_TRANSLATION_M
from thermokit._errors import CalibrationError, InvalidInputError
from thermokit.calib import (
    calibrate_from_lines,
    calibrate_lines_extrinsics,
    depth_lines,
    pair_lines,
    ransac_planes,
    thermal_lines,
)
from thermokit.geometry import apply_transform, rotation_angle_rad, transform_from


def _errors(estimate: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    delta = np.linalg.inv(truth) @ estimate
    return float(np.degrees(rotation_angle_rad(delta))), float(np.linalg.norm(delta[:3, 3]))


@pytest.fixture(scope="module")
def room():
    r = make_room(4, n_views=3)
    segs3 = [depth_lines(v.depth_m, r.depth_camera) for v in r.views]
    segs2 = [thermal_lines(v.thermal_c) for v in r.views]
    return r, segs3, segs2


def test_detected_lines_from_identity_guess_meet_the_target(room) -> None:
    r, segs3, segs2 = room
    res = calibrate_from_lines(segs3, segs2, r.thermal_camera.K)
    rot_deg, trans_m = _errors(res.thermal_from_depth, r.thermal_from_depth)
    assert rot_deg < LINES_ROTATION_DEG
    assert trans_m < LINES_TRANSLATION_M
    assert res.inliers.sum() >= 6 and res.pairs.shape[1] == 3
    assert res.rms_px < 0.5
    assert res.rotation_sigma_deg > 0 and res.translation_sigma_m > 0


def test_depth_lines_are_true_room_edges(room) -> None:
    r, segs3, _ = room
    # every detected 3D segment lies on two of the room's / cupboard's planes (world frame)
    from tests.calib._boxroom import CUPBOARD, ROOM

    coords = np.concatenate([ROOM[0], ROOM[1], CUPBOARD[0], CUPBOARD[1]]).reshape(4, 3)
    for view, segs in zip(r.views, segs3, strict=True):
        assert len(segs) >= 2
        pts = apply_transform(view.world_from_depth, segs.reshape(-1, 3))
        d = np.abs(pts[:, None, :] - coords[None]).min(axis=1)
        on_two = np.sort(d, axis=1)[:, 1]  # second-smallest coordinate distance
        assert np.median(on_two) < 0.02


def test_exact_pairs_recover_the_transform_and_ransac_planes_fit() -> None:
    rng = np.random.default_rng(2)
    truth = transform_from(
        Rotation.from_rotvec([0.02, -0.03, 0.01]).as_matrix(), [0.05, -0.01, 0.02]
    )
    k = np.array([[300.0, 0, 160], [0, 300.0, 120], [0, 0, 1]])
    seg3 = np.stack([rng.uniform([-1, -1, 2], [1, 1, 4], 3) for _ in range(12)]).reshape(6, 2, 3)
    cam = apply_transform(truth, seg3.reshape(-1, 3)).reshape(6, 2, 3)
    uv = cam[..., :2] / cam[..., 2:] * 300.0 + np.array([160.0, 120.0])
    res = calibrate_lines_extrinsics(seg3, uv, k)
    rot_deg, trans_m = _errors(res.thermal_from_depth, truth)
    assert rot_deg < 1e-6 and trans_m < 1e-8
    pairs = pair_lines(seg3, uv[::-1], k, truth)
    assert sorted(map(tuple, pairs)) == [(i, 5 - i) for i in range(6)]
    pts = np.column_stack([rng.uniform(-1, 1, (500, 2)), rng.normal(0, 0.002, 500) + 2.0])
    planes = ransac_planes(pts, threshold_m=0.01)
    assert len(planes) == 1 and abs(abs(planes[0][0][2]) - 1) < 1e-3


def test_weakly_constrained_lines_are_refused() -> None:
    # three short, distant segments, two meeting: they fit exactly but hardly fix the transform
    k = np.array([[300.0, 0, 160], [0, 300.0, 120], [0, 0, 1]])
    seg3 = np.array([[[0, 0, 6], [0.2, 0, 6]], [[0, 0, 6], [0, 0.2, 6]],
                     [[0.1, 0.1, 6], [0.22, 0.24, 6.08]]])  # fmt: skip
    uv = seg3[..., :2] / seg3[..., 2:] * 300.0 + np.array([160.0, 120.0])
    with pytest.raises(CalibrationError, match="only weakly"):
        calibrate_lines_extrinsics(seg3, uv, k)
    loose = calibrate_lines_extrinsics(seg3, uv, k, max_rotation_sigma_deg=np.inf,
                                       max_translation_sigma_m=np.inf)  # fmt: skip
    assert loose.translation_sigma_m >= 0


def test_degenerate_and_bad_input() -> None:
    k = np.eye(3)
    par = np.array([[[0, 0, 2], [0, 1, 2]], [[1, 0, 3], [1, 1, 3]], [[-1, 0, 2], [-1, 1, 2.0]]])
    uv = np.zeros((3, 2, 2))
    uv[:, 1, 1] = 1.0
    uv[:, :, 0] = [[0], [1], [2]]
    with pytest.raises(CalibrationError, match="parallel"):
        calibrate_lines_extrinsics(par, uv, k)
    with pytest.raises(CalibrationError, match="at least 3"):
        calibrate_lines_extrinsics(par[:2], uv[:2], k)
    with pytest.raises(InvalidInputError, match="as pairs"):
        calibrate_lines_extrinsics(par, uv[:2], k)
    with pytest.raises(InvalidInputError, match=r"\(N, 2, 3\)"):
        calibrate_lines_extrinsics(np.zeros((3, 3)), uv, k)
    with pytest.raises(CalibrationError, match="--plane-threshold"):
        calibrate_from_lines(par, np.zeros((0, 2, 2)), k)
    far = np.array([[[500.0, 500.0], [600.0, 500.0]]] * 3)  # nothing near the projections
    with pytest.raises(CalibrationError, match="--pair-distance"):
        calibrate_from_lines(par, far, k)
    assert pair_lines(np.zeros((0, 2, 3)), uv, k, np.eye(4)).shape == (0, 2)
    with pytest.raises(InvalidInputError, match="thermal image"):
        thermal_lines(np.zeros((4, 4, 3)))
    from thermokit.camera import PinholeCamera

    with pytest.raises(InvalidInputError, match="depth camera's calibration"):
        depth_lines(np.ones((10, 10)), PinholeCamera.from_hfov((20, 10), 60.0))
    assert depth_lines(
        np.full((10, 20), np.nan), PinholeCamera.from_hfov((20, 10), 60.0)
    ).shape == (0, 2, 3)
