"""The ZoneMonitor stage: enter / leave (hysteresis), dwell, count and line crossings."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit import InvalidInputError
from thermokit.detect import Detections
from thermokit.rules import NO_TRACK, Event, Line, Zone, ZoneMonitor
from thermokit.thermal import FrameInfo
from thermokit.track import Tracks, TrackState

SQUARE = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
ELL = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.0, 2.0]])
# along +x from (0, 0) to (4, 0): its left side (in) is y > 0
GATE = Line("gate", np.array([[0.0, 0.0], [4.0, 0.0]]))


def ground(ids: list[int], xy: list[tuple[float, float]]) -> Detections:
    n = len(ids)
    return Detections(
        np.tile(np.array([[0.0, 0.0, 1.0, 1.0]], np.float32), (n, 1)),
        tracker_id=np.array(ids, np.int64),
        data={"ground_xy_m": np.array(xy, np.float64).reshape(n, 2)},
    )


def at(index: int, time_s: float) -> FrameInfo:
    return FrameInfo(index, time_s)


def run(monitor: ZoneMonitor, frames: list[list[tuple[int, float, float]]], dt: float = 0.25):
    """Feed ``(track_id, x, y)`` rows per update, update k at time k·dt; all events."""
    events: list[Event] = []
    for k, rows in enumerate(frames):
        dets = ground([r[0] for r in rows], [(r[1], r[2]) for r in rows])
        events += monitor.update(dets, at(k, k * dt))
    return events


# --- enter / leave ------------------------------------------------------------------------------


def test_enter_then_leave_gives_exactly_one_of_each() -> None:
    monitor = ZoneMonitor([Zone("sq", SQUARE)], enter_frames=3, leave_frames=2)
    xs = [-1.0, 0.5, 1.0, 1.5, 1.8, 1.0, 3.0, 4.0, 5.0, 6.0]  # inside for frames 1..5
    events = []
    for k, x in enumerate(xs):
        events += monitor.update(ground([7], [(x, 1.0)]), at(k, 0.1 * k))
        if k == 3:
            assert monitor.occupied == ("sq",)
            assert monitor.occupants() == {"sq": (7,)}
    assert [(e.kind, e.rule, e.track_id) for e in events] == [
        ("enter", "sq", 7),
        ("leave", "sq", 7),
    ]
    assert events[0].time_s == pytest.approx(0.3)  # third frame inside (k = 1, 2, 3)
    assert events[1].time_s == pytest.approx(0.7)  # second frame outside (k = 6, 7)
    assert events[0].position_xy_m == (1.5, 1.0)  # where it was when confirmed
    assert events[1].position_xy_m == (4.0, 1.0)
    assert events[0].frame == "vehicle" and events[0].attributes == {}
    assert monitor.occupied == ()


def test_former_zone_event_names_still_read() -> None:
    (event,) = ZoneMonitor([Zone("sq", SQUARE)], enter_frames=1).update(
        ground([3], [(1.0, 1.0)]), at(0, 2.0)
    )
    assert (event.zone, event.tracker_id) == ("sq", 3)


def test_hysteresis_ignores_flicker_on_the_edge() -> None:
    monitor = ZoneMonitor([Zone("sq", SQUARE)], enter_frames=3, leave_frames=3)
    events = []
    for k, x in enumerate([1.9, 2.1, 1.9, 1.95, 2.1, 1.9, 2.05]):  # never 3 in a row inside
        events += monitor.update(ground([1], [(x, 1.0)]), at(k, k))
    assert events == []
    for k, x in enumerate([1.0, 1.0, 1.0, 2.5, 1.0, 2.5, 2.5, 1.0]):  # in, then short exits
        events += monitor.update(ground([1], [(x, 1.0)]), at(10 + k, 10 + k))
    assert [e.kind for e in events] == ["enter"]


def test_lost_track_leaves_after_leave_frames() -> None:
    monitor = ZoneMonitor([Zone("sq", SQUARE)], enter_frames=1, leave_frames=2)
    assert [e.kind for e in monitor.update(ground([4], [(1.0, 1.0)]), at(0, 0.0))] == ["enter"]
    assert monitor.update(ground([], []), at(1, 1.0)) == []
    events = monitor.update(ground([], []), at(2, 2.0))
    assert [(e.kind, e.track_id, e.position_xy_m) for e in events] == [("leave", 4, None)]


def test_two_tracks_two_zones_and_ignored_rows() -> None:
    zones = [Zone("a", SQUARE), Zone("b", SQUARE + np.array([5.0, 0.0]))]
    monitor = ZoneMonitor(zones, enter_frames=1, leave_frames=1)
    dets = ground([1, 2, -1, 3], [(1.0, 1.0), (6.0, 1.0), (1.0, 1.0), (np.nan, np.nan)])
    events = monitor.update(dets, at(0, 0.0))
    assert [(e.kind, e.rule, e.track_id) for e in events] == [
        ("enter", "a", 1),
        ("enter", "b", 2),
    ]
    assert monitor.occupants() == {"a": (1,), "b": (2,)}
    monitor.reset()
    assert monitor.occupied == ()


def test_nan_position_counts_as_outside() -> None:
    # inside, then its position is NaN twice (not observed): with leave_frames = 2 it leaves,
    # with no position to report
    monitor = ZoneMonitor([Zone("sq", SQUARE)], enter_frames=1, leave_frames=2)
    events = run(monitor, [[(5, 1.0, 1.0)], [(5, np.nan, np.nan)], [(5, np.nan, 1.0)]])
    assert [(e.kind, e.time_s, e.position_xy_m) for e in events] == [
        ("enter", 0.0, (1.0, 1.0)),
        ("leave", 0.5, None),
    ]


def test_tracks_currency_tentative_tracks_and_their_timestamp() -> None:
    m = 2
    tracks = Tracks(
        4.5,
        np.array([10, 11]),
        np.array([TrackState.CONFIRMED, TrackState.TENTATIVE], np.int8),
        np.array([[1.0, 1.0], [1.5, 1.5]]),
        np.zeros((m, 2)),
        np.tile(np.eye(4), (m, 1, 1)),
        np.array([5, 1]),
        np.zeros(m, np.int64),
    )
    events = ZoneMonitor([Zone("sq", SQUARE)], enter_frames=1).update(tracks)
    assert [(e.kind, e.track_id, e.time_s) for e in events] == [("enter", 10, 4.5)]
    # a FrameInfo, when given, stamps the events instead
    events = ZoneMonitor([Zone("sq", SQUARE)], enter_frames=1).update(tracks, at(9, 7.0))
    assert [e.time_s for e in events] == [7.0]


def test_no_zones_no_tracks() -> None:
    monitor = ZoneMonitor([])
    assert monitor.update(ground([], []), at(0, 0.0)) == []
    assert monitor.update(ground([1], [(0.0, 0.0)]), at(1, 0.1)) == []
    assert monitor.occupied == ()
    assert monitor.occupants() == {}
    full = ZoneMonitor([Zone("sq", SQUARE)], [GATE], dwell_s=1.0, count_threshold=1)
    assert full.update(Tracks.empty()) == []
    assert full.update(ground([], []), at(0, 0.0)) == []


# --- dwell --------------------------------------------------------------------------------------


def test_dwell_fires_once_per_stay_at_the_threshold() -> None:
    # updates every 0.25 s; inside for k = 0..6 (t = 0 .. 1.5), out for k = 7, 8, in again
    # from k = 9 (t = 2.25) to k = 14 (t = 3.5)
    monitor = ZoneMonitor([Zone("sq", SQUARE)], enter_frames=1, leave_frames=2, dwell_s=1.0)
    inside, outside = [(8, 1.0, 1.0)], [(8, 5.0, 1.0)]
    events = run(monitor, [inside] * 7 + [outside] * 2 + [inside] * 6)
    kinds = [(e.kind, e.time_s) for e in events]
    assert kinds == [
        ("enter", 0.0),
        ("dwell", 1.0),  # t - t_enter = 1.0 >= dwell_s: once, not again at 1.25, 1.5
        ("leave", 2.0),  # second update outside (k = 8)
        ("enter", 2.25),
        ("dwell", 3.25),  # a new stay, a new dwell
    ]
    dwell = events[1]
    assert dwell.track_id == 8 and dwell.rule == "sq"
    assert dwell.attributes == {"dwell_s": 1.0}
    assert dwell.position_xy_m == (1.0, 1.0)


def test_dwell_counts_from_the_confirmed_enter_and_needs_the_whole_time() -> None:
    # enter_frames = 3: inside from t = 0, enter confirmed at t = 0.5; dwell_s = 0.6 → at
    # t = 1.25 (first update with t - 0.5 >= 0.6); a second track stays only 0.5 s: no dwell
    monitor = ZoneMonitor([Zone("sq", SQUARE)], enter_frames=3, leave_frames=1, dwell_s=0.6)
    frames = [[(1, 1.0, 1.0), (2, 1.5, 1.5)]] * 4 + [[(1, 1.0, 1.0)]] * 3
    events = run(monitor, frames)
    assert [(e.kind, e.track_id, e.time_s) for e in events] == [
        ("enter", 1, 0.5),
        ("enter", 2, 0.5),
        ("leave", 2, 1.0),
        ("dwell", 1, 1.25),
    ]
    assert events[-1].attributes["dwell_s"] == pytest.approx(0.75)


# --- count --------------------------------------------------------------------------------------


def test_count_crosses_the_threshold_up_and_down() -> None:
    monitor = ZoneMonitor([Zone("sq", SQUARE)], enter_frames=1, leave_frames=1, count_threshold=2)
    frames = [
        [(1, 0.5, 0.5)],  # 1 inside
        [(1, 0.5, 0.5), (2, 1.5, 0.5)],  # 2: reaches the threshold
        [(1, 0.5, 0.5), (2, 1.5, 0.5), (3, 1.0, 1.5)],  # 3: still above, no event
        [(3, 1.0, 1.5)],  # 1: below again
        [],  # 0: already below, no event
    ]
    events = [e for e in run(monitor, frames) if e.kind == "count"]
    assert [(e.time_s, e.track_id, e.position_xy_m) for e in events] == [
        (0.25, NO_TRACK, None),
        (0.75, NO_TRACK, None),
    ]
    assert events[0].attributes == {
        "count": 2,
        "previous": 1,
        "threshold": 2,
        "direction": "up",
        "track_ids": (1, 2),
    }
    assert events[1].attributes == {
        "count": 1,
        "previous": 3,
        "threshold": 2,
        "direction": "down",
        "track_ids": (3,),
    }


def test_count_follows_the_hysteresis_and_comes_after_the_zone_events() -> None:
    # threshold 1 = the zone became occupied / free; membership needs 2 updates each way
    monitor = ZoneMonitor([Zone("sq", SQUARE)], enter_frames=2, leave_frames=2, count_threshold=1)
    events = run(monitor, [[(4, 1.0, 1.0)]] * 2 + [[]] * 2)
    assert [(e.kind, e.time_s, e.attributes.get("direction")) for e in events] == [
        ("enter", 0.25, None),
        ("count", 0.25, "up"),
        ("leave", 0.75, None),
        ("count", 0.75, "down"),
    ]


# --- line crossings ----------------------------------------------------------------------------


def test_track_crossing_a_line_both_ways() -> None:
    monitor = ZoneMonitor(lines=[GATE])
    walk = [(1.0, -1.0), (1.0, -0.5), (1.0, 0.5), (2.0, 1.5), (3.0, -0.5)]
    events = run(monitor, [[(6, x, y)] for x, y in walk])
    assert [(e.kind, e.rule, e.track_id, e.time_s) for e in events] == [
        ("cross", "gate", 6, 0.5),  # (1, -0.5) → (1, 0.5): right to left
        ("cross", "gate", 6, 1.0),  # (2, 1.5) → (3, -0.5): left to right
    ]
    assert [e.attributes["direction"] for e in events] == ["in", "out"]
    assert events[0].position_xy_m == (1.0, 0.0)
    assert events[1].position_xy_m == pytest.approx((2.75, 0.0))  # 1.5 / 2 of the way


def test_crossing_needs_consecutive_observations() -> None:
    monitor = ZoneMonitor(lines=[GATE])
    # track 1 is missing at k = 1, track 2's position is NaN at k = 1: neither crossing counts;
    # track 3 appears on the far side (no earlier position): nothing
    frames = [
        [(1, 1.0, -1.0), (2, 2.0, -1.0)],
        [(2, np.nan, np.nan)],
        [(1, 1.0, 1.0), (2, 2.0, 1.0), (3, 3.0, 1.0)],
        [(1, 1.0, -1.0), (2, 2.0, 1.0), (3, 3.0, 1.0)],  # now track 1 does cross, "out"
    ]
    events = run(monitor, frames)
    assert [(e.track_id, e.attributes["direction"]) for e in events] == [(1, "out")]


def test_crossings_of_two_tracks_sorted_by_id_and_zones_first() -> None:
    monitor = ZoneMonitor([Zone("sq", SQUARE)], [GATE], enter_frames=1, leave_frames=1)
    frames = [
        [(9, 0.5, -1.0), (2, 3.0, -1.0)],
        [(9, 0.5, 0.5), (2, 3.0, 1.0)],  # both cross "in"; 9 also enters the square
    ]
    events = run(monitor, frames)
    assert [(e.kind, e.track_id) for e in events] == [("enter", 9), ("cross", 2), ("cross", 9)]


def test_site_frame_monitor() -> None:
    yard = Zone("yard", SQUARE * 10.0, frame="site")
    fence = Line("fence", np.array([[0.0, 30.0], [20.0, 30.0]]), frame="site")
    monitor = ZoneMonitor([yard], [fence], frame="site", enter_frames=1)
    events = run(monitor, [[(1, 10.0, 10.0)], [(1, 10.0, 35.0)]])
    assert [(e.kind, e.frame) for e in events] == [("enter", "site"), ("cross", "site")]
    assert events[1].attributes == {"direction": "in"}  # fence points +x: y > 30 is in


# --- errors -------------------------------------------------------------------------------------


def test_geometry_from_another_frame_is_refused() -> None:
    yard = Zone("yard", SQUARE, frame="site")
    with pytest.raises(InvalidInputError, match=r"frame 'vehicle' but 'yard' \('site'\)"):
        ZoneMonitor([yard])
    with pytest.raises(InvalidInputError, match=r"'gate' \('vehicle'\).*one monitor per frame"):
        ZoneMonitor([yard], [GATE], frame="site")
    with pytest.raises(InvalidInputError, match="frame name"):
        ZoneMonitor([], frame="")


def test_monitor_construction_errors() -> None:
    with pytest.raises(InvalidInputError, match="unique"):
        ZoneMonitor([Zone("a", SQUARE), Zone("a", ELL)])
    with pytest.raises(InvalidInputError, match=r"unique, repeated: \['gate'\]"):
        ZoneMonitor([Zone("gate", SQUARE)], [GATE])
    with pytest.raises(InvalidInputError, match="enter_frames"):
        ZoneMonitor([], enter_frames=0)
    with pytest.raises(InvalidInputError, match="leave_frames"):
        ZoneMonitor([], leave_frames=True)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="Zone objects"):
        ZoneMonitor([SQUARE])  # type: ignore[list-item]
    with pytest.raises(InvalidInputError, match="Line objects"):
        ZoneMonitor([], [SQUARE])  # type: ignore[list-item]
    with pytest.raises(InvalidInputError, match="dwell_s must be a number > 0"):
        ZoneMonitor([], dwell_s=0.0)
    for bad in (float("nan"), -1.0, "2 s", True):
        with pytest.raises(InvalidInputError, match="dwell_s must be a number > 0 seconds"):
            ZoneMonitor([], dwell_s=bad)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="count_threshold must be an int >= 1"):
        ZoneMonitor([], count_threshold=0)


def test_update_errors() -> None:
    monitor = ZoneMonitor([Zone("a", SQUARE)])
    no_ground = Detections(np.zeros((1, 4), np.float32), tracker_id=np.array([1]))
    with pytest.raises(InvalidInputError, match=r"ground_xy_m.*Localizer"):
        monitor.update(no_ground, at(0, 0.0))
    with pytest.raises(InvalidInputError, match="repeated ids"):
        monitor.update(ground([1, 1], [(1.0, 1.0), (1.2, 1.0)]), at(0, 0.0))
    with pytest.raises(InvalidInputError, match=r"pass frame=thermokit.thermal.FrameInfo"):
        monitor.update(ground([], []))  # Detections carry no time
    with pytest.raises(InvalidInputError, match=r"frame must be a thermokit.thermal.FrameInfo"):
        monitor.update(ground([], []), 0.5)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="timestamp_s must be finite"):
        monitor.update(Tracks.empty(float("nan")))
