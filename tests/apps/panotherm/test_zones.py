"""Zones, default car zones and the ZoneMonitor stage (enter / leave with hysteresis)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from thermokit import InvalidInputError
from thermokit.apps.panotherm import Zone, ZoneMonitor, default_zones, zones_from_polygons
from thermokit.detect import Detections
from thermokit.sim import CAR_LENGTH_M, CAR_WIDTH_M
from thermokit.track import Tracks, TrackState

SQUARE = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
# an L shape: the square [0, 2]² without its top-right quarter [1, 2]²
ELL = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.0, 2.0]])


def ground(ids: list[int], xy: list[tuple[float, float]]) -> Detections:
    n = len(ids)
    return Detections(
        np.tile(np.array([[0.0, 0.0, 1.0, 1.0]], np.float32), (n, 1)),
        tracker_id=np.array(ids, np.int64),
        data={"ground_xy_m": np.array(xy, np.float64).reshape(n, 2)},
    )


# --- Zone -------------------------------------------------------------------------------------


def test_zone_contains_known_points() -> None:
    zone = Zone("sq", SQUARE)
    inside = zone.contains([[1.0, 1.0], [0.1, 1.9], [2.5, 1.0], [-0.1, 1.0], [1.0, 3.0]])
    assert inside.tolist() == [True, True, False, False, False]
    assert zone.area_m2 == pytest.approx(4.0)


def test_zone_concave_notch_is_outside() -> None:
    zone = Zone("ell", ELL)
    assert zone.contains([[0.5, 1.5], [1.5, 0.5], [1.5, 1.5]]).tolist() == [True, True, False]
    assert zone.area_m2 == pytest.approx(3.0)


def test_zone_matches_opencv_point_polygon_test(rng: np.random.Generator) -> None:
    poly = np.array([[0.0, 0.0], [4.0, -1.0], [5.0, 3.0], [2.0, 1.5], [0.5, 4.0]])
    pts = rng.uniform(-1.0, 6.0, (500, 2))
    signed = np.array(
        [cv2.pointPolygonTest(poly.astype(np.float32), (float(x), float(y)), True) for x, y in pts]
    )
    away = np.abs(signed) > 1e-3  # edge points may fall either way
    assert np.array_equal(Zone("p", poly).contains(pts)[away], signed[away] > 0)


def test_zone_no_points_and_closed_ring() -> None:
    zone = Zone("sq", np.vstack([SQUARE, SQUARE[:1]]))  # first vertex repeated at the end
    assert len(zone.polygon_xy_m) == 4
    assert zone.contains(np.zeros((0, 2))).shape == (0,)
    with pytest.raises(ValueError, match="read-only"):
        zone.polygon_xy_m[0, 0] = 5.0


@pytest.mark.parametrize(
    ("polygon", "match"),
    [
        ([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]], "degenerate"),
        ([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, 0.0]], "degenerate"),
        ([[0.0, 0.0], [1.0, 0.0]], "at least 3"),
        ([[0.0, 0.0], [1.0, np.nan], [0.0, 1.0]], "non-finite"),
        ([0.0, 1.0, 2.0], "shape"),
    ],
)
def test_zone_rejects_bad_polygons(polygon: list, match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        Zone("bad", np.array(polygon))


def test_zone_rejects_empty_name() -> None:
    with pytest.raises(InvalidInputError, match="non-empty"):
        Zone("", SQUARE)


def test_zones_from_polygons() -> None:
    zones = zones_from_polygons([("a", SQUARE.tolist()), ("b", ELL)])
    assert [z.name for z in zones] == ["a", "b"]


# --- default_zones ------------------------------------------------------------------------------


def test_default_zones_known_points() -> None:
    zones = {z.name: z for z in default_zones(CAR_LENGTH_M, CAR_WIDTH_M)}
    assert set(zones) == {"left_blind_spot", "right_blind_spot", "front", "rear"}
    hx, hy = CAR_LENGTH_M / 2, CAR_WIDTH_M / 2
    probes = {
        "left_blind_spot": (-1.0, hy + 1.0),  # beside the rear door, left (y > 0)
        "right_blind_spot": (-1.0, -hy - 1.0),
        "front": (hx + 1.0, 0.0),
        "rear": (-hx - 1.0, 0.0),
    }
    for name, xy in probes.items():
        hits = [other for other, z in zones.items() if z.contains([xy])[0]]
        assert hits == [name]
    # the car itself and far away are in no zone
    for xy in [(0.0, 0.0), (hx - 0.1, hy - 0.1), (30.0, 0.0), (0.0, hy + 10.0)]:
        assert not any(z.contains([xy])[0] for z in zones.values())


def test_default_zones_do_not_overlap() -> None:
    zones = default_zones(CAR_LENGTH_M, CAR_WIDTH_M)
    g = np.linspace(-12.0, 12.0, 241) + 0.013  # off the zone edges
    pts = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    count = sum(z.contains(pts).astype(int) for z in zones)
    assert count.max() == 1


def test_default_zones_errors() -> None:
    with pytest.raises(InvalidInputError, match="car_length_m"):
        default_zones(0.0, 1.8)
    with pytest.raises(InvalidInputError, match="mirror_from_front_m"):
        default_zones(4.5, 1.8, mirror_from_front_m=5.0)


# --- ZoneMonitor --------------------------------------------------------------------------------


def test_enter_then_leave_gives_exactly_one_of_each() -> None:
    monitor = ZoneMonitor([Zone("sq", SQUARE)], enter_frames=3, leave_frames=2)
    xs = [-1.0, 0.5, 1.0, 1.5, 1.8, 1.0, 3.0, 4.0, 5.0, 6.0]  # inside for frames 1..5
    events = []
    for k, x in enumerate(xs):
        events += monitor.update(ground([7], [(x, 1.0)]), time_s=0.1 * k)
        if k == 3:
            assert monitor.occupied == ("sq",)
            assert monitor.occupants() == {"sq": (7,)}
    assert [(e.kind, e.zone, e.tracker_id) for e in events] == [
        ("enter", "sq", 7),
        ("leave", "sq", 7),
    ]
    assert events[0].time_s == pytest.approx(0.3)  # third frame inside (k = 1, 2, 3)
    assert events[1].time_s == pytest.approx(0.7)  # second frame outside (k = 6, 7)
    assert events[0].position_xy_m == (1.5, 1.0)
    assert monitor.occupied == ()


def test_hysteresis_ignores_flicker_on_the_edge() -> None:
    monitor = ZoneMonitor([Zone("sq", SQUARE)], enter_frames=3, leave_frames=3)
    events = []
    for k, x in enumerate([1.9, 2.1, 1.9, 1.95, 2.1, 1.9, 2.05]):  # never 3 in a row inside
        events += monitor.update(ground([1], [(x, 1.0)]), k)
    assert events == []
    for k, x in enumerate([1.0, 1.0, 1.0, 2.5, 1.0, 2.5, 2.5, 1.0]):  # in, then short exits
        events += monitor.update(ground([1], [(x, 1.0)]), 10 + k)
    assert [e.kind for e in events] == ["enter"]


def test_lost_track_leaves_after_leave_frames() -> None:
    monitor = ZoneMonitor([Zone("sq", SQUARE)], enter_frames=1, leave_frames=2)
    assert [e.kind for e in monitor.update(ground([4], [(1.0, 1.0)]), 0.0)] == ["enter"]
    assert monitor.update(ground([], []), 1.0) == []
    events = monitor.update(ground([], []), 2.0)
    assert [(e.kind, e.tracker_id, e.position_xy_m) for e in events] == [("leave", 4, None)]


def test_two_tracks_two_zones_and_ignored_rows() -> None:
    zones = [Zone("a", SQUARE), Zone("b", SQUARE + np.array([5.0, 0.0]))]
    monitor = ZoneMonitor(zones, enter_frames=1, leave_frames=1)
    dets = ground([1, 2, -1, 3], [(1.0, 1.0), (6.0, 1.0), (1.0, 1.0), (np.nan, np.nan)])
    events = monitor.update(dets, 0.0)
    assert [(e.kind, e.zone, e.tracker_id) for e in events] == [
        ("enter", "a", 1),
        ("enter", "b", 2),
    ]
    assert monitor.occupants() == {"a": (1,), "b": (2,)}
    monitor.reset()
    assert monitor.occupied == ()


def test_tracks_currency_and_tentative_tracks() -> None:
    m = 2
    tracks = Tracks(
        0.0,
        np.array([10, 11]),
        np.array([TrackState.CONFIRMED, TrackState.TENTATIVE], np.int8),
        np.array([[1.0, 1.0], [1.5, 1.5]]),
        np.zeros((m, 2)),
        np.tile(np.eye(4), (m, 1, 1)),
        np.array([5, 1]),
        np.zeros(m, np.int64),
    )
    events = ZoneMonitor([Zone("sq", SQUARE)], enter_frames=1).update(tracks, 0.0)
    assert [(e.kind, e.tracker_id) for e in events] == [("enter", 10)]


def test_no_zones_no_tracks() -> None:
    monitor = ZoneMonitor([])
    assert monitor.update(ground([], []), 0.0) == []
    assert monitor.update(ground([1], [(0.0, 0.0)]), 0.1) == []
    assert monitor.occupied == ()
    assert monitor.occupants() == {}
    assert ZoneMonitor([Zone("sq", SQUARE)]).update(Tracks.empty(), 0.0) == []


def test_monitor_errors() -> None:
    with pytest.raises(InvalidInputError, match="unique"):
        ZoneMonitor([Zone("a", SQUARE), Zone("a", ELL)])
    with pytest.raises(InvalidInputError, match="enter_frames"):
        ZoneMonitor([], enter_frames=0)
    with pytest.raises(InvalidInputError, match="Zone objects"):
        ZoneMonitor([SQUARE])  # type: ignore[list-item]
    monitor = ZoneMonitor([Zone("a", SQUARE)])
    no_ground = Detections(np.zeros((1, 4), np.float32), tracker_id=np.array([1]))
    with pytest.raises(InvalidInputError, match=r"ground_xy_m.*Localizer"):
        monitor.update(no_ground, 0.0)
    with pytest.raises(InvalidInputError, match="repeated ids"):
        monitor.update(ground([1, 1], [(1.0, 1.0), (1.2, 1.0)]), 0.0)
    with pytest.raises(InvalidInputError, match="time_s"):
        monitor.update(ground([], []), float("nan"))
