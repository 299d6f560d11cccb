"""Registration of the rig on the vehicle: pose from bearing rays, the hood marker."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from tests import tolerances as tol
from tests.pano._synth import render_marker
from thermokit import CalibrationError, InvalidInputError, PatternNotFoundError
from thermokit.calib import (
    HoodMarker,
    camera_pixel_rays,
    detect_marker,
    register_ground_points,
    register_marker,
    solve_pose_from_rays,
)
from thermokit.camera import load_transform
from thermokit.geometry import invert_transform, rotation_angle_rad, transform_from
from thermokit.sim import (
    HOOD_MARKER_SIZE_M,
    Renderer,
    blindspot_scenario,
    panotherm_rig,
    panotherm_vehicle_from_rig,
)


def _errors(true: np.ndarray, estimate: np.ndarray) -> tuple[float, float]:
    err = invert_transform(true) @ estimate
    return float(np.linalg.norm(err[:3, 3])), float(np.rad2deg(rotation_angle_rad(err)))


def _rays_to(rig, vehicle_from_rig, points_v, camera_ids):
    """Exact rays (origins, directions, rig frame) from each point's camera to the point."""
    rig_from_vehicle = invert_transform(vehicle_from_rig)
    p_rig = points_v @ rig_from_vehicle[:3, :3].T + rig_from_vehicle[:3, 3]
    origins = np.stack([rig.rig_from_cam[c][:3, 3] for c in camera_ids])
    return origins, p_rig - origins


@pytest.fixture(scope="module")
def rig():
    return panotherm_rig(np.random.default_rng(11))


TRUE = transform_from(
    Rotation.from_euler("xyz", [0.9, -1.3, 2.2], degrees=True), (0.08, -0.05, 1.86)
)


# ----------------------------------------------------------------------------- solver
@settings(max_examples=25, deadline=None)
@given(
    rotvec=st.lists(st.floats(-0.3, 0.3), min_size=3, max_size=3),
    t=st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3),
    planar=st.booleans(),
)
def test_pose_from_exact_rays_round_trip(rig, rotvec, t, planar) -> None:
    true = transform_from(Rotation.from_rotvec(rotvec), np.add(t, (0, 0, 1.85)))
    gen = np.random.default_rng(3)
    az = gen.uniform(-np.pi, np.pi, 8)
    r = gen.uniform(3.0, 12.0, 8)
    z = np.zeros(8) if planar else gen.uniform(0.0, 1.5, 8)
    pts = np.c_[r * np.cos(az), r * np.sin(az), z]  # buckets all around the car
    cams = [rig.names[int(np.mod(np.rint(a / (np.pi / 2)), 4))] for a in az]
    origins, dirs = _rays_to(rig, true, pts, cams)
    sol = solve_pose_from_rays(pts, origins, dirs)
    trans, ang = _errors(true, sol.world_from_rig)
    assert trans < tol.POSE_FROM_RAYS_M and np.deg2rad(ang) < tol.POSE_FROM_RAYS_RAD
    assert sol.rms_rad < 1e-9


def test_ground_points_with_pixel_noise(rig) -> None:
    gen = np.random.default_rng(5)
    pts = np.array([[5, 0, 0.3], [0, 4, 0.3], [-6, 0, 0.3], [0, -4, 0.3], [4, 4, 0.3],
                    [-4, -4, 0.3]], float)  # fmt: skip
    origins, dirs, used = [], [], []
    rig_from_vehicle = invert_transform(TRUE)
    for p in pts:  # each bucket measured in the camera that sees it best, 0.2 px noise
        p_rig = rig_from_vehicle[:3, :3] @ p + rig_from_vehicle[:3, 3]
        name = max(rig.names, key=lambda n: rig.rig_from_cam[n][:3, 2] @ p_rig)
        cam_from_rig = rig.cam_from_rig(name)
        uv = rig[name].project((cam_from_rig[:3, :3] @ p_rig + cam_from_rig[:3, 3])[None])
        o, d = camera_pixel_rays(rig, name)(uv + gen.normal(0, 0.2, 2))
        origins.append(o[0])
        dirs.append(d[0])
        used.append(name)
    reg = register_ground_points(pts, np.array(origins), np.array(dirs))
    trans, ang = _errors(TRUE, reg.vehicle_from_rig)
    assert len(set(used)) == 4  # all four cameras contribute: a non-central ray set
    assert trans < 0.02 and ang < 0.2
    assert reg.method == "ground_points" and reg.n_rays == 6


def test_solver_input_errors() -> None:
    pts = np.zeros((3, 3))
    with pytest.raises(CalibrationError, match="at least 4"):
        solve_pose_from_rays(pts, pts, pts + 1)
    with pytest.raises(InvalidInputError, match="same length"):
        solve_pose_from_rays(np.zeros((4, 3)), np.zeros((5, 3)), np.ones((4, 3)))
    with pytest.raises(CalibrationError, match="coincide"):
        solve_pose_from_rays(np.zeros((4, 3)), np.zeros((4, 3)), np.ones((4, 3)))
    rng = np.random.default_rng(0)
    with pytest.raises(CalibrationError, match="6 rays"):
        solve_pose_from_rays(rng.normal(size=(5, 3)), np.zeros((5, 3)), rng.normal(size=(5, 3)))


