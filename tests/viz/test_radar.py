"""The radar view: pixel mapping, zones, blind sectors, trails, errors."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tests.tolerances import RADAR_DOT_PX
from thermokit import InvalidInputError
from thermokit.apps.panotherm import default_zones
from thermokit.rules import Zone
from thermokit.vehicle import DEFAULT_VEHICLE
from thermokit.viz import radar_scale_px_per_m, render_radar, track_rgb

SIZE, RANGE = 640, 20.0
MARGIN = max(36, SIZE // 16)  # the documented default


def expected_uv(x_m: float, y_m: float, size: int = SIZE, range_m: float = RANGE) -> np.ndarray:
    """The documented mapping: x forward = up, y left = left, (size/2 - margin)/range px/m.

    With the default margin max(36, size // 16).
    """
    s = (size / 2 - max(36, size // 16)) / range_m
    return np.array([size / 2 - y_m * s, size / 2 - x_m * s])


def dot_centroid(img: np.ndarray, rgb: tuple[int, int, int]) -> np.ndarray:
    """Centroid (u, v) of the largest blob of exactly ``rgb`` (the dot, not its label)."""
    mask = np.all(img == np.array(rgb, np.uint8), axis=2).astype(np.uint8)
    n, _, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
    assert n > 1, "no pixel of the track colour"
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return centroids[best]


def patch(img: np.ndarray, uv: np.ndarray, r: int = 6) -> np.ndarray:
    u, v = (round(c) for c in uv)
    return img[v - r : v + r + 1, u - r : u + r + 1].astype(np.float64)


def test_smoke_no_tracks_no_zones() -> None:
    img = render_radar(np.zeros((0, 2)), np.zeros(0, np.int64))
    assert img.shape == (SIZE, SIZE, 3) and img.dtype == np.uint8
    img[:] = 0  # the caller's copy: the cached background must not change
    again = render_radar(np.zeros((0, 2)), [])
    assert again.max() > 0
    # the car is drawn to scale: its front edge (bright outline) at x = L/2 on the axis
    front = expected_uv(DEFAULT_VEHICLE.length_m / 2, 0.0)
    column = again[:, round(front[0]), :].astype(int).sum(axis=1)
    edge_rows = np.flatnonzero(column > 500)
    assert abs(edge_rows.min() - front[1]) <= 1.5


def test_track_ahead_at_five_metres() -> None:
    img = render_radar(np.array([[5.0, 0.0]]), np.array([1]))
    uv = dot_centroid(img, track_rgb(1))
    assert np.allclose(uv, expected_uv(5.0, 0.0), atol=RADAR_DOT_PX)
    scale = (SIZE / 2 - MARGIN) / RANGE
    assert uv[1] < SIZE / 2 - (DEFAULT_VEHICLE.length_m / 2) * scale  # ahead of the car's front
    assert radar_scale_px_per_m(SIZE, RANGE, MARGIN) == pytest.approx(scale)


@pytest.mark.parametrize(("x_m", "y_m"), [(0.0, 5.0), (-8.0, -3.0), (12.5, 7.5)])
def test_track_positions_follow_the_vehicle_axes(x_m: float, y_m: float) -> None:
    img = render_radar(np.array([[x_m, y_m]]), np.array([4]), size_px=480, range_m=15.0)
    uv = dot_centroid(img, track_rgb(4))
    assert np.allclose(uv, expected_uv(x_m, y_m, 480, 15.0), atol=RADAR_DOT_PX)


def test_track_beyond_range_sits_on_the_rim() -> None:
    img = render_radar(np.array([[40.0, 0.0]]), np.array([2]))
    rim_row = expected_uv(RANGE, 0.0)[1]
    mask = np.all(img == np.array(track_rgb(2), np.uint8), axis=2)
    rows, _cols = np.nonzero(mask[:, SIZE // 2 - 12 : SIZE // 2 + 12])
    assert rows.size > 0 and np.all(np.abs(rows - rim_row) <= 8)


def test_occupied_zone_is_filled_red() -> None:
    zone = Zone("probe", np.array([[8.0, -6.0], [10.0, -6.0], [10.0, -4.0], [8.0, -4.0]]))
    centre = expected_uv(9.0, -5.0)
    free = patch(render_radar(np.zeros((0, 2)), [], [zone]), centre, 3).mean(axis=(0, 1))
    busy = patch(render_radar(np.zeros((0, 2)), [], [zone], occupied={"probe"}), centre, 3).mean(
        axis=(0, 1)
    )
    assert free[0] < 60  # dark background
    assert busy[0] > 120 and busy[0] > 2 * busy[1] and busy[0] > 2 * busy[2]


def test_default_zones_render_with_tracks_and_labels() -> None:
    zones = default_zones(DEFAULT_VEHICLE.length_m, DEFAULT_VEHICLE.width_m)
    img = render_radar(
        np.array([[-1.0, 2.0], [6.0, -3.0]]),
        np.array([3, 8]),
        zones,
        occupied=["left_blind_spot"],
        distances_m=np.array([2.2, 6.7]),
        title="PanoTherm",
    )
    left = patch(img, expected_uv(-3.5, DEFAULT_VEHICLE.width_m / 2 + 2.5), 2).mean(axis=(0, 1))
    right = patch(img, expected_uv(-3.5, -DEFAULT_VEHICLE.width_m / 2 - 2.5), 2).mean(axis=(0, 1))
    assert left[0] > 2 * right[0]  # only the occupied one is filled


def test_blind_sector_greys_only_its_azimuths() -> None:
    empty = (np.zeros((0, 2)), np.zeros(0, np.int64))
    plain = render_radar(*empty)
    ahead = render_radar(*empty, blind_sectors=[(-0.3, 0.3)])
    behind = render_radar(*empty, blind_sectors=[(3.0, -3.0)])  # wraps through pi
    front_probe, rear_probe = expected_uv(12.0, 1.2), expected_uv(-12.0, 1.2)
    assert patch(ahead, front_probe).mean() > patch(plain, front_probe).mean() + 20
    assert np.array_equal(patch(ahead, rear_probe), patch(plain, rear_probe))
    assert patch(behind, rear_probe).mean() > patch(plain, rear_probe).mean() + 20
    assert np.array_equal(patch(behind, front_probe), patch(plain, front_probe))


def test_trails_fade_towards_the_track() -> None:
    trail = np.linspace([-10.0, -10.0], [-5.0, -5.0], 20)
    img = render_radar(np.array([[-5.0, -5.0]]), np.array([2]), trails={2: trail})
    plain = render_radar(np.array([[-5.0, -5.0]]), np.array([2]))
    old, new = expected_uv(-9.5, -9.5), expected_uv(-6.0, -6.0)
    assert not np.array_equal(patch(img, old, 2), patch(plain, old, 2))
    assert patch(img, new, 2).mean() > patch(img, old, 2).mean()  # older = fainter


def test_trails_stop_at_the_outer_ring() -> None:
    outside = np.linspace([30.0, 0.0], [24.0, 0.0], 10)
    crossing = np.linspace([26.0, 3.0], [14.0, 3.0], 13)
    plain = render_radar(np.zeros((0, 2)), [])
    assert np.array_equal(render_radar(np.zeros((0, 2)), [], trails={1: outside}), plain)
    img = render_radar(np.zeros((0, 2)), [], trails={1: crossing})
    changed = np.any(img != plain, axis=2)
    rows, cols = np.nonzero(changed)
    radius = np.hypot(cols - SIZE / 2, rows - SIZE / 2)
    scale = (SIZE / 2 - MARGIN) / RANGE
    assert rows.size > 0 and radius.max() <= RANGE * scale + 2  # 2 px: line width + AA


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"tracks_xy_m": np.zeros((2, 2)), "ids": np.zeros(3, int)}, "ids must have shape"),
        ({"tracks_xy_m": np.zeros((1, 2)), "ids": np.array([0.5])}, "integers"),
        ({"tracks_xy_m": np.array([[np.nan, 0.0]]), "ids": np.array([1])}, "non-finite"),
        ({"tracks_xy_m": np.zeros((1, 3)), "ids": np.array([1])}, "shape"),
        ({"size_px": 64}, "size_px"),
        ({"range_m": 0.0}, "range_m"),
        ({"blind_sectors": [(0.0,)]}, "blind_sectors"),
        ({"distances_m": np.zeros(4)}, "distances_m"),
        ({"velocities_mps": np.zeros((3, 2))}, "velocities_mps"),
        ({"arrow_s": 0.0}, "arrow_s"),
    ],
)
def test_errors(kwargs: dict, match: str) -> None:
    args = {"tracks_xy_m": np.zeros((0, 2)), "ids": np.zeros(0, int), **kwargs}
    with pytest.raises(InvalidInputError, match=match):
        render_radar(**args)


def test_velocity_arrow_points_where_the_track_goes() -> None:
    xy, ids = np.array([[6.0, -2.0]]), np.array([3])
    plain = render_radar(xy, ids)
    # moving left (+y) at 2 m/s: the arrow ends where the track is in 1 s, at (6, 0)
    moving = render_radar(xy, ids, velocities_mps=np.array([[0.0, 2.0]]))
    rgb = np.array(track_rgb(3), np.float64)
    mid, beyond = expected_uv(6.0, -1.0), expected_uv(6.0, 1.0)
    assert np.abs(patch(moving, mid, 1) - rgb).sum(axis=2).min() < 40  # on the arrow
    assert np.abs(patch(plain, mid, 1) - rgb).sum(axis=2).min() > 120  # nothing there before
    np.testing.assert_array_equal(patch(moving, beyond, 2), patch(plain, beyond, 2))
    # standing still or unknown velocity: no arrow
    for v in ([[0.0, 0.0]], [[np.nan, np.nan]]):
        np.testing.assert_array_equal(render_radar(xy, ids, velocities_mps=np.array(v)), plain)
