"""thermokit.rules.Event ↔ the Event message."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings

from thermokit.rules import EVENT_KINDS, NO_TRACK, Event, Zone, ZoneMonitor
from thermokit.transport import KIND_TO_PROTO, MessageError, event_from_proto, event_to_proto, pb

from ._strategies import rule_events


def test_every_rule_kind_has_a_message_kind() -> None:
    assert set(KIND_TO_PROTO) == set(EVENT_KINDS)
    names = {pb.EventKind.Name(v) for v in KIND_TO_PROTO.values()}
    assert names == {f"EVENT_KIND_{k.upper()}" for k in EVENT_KINDS}


@settings(max_examples=200, deadline=None)
@given(event=rule_events())
def test_round_trip_is_lossless(event: Event) -> None:
    msg = event_to_proto(event)
    back = event_from_proto(pb.Event.FromString(msg.SerializeToString()))
    assert back == event
    assert {k: type(v) for k, v in back.attributes.items()} == {
        k: type(v) for k, v in event.attributes.items()
    }


def test_count_event_fields() -> None:
    event = Event(
        "count",
        3.25,
        NO_TRACK,
        "lot",
        None,
        "site",
        {"count": 2, "previous": 1, "threshold": 2, "direction": "up", "track_ids": (4, 9)},
    )
    msg = event_to_proto(event)
    assert msg.kind == pb.EVENT_KIND_COUNT and msg.track_id == -1
    assert not msg.HasField("position") and not msg.HasField("thumbnail")
    assert msg.object_class == pb.OBJECT_CLASS_UNSPECIFIED
    assert list(msg.attributes["track_ids"].int_list.values) == [4, 9]
    assert msg.attributes["count"].int_value == 2
    assert msg.attributes["direction"].string_value == "up"


def test_an_empty_track_list_stays_a_list() -> None:
    event = Event("count", 0.0, NO_TRACK, "lot", None, "site", {"track_ids": ()})
    assert event_from_proto(event_to_proto(event)).attributes == {"track_ids": ()}


def test_wgs84_and_class_go_into_the_message_only() -> None:
    event = Event("enter", 1.0, 7, "lot", (3.0, -4.0), "site")
    msg = event_to_proto(event, wgs84=(48.1, 11.5, 520.0), object_class="car")
    assert (msg.wgs84.lat_deg, msg.wgs84.lon_deg, msg.wgs84.alt_m) == (48.1, 11.5, 520.0)
    assert msg.object_class == pb.OBJECT_CLASS_CAR
    assert (msg.position.x_m, msg.position.y_m, msg.position.z_m) == (3.0, -4.0, 0.0)
    assert event_from_proto(msg) == event


def test_numpy_values_become_python_values() -> None:
    event = Event("dwell", 2.0, 1, "lot", (0.0, 0.0), "site", {"dwell_s": np.float64(5.5)})
    back = event_from_proto(event_to_proto(event))
    assert back.attributes == {"dwell_s": 5.5} and type(back.attributes["dwell_s"]) is float
    counted = Event("count", 0.0, -1, "z", None, "site", {"track_ids": np.array([1, 2])})
    assert event_from_proto(event_to_proto(counted)).attributes == {"track_ids": (1, 2)}


def test_zone_monitor_events_round_trip() -> None:
    """Events as the rules stage writes them, not only as the strategy draws them."""
    from thermokit.detect import Detections
    from thermokit.thermal import FrameInfo

    zone = Zone("lot", [(0, 0), (10, 0), (10, 10), (0, 10)], frame="site")
    monitor = ZoneMonitor(
        [zone], frame="site", enter_frames=1, leave_frames=1, dwell_s=0.5, count_threshold=1
    )
    events: list[Event] = []
    for i, x in enumerate([-5.0, 5.0, 5.0, 5.0, 20.0]):
        det = Detections(
            xyxy=np.zeros((1, 4), np.float32),
            confidence=np.ones(1, np.float32),
            class_id=np.zeros(1, int),
            tracker_id=np.array([3]),
            data={"ground_xy_m": np.array([[x, 5.0]])},
        )
        events += monitor.update(det, FrameInfo(index=i, time_s=0.4 * i))
    assert {e.kind for e in events} >= {"enter", "leave", "dwell", "count"}
    assert [event_from_proto(event_to_proto(e)) for e in events] == events


@pytest.mark.parametrize(
    ("event", "kwargs", "match"),
    [
        (Event("enter", 0.0, 1, "z", attributes={"bad": {"a": 1}}), {}, "attribute 'bad' is dict"),
        (Event("enter", 0.0, 1, "z", attributes={"bad": [1.5]}), {}, "a sequence of ints"),
        (Event("enter", 0.0, 1, "z", attributes={"big": 2**64}), {}, "does not fit int64"),
        (Event("dwell", 0.0, 1, "z", attributes={"dwell_s": math.nan}), {}, r"dwell_s.*is nan"),
        (Event("enter", 0.0, 1, "z" * 200), {}, "event.rule has 200 characters"),
        (Event("enter", 0.0, 2**63, "z"), {}, "does not fit int64"),
        (
            Event("enter", 0.0, 1, "z", (1.0, 1.0)),
            {"object_class": "bus"},
            "object_class must be one of",
        ),
        (
            Event("enter", 0.0, 1, "z"),
            {"wgs84": (1.0, 2.0, 3.0)},
            "wgs84 is set without a position",
        ),
        (Event("enter", 0.0, 1, "z", (1.0, 1.0)), {"wgs84": (95.0, 2.0, 3.0)}, "lat_deg is 95.0"),
        (Event("enter", 0.0, 1, "z", (1.0, 1.0)), {"wgs84": "here"}, r"wgs84 must be \(lat_deg"),
    ],
)
def test_event_to_proto_refuses(event: Event, kwargs: dict, match: str) -> None:
    with pytest.raises(MessageError, match=match):
        event_to_proto(event, **kwargs)


def test_event_from_proto_refuses() -> None:
    with pytest.raises(MessageError, match="reserved for the central's store"):
        event_from_proto(pb.Event(kind=pb.EVENT_KIND_DATA_LOST, rule="r", frame="f"))
    with pytest.raises(MessageError, match=r"must be a thermokit\.transport\.pb\.Event"):
        event_from_proto(Event("enter", 0.0, 1, "z"))  # type: ignore[arg-type]
    with pytest.raises(MessageError, match=r"must be a thermokit\.rules\.Event"):
        event_to_proto(pb.Event())  # type: ignore[arg-type]
