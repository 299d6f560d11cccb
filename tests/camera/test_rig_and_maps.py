import cv2
import numpy as np
import pytest

from tests.tolerances import UNDISTORT_MAP_PX
from thermokit import InvalidInputError
from thermokit.camera import PinholeCamera, Rig, remap_tables, undistortion_maps
from thermokit.geometry import apply_transform, invert_transform
from thermokit.sim import panotherm_camera, panotherm_rig


def test_rig_layout_and_relative_poses(rng):
    rig = panotherm_rig(rng)
    assert rig.names == ["cam0", "cam1", "cam2", "cam3"]
    yaws = rig.yaw_deg()
    for name, nominal in zip(rig.names, [0, 90, 180, -90], strict=True):
        assert abs((yaws[name] - nominal + 180) % 360 - 180) < 3
    p_cam1 = np.array([[0.1, 0.2, 3.0]])
    via_rig = apply_transform(
        rig.cam_from_rig("cam0"), apply_transform(rig.rig_from_cam["cam1"], p_cam1)
    )
    assert np.allclose(apply_transform(rig.cam_from_cam("cam0", "cam1"), p_cam1), via_rig)
    assert np.allclose(rig.cam_from_rig("cam2") @ rig.rig_from_cam["cam2"], np.eye(4))


def test_rig_errors():
    cam = panotherm_camera()
    with pytest.raises(InvalidInputError, match="same camera ids"):
        Rig({"a": cam}, {"b": np.eye(4)})
    with pytest.raises(InvalidInputError, match="at least one camera"):
        Rig({}, {})
    with pytest.raises(InvalidInputError, match="not in the rig"):
        Rig({"a": cam}, {"a": np.eye(4)})["zz"]
    with pytest.raises(InvalidInputError, match="proper rotation"):
        Rig({"a": cam}, {"a": np.diag([1.0, 1, -1, 1])})


def test_undistortion_maps_match_opencv():
    cam = panotherm_camera()
    map_x, map_y = undistortion_maps(cam)
    ref_x, ref_y = cv2.initUndistortRectifyMap(
        cam.K, cam.distortion.coefficients, np.eye(3), cam.K, cam.resolution_wh, cv2.CV_32FC1
    )
    inside = map_x >= 0
    assert inside.mean() > 0.9
    assert np.abs(map_x - ref_x)[inside].max() < UNDISTORT_MAP_PX
    assert np.abs(map_y - ref_y)[inside].max() < UNDISTORT_MAP_PX


def test_remap_tables_between_rotated_cameras_land_on_the_same_rays(rng):
    rig = panotherm_rig(rng)
    src, dst = "cam1", "cam0"
    map_x, map_y, valid = remap_tables(rig[dst], rig[src], rig.cam_from_cam(src, dst))
    # the overlap is a vertical strip at cam0's left edge
    cols = np.nonzero(valid.any(axis=0))[0]
    assert 0 < len(cols) < 80 and cols.min() == 0
    v, u = np.nonzero(valid)
    rays_dst = rig[dst].unproject(np.c_[u, v].astype(float))
    rays_src = rig[src].unproject(np.c_[map_x[v, u], map_y[v, u]].astype(np.float64))
    src_from_dst = rig.cam_from_cam(src, dst)[:3, :3]
    assert np.abs(rays_dst @ src_from_dst.T - rays_src).max() < 1e-4  # float32 maps


def test_remap_identity():
    cam = PinholeCamera(np.array([[100.0, 0, 20], [0, 100, 10], [0, 0, 1]]), (40, 20))
    map_x, map_y, valid = remap_tables(cam, cam, invert_transform(np.eye(4)))
    assert valid.all()
    u, v = np.meshgrid(np.arange(40), np.arange(20))
    assert np.allclose(map_x, u) and np.allclose(map_y, v)
