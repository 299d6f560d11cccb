"""Circle centres measured again with windows shaped by a known projection."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit.boards import BoardSpec
from thermokit.calib import BoardDetection, board_symmetries, calibrate_detections, find_board
from thermokit.calib._circle_bias import circle_centre_bias_px
from thermokit.calib._detect_circles import refine_centres, remeasure_centres
from thermokit.calib._remeasure import projection_jacobians, remeasured_views
from thermokit.camera import PinholeCamera
from thermokit.geometry import apply_transform, transform_from

BOARD = BoardSpec.parse("circles:5x6:50mm")
CORNER_VIEW = 83  # seed 2, cam3: the board in the lower right image corner, oblique
#: where the blob detector put that view's corner circle on the recording, from its centroid
BLOB_OFFSET_PX = np.array([-0.21, -0.10])


def test_projection_jacobian_of_a_frontal_board_on_a_pinhole() -> None:
    f, z = 200.0, 1.5
    cam = PinholeCamera(np.array([[f, 0, 160.0], [0, f, 120.0], [0, 0, 1]]), (320, 240))
    pose = transform_from(np.eye(3), (-0.1, -0.1, z))
    jac = projection_jacobians(cam, pose, BOARD.object_points())
    np.testing.assert_allclose(jac, np.broadcast_to(np.eye(2) * f / z, jac.shape), rtol=1e-6)


@pytest.fixture(scope="module")
def corner_views():
    """Detections of cam3's single-camera views of the simulated light-bulb board (seed 2).

    Through the simulated sensor (14-bit counts, noise, AGC), with the true camera and poses.
    """
    from thermokit.sim import calibration_scenario, make_renderers

    scenario = calibration_scenario(2, BOARD, 25)
    table = scenario.tables["board_poses"]
    camera = scenario.rig["cam3"]
    renderer = make_renderers(scenario)["cam3"]
    sensor, schedule = scenario.sensors["cam3"], scenario.schedules["cam3"]
    views, poses = {}, {}
    for view in range(75, 100):  # cam3's own views
        pose = np.eye(4)
        for i in range(3):
            for j in range(4):
                pose[i, j] = table[f"m{i}{j}"][view]
        timing = schedule[view]
        t = timing.capture_s
        temp = renderer.render(scenario.scene, scenario.world_from_cam("cam3", t), t).temperature_c
        det = find_board(sensor.capture(temp, timing).frame, BOARD, source=f"cam3/{view}")
        if isinstance(det, BoardDetection):
            views[view] = det
            poses[view] = scenario.rig.cam_from_rig("cam3") @ pose
    return views, poses, camera


def test_the_corner_circle_is_remeasured_with_the_true_projection(corner_views) -> None:
    """The circle nearest the image corner, started where the blob detector put it (0.23 px off).

    On the recording's frame, windows from the neighbours' homography hold it there, windows
    from the true projection bring it onto its centroid.
    """
    views, poses, camera = corner_views
    det, pose = views[CORNER_VIEW], poses[CORNER_VIEW]
    assert det.image is not None and det.method.endswith("+refined")
    truth = camera.project(apply_transform(pose, BOARD.object_points()))
    perm = min(board_symmetries(BOARD),
               key=lambda p: float(np.sum((det.image_points[p] - truth) ** 2)))  # fmt: skip
    corner = int(np.argmin(np.linalg.norm(det.image_points - [319.0, 239.0], axis=1)))
    start = det.image_points.copy()
    start[corner] += BLOB_OFFSET_PX
    bright = det.preprocessing.endswith("-inverted")
    near = refine_centres(det.image, start, BOARD, bright=bright)
    pose_own = _pose_in_detection_order(camera, pose, perm)
    affines = projection_jacobians(camera, pose_own, BOARD.object_points())
    known = remeasure_centres(det.image, start, BOARD, affines, bright=bright)
    centroid = _true_centroids(camera, pose)[np.argsort(perm)]
    assert np.linalg.norm(near[corner] - centroid[corner]) > 0.15  # measured 0.24
    assert np.linalg.norm(known[corner] - centroid[corner]) < 0.05  # measured 0.005
    again = remeasured_views([det], [det], [pose_own], camera)
    assert again is not None and again[0].method.endswith("+remeasured")


def _true_centroids(camera, pose) -> np.ndarray:
    truth = camera.project(apply_transform(pose, BOARD.object_points()))
    return truth + circle_centre_bias_px(camera, pose, BOARD)


def _pose_in_detection_order(camera, pose, perm) -> np.ndarray:
    """The board pose for the detection's point order (a board symmetry of the true one)."""
    import cv2

    obj = BOARD.object_points()
    img = camera.project(apply_transform(pose, obj))[perm]  # truth in the detection's order
    dist = camera.distortion.coefficients
    ok, rvec, tvec = cv2.solvePnP(obj, img, camera.K, dist, flags=cv2.SOLVEPNP_ITERATIVE)
    assert ok
    return transform_from(cv2.Rodrigues(rvec)[0], tvec.ravel())


def test_calibration_remeasures_views_that_carry_their_frame(corner_views) -> None:
    views, _, _ = corner_views
    dets = list(views.values())
    result = calibrate_detections(dets, "radtan5")
    assert sum(v.method.endswith("+remeasured+unbiased") for v in result.views) >= 0.5 * len(dets)
    plain = calibrate_detections(dets, "radtan5", remeasure=False)
    assert not any("+remeasured" in v.method for v in plain.views)
    frameless = [BoardDetection(d.board, d.image_points, d.resolution_wh, d.preprocessing,
                                d.method, d.scores, d.source) for d in dets]  # fmt: skip
    assert not any("+remeasured" in v.method for v in calibrate_detections(frameless).views)


@pytest.mark.parametrize(
    ("spec", "radius_px", "measured"),
    [("circles:5x6:50mm", 1.2, True),  # 2.4 px between the circles' edges
     ("acircles:4x11:30mm", 1.2, False),  # 1.8 px: crowded, the spot fits stay
     ("acircles:4x11:30mm", 2.5, True)],  # centroids already at detection
)  # fmt: skip
def test_which_views_are_measured_again(spec: str, radius_px: float, measured: bool) -> None:
    from thermokit.calib._remeasure import _measurable
    from thermokit.calib._validate import validate_detection

    board = BoardSpec.parse(spec)
    scale = radius_px / (board.feature_diameter_m / 2)  # px per metre, frontal view
    uv = 50.0 + scale * board.object_points()[:, :2]
    det = BoardDetection(board, uv, (320, 240), "stretch", "blobs+refined",
                         validate_detection(board, uv), "v")  # fmt: skip
    assert _measurable(det) is measured
