import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.lenses import FISHEYE_COEFFS, RADTAN_COEFFS, all_cameras, fisheye_camera, radtan_camera
from tests.tolerances import PROJECT_PARITY_PX, RAY_ROUND_TRIP, ROUND_TRIP_PX
from thermokit import InvalidInputError
from thermokit.camera import PinholeCamera, RadTanDistortion, make_distortion
from thermokit.sim import PANOTHERM_DISTORTION, panotherm_camera


def _points_in_view(cam: PinholeCamera, rng, n=2000) -> np.ndarray:
    """Random 3D points (1–30 m) whose pixels are inside the image."""
    w, h = cam.resolution_wh
    uv = rng.uniform([-0.5, -0.5], [w - 0.5, h - 0.5], (n, 2))
    rays = cam.unproject(uv)
    return rays * rng.uniform(1, 30, (n, 1))


@pytest.mark.parametrize("n", sorted(RADTAN_COEFFS))
def test_radtan_parity_with_opencv(n, rng):
    cam = radtan_camera(n)
    pts = _points_in_view(cam, rng)
    ref, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), cam.K, np.array(RADTAN_COEFFS[n]))
    assert np.abs(cam.project(pts) - ref.reshape(-1, 2)).max() <= PROJECT_PARITY_PX


def test_panotherm_parity_with_opencv(rng):
    cam = panotherm_camera()
    assert cam.distortion.coefficients[0] == pytest.approx(-0.4)
    assert cam.fov_deg()[0] == pytest.approx(105.0, abs=0.5)
    pts = _points_in_view(cam, rng)
    ref, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), cam.K, np.array(PANOTHERM_DISTORTION))
    assert np.abs(cam.project(pts) - ref.reshape(-1, 2)).max() <= PROJECT_PARITY_PX


def test_fisheye_parity_with_opencv(rng):
    cam = fisheye_camera()
    pts = _points_in_view(cam, rng)
    ref, _ = cv2.fisheye.projectPoints(
        pts.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), cam.K, np.array(FISHEYE_COEFFS)
    )
    assert np.abs(cam.project(pts) - ref.reshape(-1, 2)).max() <= PROJECT_PARITY_PX


@pytest.mark.parametrize("name", sorted(all_cameras()))
def test_round_trip_every_pixel(name):
    cam = all_cameras()[name]
    uv = cam.pixel_grid()
    rays, valid = cam.unproject(uv, return_valid=True)
    assert valid.all(), f"{name}: {np.count_nonzero(~valid)} pixels outside the model"
    assert np.allclose(np.linalg.norm(rays, axis=1), 1.0)
    assert np.abs(cam.project(rays) - uv).max() <= ROUND_TRIP_PX


@given(st.integers(0, 2**32 - 1))
@settings(max_examples=25, deadline=None)
def test_round_trip_random_subpixels_panotherm(seed):
    cam = panotherm_camera()
    rng = np.random.default_rng(seed)
    uv = rng.uniform([-0.5, -0.5], [319.5, 239.5], (500, 2))
    assert np.abs(cam.project(cam.unproject(uv)) - uv).max() <= ROUND_TRIP_PX


@given(st.floats(0, 0.95), st.floats(-np.pi, np.pi))
@settings(max_examples=100, deadline=None)
def test_ray_round_trip_within_field(off_axis_rad, roll_rad):
    cam = panotherm_camera()
    s = np.sin(off_axis_rad)
    ray = np.array([[s * np.cos(roll_rad), s * np.sin(roll_rad), np.cos(off_axis_rad)]])
    uv, valid = cam.project(ray, return_valid=True)
    assert valid[0]
    back = cam.unproject(uv)
    assert np.abs(back - ray).max() <= RAY_ROUND_TRIP


