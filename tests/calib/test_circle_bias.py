"""Circle-centre bias: the prediction against an independent raster of the circle's image.

It also checks what correcting it does to a calibration.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from thermokit.boards import BoardSpec
from thermokit.calib import BoardDetection, calibrate_detections
from thermokit.calib._circle_bias import circle_centre_bias_px
from thermokit.calib._validate import validate_detection
from thermokit.camera import PinholeCamera
from thermokit.geometry import apply_transform, transform_from
from thermokit.sim import panotherm_camera

BOARD = BoardSpec.parse("acircles:4x11:30mm")
PANOTHERM = panotherm_camera()
RASTER_STEP_PX = 0.04


def _raster_centroid(camera: PinholeCamera, cam_from_board: np.ndarray, k: int) -> np.ndarray:
    """Area centroid of circle ``k``'s image from a fine raster of pixel positions.

    Each position is unprojected and intersected with the board plane, and kept when it lands
    inside the circle.
    """
    rad = BOARD.feature_diameter_m / 2
    centre = BOARD.object_points()[k]
    rim = centre + rad * np.stack([np.cos(t := np.linspace(0, 2 * np.pi, 16)),
                                   np.sin(t), 0 * t], 1)  # fmt: skip
    box = camera.project(apply_transform(cam_from_board, rim))
    lo, hi = box.min(0) - 1.0, box.max(0) + 1.0
    uu, vv = np.meshgrid(np.arange(lo[0], hi[0], RASTER_STEP_PX),
                         np.arange(lo[1], hi[1], RASTER_STEP_PX))  # fmt: skip
    uv = np.stack([uu.ravel(), vv.ravel()], 1)
    rays = camera.unproject(uv)
    rot, t_vec = cam_from_board[:3, :3], cam_from_board[:3, 3]
    normal = rot[:, 2]
    lam = (normal @ t_vec) / (rays @ normal)
    on_board = (lam[:, None] * rays - t_vec) @ rot  # board frame
    inside = np.linalg.norm(on_board[:, :2] - centre[:2], axis=1) <= rad
    return uv[inside].mean(axis=0)


def _pose(distance_m: float, tilt_deg: tuple[float, float], uv_centre: tuple[float, float]):
    ray = PANOTHERM.unproject(np.array([uv_centre], float))[0]
    rot = Rotation.from_euler("xy", tilt_deg, degrees=True).as_matrix()
    return transform_from(rot, ray / ray[2] * distance_m - rot @ BOARD.center_m)


def test_bias_matches_the_raster_centroid_of_an_oblique_circle_at_the_image_edge() -> None:
    pose = _pose(0.35, (45.0, -30.0), (70.0, 80.0))
    uv, ok = PANOTHERM.project(apply_transform(pose, BOARD.object_points()), return_valid=True)
    assert ok.all() and PANOTHERM.in_image(uv, 8.0).all()
    bias = circle_centre_bias_px(PANOTHERM, pose, BOARD)
    for k in (0, 10, 21, 43):  # corners and middle of the pattern
        measured = _raster_centroid(PANOTHERM, pose, k) - uv[k]
        np.testing.assert_allclose(bias[k], measured, atol=0.01)
    assert np.linalg.norm(bias, axis=1).max() > 0.2  # large enough to matter


def test_no_bias_for_a_frontal_board_on_a_distortion_free_camera() -> None:
    camera = PinholeCamera(PANOTHERM.K, PANOTHERM.resolution_wh)
    pose = transform_from(np.eye(3), np.array([0, 0, 0.5]) - BOARD.center_m)
    assert np.abs(circle_centre_bias_px(camera, pose, BOARD)).max() < 1e-9
    with pytest.raises(ValueError, match="no circles"):
        circle_centre_bias_px(camera, pose, BoardSpec.parse("chess:9x6:30mm"))


def _ellipse_centre(camera: PinholeCamera, cam_from_board: np.ndarray, k: int) -> np.ndarray:
    """Centre of circle ``k``'s image through a distortion-free camera, from the exact conic.

    The conic is ``C = H⁻ᵀ Q H⁻¹`` (H the board-plane → image homography), its centre
    ``−C₂ₓ₂⁻¹ c``.
    """
    rad = BOARD.feature_diameter_m / 2
    x0, y0 = BOARD.object_points()[k, :2]
    q = np.array([[1, 0, -x0], [0, 1, -y0], [-x0, -y0, x0**2 + y0**2 - rad**2]])
    h = camera.K @ np.column_stack([cam_from_board[:3, 0], cam_from_board[:3, 1],
                                    cam_from_board[:3, 3]])  # fmt: skip
    h_inv = np.linalg.inv(h)
    c = h_inv.T @ q @ h_inv
    return -np.linalg.solve(c[:2, :2], c[:2, 2])


def test_correcting_the_bias_recovers_the_focal_length_from_ellipse_centres() -> None:
    """Close, tilted views measured at their ellipse centres: the correction restores the truth.

    Ellipse centres are what a centroid detector sees. The correction brings the calibration
    back to the truth; without it the focal length and principal point are pulled off by many
    times the noise-free error.
    """
    camera = PinholeCamera(PANOTHERM.K, PANOTHERM.resolution_wh)
    rng = np.random.default_rng(5)
    views = []
    while len(views) < 14:
        tilt = rng.uniform(-50, 50, 2)
        centre = rng.uniform([60, 50], [260, 190])
        pose = _pose(rng.uniform(0.3, 0.6), (tilt[0], tilt[1]), (centre[0], centre[1]))
        uv, ok = camera.project(apply_transform(pose, BOARD.object_points()), return_valid=True)
        if not (ok.all() and camera.in_image(uv, 6.0).all()):
            continue
        measured = np.array([_ellipse_centre(camera, pose, k) for k in range(BOARD.n_points)])
        scores = validate_detection(BOARD, measured)
        views.append(BoardDetection(BOARD, measured, camera.resolution_wh, "exact", "exact",
                                    scores, f"view {len(views)}"))  # fmt: skip
    errors = {}
    for flag in (True, False):
        res = calibrate_detections(views, "radtan5", circle_bias=flag, reject_outliers=False)
        errors[flag] = (
            abs(res.camera.fx / camera.fx - 1),
            np.hypot(res.camera.cx - camera.cx, res.camera.cy - camera.cy),
            res.rms_px,
        )
    assert errors[True][0] < 1e-4 and errors[True][1] < 0.02 and errors[True][2] < 0.005
    assert errors[False][0] > 10 * errors[True][0] or errors[False][1] > 10 * errors[True][1]
    assert errors[False][2] > 5 * errors[True][2]


def test_centres_of_large_domed_circles_are_their_area_centroids(monkeypatch) -> None:
    """Close, oblique light bulbs: the refined centres are the circles' area centroids.

    The bulbs are warmest in the middle on the board plane; the refined centres are the area
    centroids whatever the warmth inside; weighting by intensity would pull them towards the
    warm middle.
    """
    from tests.calib._drawn import render_board
    from thermokit.calib import _detect_circles, find_board

    pose = _pose(0.35, (45.0, -30.0), (70.0, 80.0))
    image, uv_true = render_board(PANOTHERM, BOARD, pose, np.random.default_rng(0),
                                  noise_counts=2.0, dome=0.5)  # fmt: skip
    area = np.array([_raster_centroid(PANOTHERM, pose, k) for k in range(BOARD.n_points)])
    assert np.linalg.norm(area - uv_true, axis=1).max() > 0.3  # the bias is there to find

    def worst_error() -> float:
        det = find_board(image, BOARD, source="domes")
        assert isinstance(det, BoardDetection) and det.method.endswith("+refined")
        return float(np.linalg.norm(det.image_points - area, axis=1).max())

    soft_area = worst_error()
    monkeypatch.setattr(_detect_circles, "AREA_MIN_RADIUS_PX", np.inf)  # intensity weights
    intensity = worst_error()
    assert soft_area < 0.08 and intensity > 2 * soft_area  # measured: 0.03, 0.35


@pytest.mark.parametrize(("view", "cid"), [(77, "cam3"), (24, "cam0")])
def test_refined_centres_are_kept_on_close_oblique_bulbs_at_the_lens_edge(view, cid) -> None:
    """Close, oblique light bulbs at the edge of the lens keep their refined centroids.

    Views of the simulated light-bulb board close and oblique at the edge of the lens (circles
    of 2–4 px radius, centroid bias 0.8–1.1 px): the refined centroids leave a local residual a
    few thousandths of a pixel above the blob detector's (the distortion's), and were dropped
    for them although the blob centres are 0.05–0.09 px RMS off against ~0.02.
    """
    from thermokit.calib import board_symmetries, find_board
    from thermokit.sim import calibration_scenario, make_renderers

    board = BoardSpec.parse("circles:5x6:50mm")
    scenario = calibration_scenario(1, board, 25)
    table = scenario.tables["board_poses"]
    pose = np.eye(4)
    for i in range(3):
        for j in range(4):
            pose[i, j] = table[f"m{i}{j}"][view]
    camera = scenario.rig[cid]
    cam_from_board = scenario.rig.cam_from_rig(cid) @ pose
    centroid = camera.project(apply_transform(cam_from_board, board.object_points()))
    centroid += circle_centre_bias_px(camera, cam_from_board, board)
    t = float(table["time_s"][view]) + 0.1
    temp = make_renderers(scenario)[cid].render(scenario.scene, scenario.world_from_cam(cid, t), t)
    noise = np.random.default_rng(0).normal(0, 0.05, temp.temperature_c.shape)
    det = find_board(temp.temperature_c + noise.astype(np.float32), board, source="bulbs")
    assert isinstance(det, BoardDetection) and det.method.endswith("+refined")
    err = min(np.sqrt(np.mean(np.sum((det.image_points[p] - centroid) ** 2, axis=1)))
              for p in board_symmetries(board))  # fmt: skip
    assert err < 0.03  # measured 0.019 and 0.013 (blob centres 0.092 and 0.046)
