"""The one vehicle description (``thermokit.vehicle``): validation, simulated car, marker."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit import InvalidInputError
from thermokit.camera import PinholeCamera
from thermokit.sim import CAR_LENGTH_M, CAR_WIDTH_M, Renderer, Scene, Stationary, build_scenario
from thermokit.sim import car as sim_car
from thermokit.vehicle import (
    BELT_HEIGHT_FRACTION,
    DEFAULT_HOOD_MARKER,
    DEFAULT_VEHICLE,
    HoodMarkerPlacement,
    VehicleShape,
)

_TOP_DOWN_HEIGHT_M = 40.0


@pytest.fixture(scope="module")
def blindspot():
    return build_scenario("blindspot", seed=0, duration_s=2.0)


def test_defaults_and_boxes() -> None:
    v = VehicleShape()
    assert v == DEFAULT_VEHICLE
    assert (v.length_m, v.width_m, v.height_m) == (4.5, 1.8, 1.45)
    assert v.belt_height_m == pytest.approx(BELT_HEIGHT_FRACTION * 1.45)
    assert v.cabin_x_m == pytest.approx((-0.38 * 4.5, 0.07 * 4.5))
    (lo, hi), (cab_lo, cab_hi) = v.boxes()
    for corner in (lo, hi, cab_lo, cab_hi):
        assert corner.shape == (3,) and corner.dtype == np.float64
    np.testing.assert_allclose(lo, [-2.25, -0.9, 0.0])
    np.testing.assert_allclose(hi, [2.25, 0.9, v.belt_height_m])
    np.testing.assert_allclose(cab_lo, [-1.71, -0.82, 0.0])
    np.testing.assert_allclose(cab_hi, [0.315, 0.82, 1.45])
    assert v.hood_xyxy_m() == pytest.approx((0.315, -0.9, 2.25, 0.9))
    # a custom car scales its default cabin and belt
    big = VehicleShape(5.0, 2.0, 2.0)
    assert big.belt_height_m == pytest.approx(1.38) and big.cabin_x_m == pytest.approx((-1.9, 0.35))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"length_m": 0.0}, "length_m"),
        ({"width_m": -1.0}, "width_m"),
        ({"height_m": float("nan")}, "height_m"),
        ({"belt_height_m": 2.0}, "belt_height_m"),
        ({"belt_height_m": 0.0}, "belt_height_m"),
        ({"cabin_x_m": (0.5, 0.2)}, "cabin_x_m"),
        ({"cabin_x_m": (-3.0, 0.2)}, "cabin_x_m"),
        ({"cabin_inset_m": 0.9}, "cabin_inset_m"),
        ({"cabin_inset_m": -0.1}, "cabin_inset_m"),
    ],
)
def test_vehicle_shape_refuses_bad_dimensions(kwargs, match) -> None:
    with pytest.raises(InvalidInputError, match=match):
        VehicleShape(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"size_m": 0.0}, "size_m"),
        ({"height_m": -1.0}, "height_m"),
        ({"centre_xy_m": (1.0, 2.0, 3.0)}, "centre_xy_m"),
        ({"centre_xy_m": (np.inf, 0.0)}, "centre_xy_m"),
        ({"marker_id": -1}, "marker_id"),
        ({"marker_id": True}, "marker_id"),
    ],
)
def test_marker_placement_refuses_bad_values(kwargs, match) -> None:
    good = {"size_m": 0.4, "centre_xy_m": (1.75, 0.0), "height_m": 1.0}
    with pytest.raises(InvalidInputError, match=match):
        HoodMarkerPlacement(**{**good, **kwargs})


def test_the_marker_sits_on_the_hood() -> None:
    m = DEFAULT_HOOD_MARKER
    m.check_on_hood(DEFAULT_VEHICLE)  # does not raise
    corners = m.corners_vehicle_m()
    assert corners.shape == (4, 3)
    x0, y0, x1, y1 = DEFAULT_VEHICLE.hood_xyxy_m()
    assert np.all((corners[:, 0] > x0) & (corners[:, 0] < x1))
    assert np.all((corners[:, 1] > y0) & (corners[:, 1] < y1))
    # just above the bonnet (the simulator's hood zone ends 1 cm above the belt line)
    assert DEFAULT_VEHICLE.hood_height_m < m.height_m < DEFAULT_VEHICLE.hood_height_m + 0.01
    for bad in (
        HoodMarkerPlacement(0.4, (0.3, 0.0), m.height_m),  # on the windscreen
        HoodMarkerPlacement(0.4, (2.2, 0.0), m.height_m),  # over the front edge
        HoodMarkerPlacement(0.4, (1.75, 0.8), m.height_m),  # over the side
        HoodMarkerPlacement(0.4, (1.75, 0.0), 0.5),  # below the bonnet
    ):
        with pytest.raises(InvalidInputError, match="not on the bonnet"):
            bad.check_on_hood(DEFAULT_VEHICLE)


def test_vehicle_from_marker_puts_the_pattern_corners_at_the_corners() -> None:
    m = DEFAULT_HOOD_MARKER
    pose = m.vehicle_from_marker()
    assert pose.shape == (4, 4)
    np.testing.assert_allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(pose[:3, :3]) == pytest.approx(1.0)
    assert pose[:3, 2] == pytest.approx([0.0, 0.0, -1.0])  # z into the bonnet
    s = m.size_m
    pattern = np.array([[0, 0, 0, 1], [s, 0, 0, 1], [s, s, 0, 1], [0, s, 0, 1.0]])
    got = (pattern @ pose.T)[:, :3]
    want = m.corners_vehicle_m()
    assert sorted(map(tuple, np.round(got, 9))) == sorted(map(tuple, np.round(want, 9)))


def test_the_simulator_reads_the_vehicle_description(blindspot) -> None:
    assert (DEFAULT_VEHICLE.length_m, DEFAULT_VEHICLE.width_m) == (CAR_LENGTH_M, CAR_WIDTH_M)
    md = blindspot.metadata
    assert (md["car_length_m"], md["car_width_m"], md["car_height_m"]) == (
        DEFAULT_VEHICLE.length_m, DEFAULT_VEHICLE.width_m, DEFAULT_VEHICLE.height_m,
    )  # fmt: skip
    hm = md["hood_marker"]
    m = DEFAULT_HOOD_MARKER
    assert (hm["size_m"], tuple(hm["centre_vehicle_m"]), hm["height_m"]) == (
        m.size_m, m.centre_xy_m, m.height_m,
    )  # fmt: skip
    assert (hm["dictionary"], hm["id"]) == (m.dictionary, m.marker_id)
    marker = next(t for t in blindspot.targets if t.name == "hood_marker")
    np.testing.assert_array_equal(marker.obj.fixed_pose, m.vehicle_from_marker())
    ego = marker.obj.parent
    assert ego is not None and ego.class_name == "car"
    # the ego's body boxes: the description's footprint, belt, cabin rear, inset and roof
    body, cabin = ego.parts[0].shape, ego.parts[1].shape
    v = DEFAULT_VEHICLE
    assert v.cabin_x_m is not None
    assert body.lo[:2] == pytest.approx((-v.length_m / 2, -v.width_m / 2))
    assert body.hi == pytest.approx((v.length_m / 2, v.width_m / 2, v.hood_height_m))
    assert cabin.lo == pytest.approx(
        (v.cabin_x_m[0], -v.width_m / 2 + v.cabin_inset_m, v.hood_height_m)
    )
    assert cabin.hi[1:] == pytest.approx((v.width_m / 2 - v.cabin_inset_m, v.height_m))
    # the rendered windscreen starts 1.5 cm behind the description's (kept: renders unchanged)
    assert abs(cabin.hi[0] - v.cabin_x_m[1]) <= 0.02


def _top_down_extent_m(length_m: float, width_m: float) -> tuple[float, float]:
    """Length and width of a simulated car measured on a render straight from above."""
    cam = PinholeCamera.from_hfov((400, 400), 14.0)
    scene = Scene()
    scene.add(sim_car(1, Stationary(0.0, 0.0, 0.0), length_m=length_m, width_m=width_m))
    # camera x = world x, y = world −y, z = world −z (looking down), 40 m up
    world_from_cam = np.array(
        [[1.0, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, _TOP_DOWN_HEIGHT_M], [0, 0, 0, 1]]
    )
    hit = Renderer(cam, supersample=1, psf_sigma_px=0.0).render(scene, world_from_cam, 0.0)
    car = hit.object_index == 0
    row, col = round(cam.cy), round(cam.cx)  # the centre lines y = 0 and x = 0
    # the silhouette's outer edge is the top of the lower body (belt line)
    metres_per_px = (_TOP_DOWN_HEIGHT_M - BELT_HEIGHT_FRACTION * DEFAULT_VEHICLE.height_m) / cam.fx
    return car[row].sum() * metres_per_px, car[:, col].sum() * metres_per_px


def test_the_rendered_footprint_matches_the_description() -> None:
    length, width = _top_down_extent_m(DEFAULT_VEHICLE.length_m, DEFAULT_VEHICLE.width_m)
    px = (_TOP_DOWN_HEIGHT_M - DEFAULT_VEHICLE.hood_height_m) / PinholeCamera.from_hfov(
        (400, 400), 14.0
    ).fx
    assert length == pytest.approx(DEFAULT_VEHICLE.length_m, abs=1.5 * px)
    assert width == pytest.approx(DEFAULT_VEHICLE.width_m, abs=1.5 * px)
    # the measurement sees a different car as different (it can fail)
    longer, _ = _top_down_extent_m(DEFAULT_VEHICLE.length_m + 0.3, DEFAULT_VEHICLE.width_m)
    assert longer == pytest.approx(DEFAULT_VEHICLE.length_m + 0.3, abs=1.5 * px)