def test_known_values_ideal_pinhole():
    cam = PinholeCamera(np.array([[100.0, 0, 50], [0, 200, 40], [0, 0, 1]]), (100, 80))
    assert np.allclose(cam.project([[1.0, 2.0, 4.0]]), [[75.0, 140.0]])
    ray = cam.unproject([[150.0, 40.0]])
    assert np.allclose(ray, [[1 / np.sqrt(2), 0, 1 / np.sqrt(2)]])
    hfov, vfov = cam.fov_deg()
    # pixel edges at −0.5 and W − 0.5: 50.5 px left of cx, 49.5 px right of it
    assert hfov == pytest.approx(np.degrees(np.arctan(50.5 / 100) + np.arctan(49.5 / 100)))
    assert vfov == pytest.approx(np.degrees(np.arctan(40.5 / 200) + np.arctan(39.5 / 200)))


def test_from_hfov_puts_the_field_edge_on_the_image_edge():
    cam = panotherm_camera()
    ray = np.array([[np.sin(np.radians(52.5)), 0.0, np.cos(np.radians(52.5))]])
    # the ray 52.5° off-axis on the horizontal axis lands on the outer edge of the last column
    u = cam.project(ray)[0, 0]
    assert u == pytest.approx(cam.cx + cam.width / 2, abs=1e-9)


def test_empty_input_shapes():
    cam = panotherm_camera()
    assert cam.project(np.zeros((0, 3))).shape == (0, 2)
    rays, valid = cam.unproject(np.zeros((0, 2)), return_valid=True)
    assert rays.shape == (0, 3) and valid.shape == (0,)


def test_points_behind_camera():
    cam = panotherm_camera()
    pts = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
    with pytest.raises(InvalidInputError, match="2 of 3 points are behind the camera"):
        cam.project(pts)
    uv, valid = cam.project(pts, return_valid=True)
    assert valid.tolist() == [True, False, False]
    assert np.isnan(uv[1:]).all()


def test_beyond_the_fold_is_invalid():
    # k1 = −0.4 alone folds at r = 1/sqrt(1.2): rays beyond it must not project
    dist = RadTanDistortion([-0.4, 0, 0, 0, 0])
    assert dist.max_radius == pytest.approx(1 / np.sqrt(1.2), abs=1e-3)
    cam = PinholeCamera(np.array([[100.0, 0, 160], [0, 100, 120], [0, 0, 1]]), (320, 240), dist)
    _, valid = cam.project(np.array([[0.5, 0, 1.0], [1.2, 0, 1.0]]), return_valid=True)
    assert valid.tolist() == [True, False]
    with pytest.raises(InvalidInputError, match="one-to-one"):
        cam.unproject([[160 + 100 * 0.7, 120.0]])  # beyond the maximal distorted radius


def test_bad_input():
    with pytest.raises(InvalidInputError, match="zero skew"):
        PinholeCamera(np.array([[100.0, 1, 50], [0, 100, 40], [0, 0, 1]]), (100, 80))
    with pytest.raises(InvalidInputError, match="fx"):
        PinholeCamera(np.array([[-100.0, 0, 50], [0, 100, 40], [0, 0, 1]]), (100, 80))
    with pytest.raises(InvalidInputError, match=r"resolution_wh must be positive, got \(0, 10\)"):
        PinholeCamera(np.eye(3), (0, 10))
    with pytest.raises(InvalidInputError, match=r"shape \(3, 3\)"):
        PinholeCamera(np.eye(4), (10, 10))
    with pytest.raises(InvalidInputError, match="4, 5, 8, 12 or 14"):
        RadTanDistortion([0.1, 0.2, 0.3])
    with pytest.raises(InvalidInputError, match="unknown distortion model"):
        make_distortion("kannala", [0, 0, 0, 0])
    with pytest.raises(InvalidInputError, match="4 coefficients"):
        make_distortion("fisheye", [0.1])
    cam = panotherm_camera()
    with pytest.raises(InvalidInputError, match="non-finite"):
        cam.project([[np.nan, 0, 1]])
    with pytest.raises(InvalidInputError, match=r"shape \(N, 2\)"):
        cam.unproject([1.0, 2.0])
    with pytest.raises(InvalidInputError, match="folds before"):
        PinholeCamera.from_hfov((320, 240), 120, RadTanDistortion([-0.4, 0, 0, 0, 0]))