# ----------------------------------------------------------------------------- marker
def test_marker_corners_follow_the_simulator_convention() -> None:
    # the simulator places the pattern frame (x along the rows, y down, z into the plate)
    # with vehicle_from_marker; its corners are the pattern's (0,0), (s,0), (s,s), (0,s)
    s, cx, h = HOOD_MARKER_SIZE_M, 1.75, 1.0
    vehicle_from_marker = np.array(
        [[0.0, -1, 0, cx + s / 2], [-1, 0, 0, s / 2], [0, 0, -1, h], [0, 0, 0, 1]]
    )
    local = np.array([[0, 0, 0], [s, 0, 0], [s, s, 0], [0, s, 0.0]])
    sim = local @ vehicle_from_marker[:3, :3].T + vehicle_from_marker[:3, 3]
    ours = HoodMarker(s, (cx, 0.0, h)).corners_vehicle()
    np.testing.assert_allclose(ours, sim, atol=1e-12)
    front = HoodMarker.from_front_offset(s, h, 0.5, 2.25)
    assert front.centre_vehicle_m == pytest.approx((1.75, 0.0, h))


@pytest.fixture(scope="module")
def marker_views(rig):
    marker = HoodMarker(0.4, (1.75, 0.0, 1.0))
    gen = np.random.default_rng(2)
    views = [{"cam0": render_marker(rig, "cam0", TRUE, marker.corners_vehicle(), rng=gen,
                                    psf_sigma_px=0.5)} for _ in range(2)]  # fmt: skip
    return marker, views


def test_hood_marker_registration_meets_the_targets(rig, marker_views, tmp_path) -> None:
    marker, views = marker_views
    reg = register_marker(rig, views, marker)
    trans, ang = _errors(TRUE, reg.vehicle_from_rig)
    assert trans <= tol.REGISTRATION_M and ang <= tol.REGISTRATION_DEG
    assert reg.camera_id == "cam0" and reg.n_views == 2 and reg.n_rays > 200
    assert 50 < np.rad2deg(reg.obliquity_rad) < 70
    path = reg.save(tmp_path / "registration.yaml")
    np.testing.assert_allclose(load_transform(path, "vehicle_from_rig"), reg.vehicle_from_rig,
                               atol=1e-12)  # fmt: skip


def test_detect_marker_reports_id_and_edges(rig, marker_views) -> None:
    _, views = marker_views
    obs = detect_marker(views[0]["cam0"], marker_id=7)
    assert obs.marker_id == 7 and 0.3 < obs.side_ratio < 0.6
    assert len(obs.edge_uv) == len(obs.edge_segments) > 100
    # the detector's corners are within a pixel of the true projections
    marker = HoodMarker(0.4, (1.75, 0.0, 1.0))
    cam_from_vehicle = invert_transform(TRUE @ rig.rig_from_cam["cam0"])
    true_uv = rig["cam0"].project(marker.corners_vehicle() @ cam_from_vehicle[:3, :3].T
                                  + cam_from_vehicle[:3, 3])  # fmt: skip
    assert np.abs(obs.corners_uv - true_uv).max() < 1.0
    rays = camera_pixel_rays(rig, "cam0")
    _, d = rays(obs.corners_uv)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)


def test_registration_on_the_simulator_hood_marker() -> None:
    # the blindspot scenario's own scene and rig, rendered with 8× anti-aliasing (the
    # recordings use 2×, which limits the rotation to ~0.1–0.25°: see the benchmark)
    scenario = blindspot_scenario(3, 0.1)
    md = scenario.metadata["hood_marker"]
    marker = HoodMarker(md["size_m"], (*md["centre_vehicle_m"], md["height_m"]),
                        dictionary=md["dictionary"], marker_id=md["id"])  # fmt: skip
    renderer = Renderer(scenario.rig["cam0"], supersample=8)
    image = renderer.render(scenario.scene, scenario.world_from_cam("cam0", 0.02), 0.02)
    reg = register_marker(scenario.rig, [{"cam0": image.temperature_c}], marker)
    trans, ang = _errors(scenario.vehicle_from_rig, reg.vehicle_from_rig)
    assert trans <= tol.REGISTRATION_M and ang <= tol.REGISTRATION_DEG
    np.testing.assert_allclose(scenario.vehicle_from_rig, panotherm_vehicle_from_rig())


def test_marker_not_found(rig) -> None:
    empty = {"cam0": np.full((240, 320), 20.0, np.float32)}
    with pytest.raises(PatternNotFoundError, match="not found"):
        register_marker(rig, [empty, {"cam0": None}], HoodMarker(0.4, (1.75, 0.0, 1.0)))
    with pytest.raises(PatternNotFoundError, match="not found"):
        detect_marker(empty["cam0"])


def test_marker_seen_too_obliquely(rig, marker_views) -> None:
    marker, views = marker_views
    with pytest.raises(CalibrationError, match="off its normal"):
        register_marker(rig, views, marker, max_obliquity_rad=np.deg2rad(45.0))
    with pytest.raises(CalibrationError, match="too obliquely"):
        register_marker(rig, views, marker, min_side_ratio=0.9)


def test_wrong_marker_id_is_not_found(rig, marker_views) -> None:
    _, views = marker_views
    with pytest.raises(PatternNotFoundError, match="id 3"):
        register_marker(rig, views, HoodMarker(0.4, (1.75, 0.0, 1.0), marker_id=3))


def test_hood_marker_validates() -> None:
    with pytest.raises(InvalidInputError, match="size_m"):
        HoodMarker(0.0, (1.0, 0.0, 1.0))
    with pytest.raises(InvalidInputError, match="dictionary"):
        HoodMarker(0.4, (1.0, 0.0, 1.0), dictionary="DICT_NOPE")
    with pytest.raises(InvalidInputError, match="centre_vehicle_m"):
        HoodMarker(0.4, (1.0, 0.0))  # type: ignore[arg-type]
