"""Ground truth is right: GT points land on the rendered features, GT boxes enclose the objects.

GT points are projected with the GT camera and measured on noise-free renders; GT boxes enclose
the rendered objects.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.ndimage import map_coordinates
from scipy.spatial.transform import Rotation

from tests.tolerances import SIM_BOX_PX, SIM_CORNER_PX
from thermokit.boards import BoardSpec
from thermokit.geometry import transform_from
from thermokit.sim import (
    Box,
    Material,
    Part,
    Renderer,
    Scene,
    SceneObject,
    Sky,
    board_target,
    build_scenario,
    panotherm_camera,
    run,
)
from thermokit.sim._targets import BOARD_TEMPERATURES_C

CAM = panotherm_camera()
ROOM_C = 20.0


def _apparent(t_c: float, eps: float = 0.95) -> float:
    return eps * t_c + (1 - eps) * ROOM_C


def _render_board(text: str, euler_deg, offset_m, dist_m: float):
    spec = BoardSpec.parse(text)
    rot = Rotation.from_euler("xyz", euler_deg, degrees=True).as_matrix()
    t = np.array([offset_m[0], offset_m[1], dist_m]) - rot @ spec.center_m
    scene = Scene(sky=Sky(ROOM_C, ROOM_C), reflected_c=ROOM_C)
    scene.add(SceneObject(1, "room", (Part(Box((-5, -5, -5), (5, 5, 5)), Material(ROOM_C)),)))
    target = board_target(spec, 2, transform_from(rot, t))  # world = camera frame
    scene.add(target.obj)
    image = Renderer(CAM, supersample=8, psf_sigma_px=0.5).render(scene, np.eye(4))
    return spec, image.temperature_c, transform_from(rot, t)


def _projected_outline_centroid(cam_from_board: np.ndarray, centre: np.ndarray, r: float):
    ang = np.linspace(0, 2 * np.pi, 256, endpoint=False)
    ring = centre + r * np.stack([np.cos(ang), np.sin(ang), 0 * ang], 1)
    uv = CAM.project(ring @ cam_from_board[:3, :3].T + cam_from_board[:3, 3])
    x, y = uv[:, 0], uv[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    area = cross.sum() / 2
    return np.array(
        [((x + np.roll(x, -1)) * cross).sum(), ((y + np.roll(y, -1)) * cross).sum()]
    ) / (6 * area)


@pytest.mark.parametrize(
    ("text", "euler_deg", "offset_m", "dist_m", "check_centre"),
    [
        ("acircles:4x11:20mm", (0, 0, 0), (0.0, 0.0), 0.6, True),  # near-frontal, small
        ("circles:5x6:30mm", (0, 0, 0), (0.0, 0.0), 0.7, True),
        ("acircles:4x11:30mm", (35, -30, 10), (0.35, 0.2), 0.9, False),  # tilted, distorted
    ],
)
def test_circle_centroids(text, euler_deg, offset_m, dist_m, check_centre) -> None:
    spec, image, cam_from_board = _render_board(text, euler_deg, offset_m, dist_m)
    board_c, _feature_c = BOARD_TEMPERATURES_C[spec.kind]
    background = _apparent(board_c)
    pts = spec.object_points()
    gt = CAM.project(pts @ cam_from_board[:3, :3].T + cam_from_board[:3, 3])
    rows, cols = np.mgrid[0 : image.shape[0], 0 : image.shape[1]]
    radius = spec.feature_diameter_m / 2
    for k, (u, v) in enumerate(gt):
        outline = _projected_outline_centroid(cam_from_board, pts[k], radius)
        win_px = 0.5 * np.min(np.linalg.norm(np.delete(gt, k, 0) - gt[k], axis=1))
        sel = (rows - v) ** 2 + (cols - u) ** 2 <= win_px**2
        w = np.clip(image[sel] - background, 0, None)
        centroid = np.array([np.sum(w * cols[sel]), np.sum(w * rows[sel])]) / w.sum()
        assert np.linalg.norm(centroid - outline) < SIM_CORNER_PX, k
        if check_centre:  # small circles, frontal: the centroid is the projected centre
            assert np.linalg.norm(centroid - gt[k]) < SIM_CORNER_PX, k


@pytest.mark.parametrize(
    ("euler_deg", "offset_m"), [((0, 0, 0), (0.0, 0.0)), ((25, -20, 5), (-0.2, 0.1))]
)
def test_chessboard_corners_subpix(euler_deg, offset_m) -> None:
    spec, image, cam_from_board = _render_board("chess:9x6:40mm", euler_deg, offset_m, 0.8)
    gt = CAM.project(spec.object_points() @ cam_from_board[:3, :3].T + cam_from_board[:3, 3])
    u8 = cv2.normalize(image, None, 0, 255, cv2.NORM_MINMAX).astype(np.float32)
    start = (gt + 0.7).astype(np.float32).reshape(-1, 1, 2)  # start away from the truth
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 50, 1e-4)
    found = cv2.cornerSubPix(u8, start, (3, 3), (-1, -1), crit).reshape(-1, 2)
    assert np.max(np.linalg.norm(found - gt, axis=1)) < SIM_CORNER_PX


def _edge_line_corners(image, quad_uv, inside_c, outside_c):
    """Corners of a dark/bright quadrilateral measured from its edges.

    Half-level crossings along each side (25–75 %), lines fitted in undistorted coordinates,
    intersected. (cornerSubPix is biased on L-shaped corners by ~0.2 px under blur.)
    """
    mid = 0.5 * (inside_c + outside_c)
    centre = quad_uv.mean(0)
    lines = []
    for k in range(4):
        a, b = quad_uv[k], quad_uv[(k + 1) % 4]
        tangent = (b - a) / np.linalg.norm(b - a)
        normal = np.array([-tangent[1], tangent[0]])
        normal *= np.sign(np.dot(centre - a, normal))  # towards the inside
        offsets = np.linspace(-2.5, 2.5, 51)
        points = []
        for s in np.linspace(0.25, 0.75, 9):
            p = a + s * (b - a)
            line = p[None] + offsets[:, None] * normal[None]
            prof = map_coordinates(image, [line[:, 1], line[:, 0]], order=3)
            prof = (prof - mid) * np.sign(inside_c - outside_c)
            i = np.flatnonzero((prof[:-1] < 0) & (prof[1:] >= 0))[0]
            f = -prof[i] / (prof[i + 1] - prof[i])
            points.append(p + (offsets[i] + f * (offsets[1] - offsets[0])) * normal)
        rays = CAM.unproject(np.array(points))
        xy = rays[:, :2] / rays[:, 2:]
        c = xy.mean(0)
        _, _, vt = np.linalg.svd(xy - c)
        lines.append((c, vt[0]))
    corners = []
    for k in range(4):
        (c1, d1), (c2, d2) = lines[k - 1], lines[k]
        s = np.linalg.solve(np.stack([d1, -d2], 1), c2 - c1)
        xy = c1 + s[0] * d1
        corners.append(CAM.project(np.array([[xy[0], xy[1], 1.0]]))[0])
    return np.array(corners)


@pytest.mark.parametrize(
    ("euler_deg", "offset_m"), [((0, 0, 0), (0.0, 0.0)), ((30, -25, 10), (0.25, -0.15))]
)
def test_mask_hole_corners(euler_deg, offset_m) -> None:
    spec, image, cam_from_board = _render_board("mask:6x4:30mm", euler_deg, offset_m, 0.8)
    board_c, hole_c = BOARD_TEMPERATURES_C["mask"]
    gt = CAM.project(spec.object_points() @ cam_from_board[:3, :3].T + cam_from_board[:3, 3])
    grid = gt.reshape(2 * spec.rows, 2 * spec.cols, 2)
    worst = 0.0
    for b in range(spec.rows):
        for a in range(spec.cols):
            i, j = 2 * b, 2 * a
            quad = np.array([grid[i, j], grid[i, j + 1], grid[i + 1, j + 1], grid[i + 1, j]])
            found = _edge_line_corners(image, quad, _apparent(hole_c), _apparent(board_c))
            worst = max(worst, float(np.max(np.linalg.norm(found - quad, axis=1))))
    assert worst < SIM_CORNER_PX


@pytest.fixture(scope="module")
def blindspot_recording(tmp_path_factory):
    scenario = build_scenario("blindspot", seed=11, duration_s=0.3)
    out = tmp_path_factory.mktemp("gt") / "rec"
    return scenario, run(scenario, out)


def test_hood_marker_corners(blindspot_recording) -> None:
    scenario, rec = blindspot_recording
    corners = rec.groundtruth.corners
    sel = (corners["camera_id"] == "cam0") & (corners["frame_index"] == 0)
    assert np.all(corners["visible"][sel] == 1) and np.all(corners["target"][sel] == "hood_marker")
    t = float(corners["time_s"][sel][0])
    pose = scenario.world_from_cam("cam0", t)
    image = Renderer(CAM, supersample=4).render(scenario.scene, pose, t).temperature_c
    gt_uv = np.stack([corners["u_px"][sel], corners["v_px"][sel]], 1)
    # the written 2D corners are the projection of the written 3D corners
    pts_w = np.stack([corners[k][sel] for k in ("x_m", "y_m", "z_m")], 1)
    cam_from_world = np.linalg.inv(pose)
    np.testing.assert_allclose(
        CAM.project(pts_w @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]), gt_uv, atol=1e-6
    )
    steel, reflected = 42.0, scenario.scene.reflected_c
    black = 0.2 * steel + 0.8 * reflected
    white = 0.95 * steel + 0.05 * reflected
    found = _edge_line_corners(image, gt_uv, black, white)
    assert np.max(np.linalg.norm(found - gt_uv, axis=1)) < SIM_CORNER_PX
    u8 = cv2.normalize(image, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
    _det_corners, ids, _ = detector.detectMarkers(u8)
    assert ids is not None and 7 in ids.ravel()


def test_boxes_enclose_rendered_people(blindspot_recording) -> None:
    scenario, rec = blindspot_recording
    boxes = rec.groundtruth.boxes
    times = rec.groundtruth.table("capture_times")
    ids = {o.object_id: k for k, o in enumerate(scenario.scene.objects)}
    checked = 0
    for cid, b in boxes.items():
        renderer = Renderer(scenario.rig[cid], supersample=1, psf_sigma_px=0)
        for fi in np.unique(b["frame_index"])[:2]:
            row = (times["camera_id"] == cid) & (times["frame_index"] == fi)
            t = float(times["capture_time_s"][row][0])
            res = renderer.render(scenario.scene, scenario.world_from_cam(cid, t), t)
            for k in np.flatnonzero(b["frame_index"] == fi):
                obj_index = ids[int(b["object_id"][k])]
                rr, cc = np.nonzero(res.object_index == obj_index)
                if len(rr) < 20 or b["visibility"][k] < 0.99:
                    continue  # tiny or occluded: nothing to compare
                x0, y0, x1, y1 = b["xyxy"][k]
                pixel_box = np.array([cc.min() - 0.5, rr.min() - 0.5, cc.max() + 0.5,
                                      rr.max() + 0.5])  # fmt: skip
                pixel_box = np.clip(pixel_box, -0.5, [319.5, 239.5, 319.5, 239.5])
                assert x0 <= cc.min() and y0 <= rr.min() and x1 >= cc.max() and y1 >= rr.max()
                np.testing.assert_allclose(b["xyxy"][k], pixel_box, atol=SIM_BOX_PX)
                # independent check: the projected outline of the whole person, if in the image
                obj = scenario.scene.objects[obj_index]
                pts = [
                    part.shape.surface_samples() @ pose[:3, :3].T + pose[:3, 3]
                    for part, pose in (
                        (
                            p,
                            np.linalg.inv(scenario.world_from_cam(cid, t))
                            @ obj.world_from_object(t)
                            @ p.object_from_part,
                        )
                        for p in obj.parts
                    )
                ]
                uv, ok = scenario.rig[cid].project(np.concatenate(pts), return_valid=True)
                if ok.all() and scenario.rig[cid].in_image(uv, 1.0).all():
                    outline = np.r_[uv.min(0), uv.max(0)]
                    np.testing.assert_allclose(b["xyxy"][k], outline, atol=SIM_BOX_PX)
                checked += 1
    assert checked >= 5


def test_tracks_and_registration(blindspot_recording) -> None:
    scenario, rec = blindspot_recording
    gt = rec.groundtruth
    np.testing.assert_array_equal(gt.registration, scenario.vehicle_from_rig)
    assert gt.rig == scenario.rig
    assert set(gt.cameras) == {"cam0", "cam1", "cam2", "cam3"}
    tracks = gt.tracks
    assert {"time_s", "object_id", "class", "x_m", "y_m", "heading_rad", "height_m",
            "x_vehicle_m"} <= set(tracks)  # fmt: skip
    assert {"person", "cyclist", "car", "static_person"} <= set(tracks["class"])
    people = tracks["class"] == "person"
    dist = np.hypot(tracks["x_vehicle_m"][people], tracks["y_vehicle_m"][people])
    assert dist.min() >= 2.0 and dist.max() <= 15.0
    assert np.all((tracks["height_m"][people] > 1.5) & (tracks["height_m"][people] < 2.0))


def test_calibration_overlap_views_show_the_whole_board_in_both_cameras(tmp_path) -> None:
    scenario = build_scenario("calibration", seed=5, views=1)
    rec = run(scenario, tmp_path / "cal")
    corners = rec.groundtruth.corners
    poses = rec.groundtruth.table("board_poses")
    spec = BoardSpec.parse(rec.metadata["board"])
    for view, cams in zip(poses["view"].astype(int), poses["cameras"], strict=True):
        for cid in cams.split("+"):
            sel = (corners["camera_id"] == cid) & (corners["frame_index"] == view)
            assert sel.sum() == spec.n_points
            assert np.all(corners["visible"][sel] == 1), (view, cid)
    assert sum("+" in c for c in poses["cameras"]) == 4  # one view per neighbouring pair
