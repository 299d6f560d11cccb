"""The Event currency: fields, normalisation, validation."""

from __future__ import annotations

import numpy as np
import pytest

from thermokit import InvalidInputError, ThermokitError
from thermokit.rules import EVENT_KINDS, NO_TRACK, Event


def test_event_fields_and_defaults() -> None:
    e = Event("enter", np.float64(1.5), np.int64(7), "front", (np.float32(2.0), 3))
    assert (e.kind, e.time_s, e.track_id, e.rule, e.position_xy_m) == (
        "enter",
        1.5,
        7,
        "front",
        (2.0, 3.0),
    )
    assert type(e.time_s) is float and type(e.track_id) is int
    assert all(type(v) is float for v in e.position_xy_m or ())
    assert e.frame == "vehicle" and e.attributes == {}
    assert set(EVENT_KINDS) == {"enter", "leave", "dwell", "count", "cross"}


def test_event_attributes_are_copied() -> None:
    attrs: dict[str, object] = {"direction": "in"}
    e = Event("cross", 0.0, 1, "gate", (0.0, 0.0), "site", attrs)
    attrs["direction"] = "out"
    assert e.attributes == {"direction": "in"}
    assert Event("count", 0.0, NO_TRACK, "rear").position_xy_m is None


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kind": "exit"}, "kind must be one of enter, leave, dwell, count, cross"),
        ({"time_s": float("nan")}, "time_s must be finite"),
        ({"time_s": "1.0"}, "time_s must be a number"),
        ({"track_id": 1.5}, "track_id must be an int"),
        ({"track_id": True}, "track_id must be an int"),
        ({"rule": ""}, "non-empty name of a zone or line"),
        ({"position_xy_m": (1.0,)}, r"position_xy_m must be \(x_m, y_m\)"),
        ({"position_xy_m": (1.0, float("inf"))}, "must be finite"),
        ({"frame": ""}, "frame must be a non-empty name"),
        ({"attributes": {1: "x"}}, "mapping with str keys"),
        ({"attributes": [("a", 1)]}, "mapping with str keys"),
    ],
)
def test_event_rejects_bad_fields(kwargs: dict, match: str) -> None:
    fields: dict[str, object] = {"kind": "enter", "time_s": 0.0, "track_id": 1, "rule": "z"}
    fields.update(kwargs)
    with pytest.raises(InvalidInputError, match=match) as info:
        Event(**fields)  # type: ignore[arg-type]
    assert isinstance(info.value, ThermokitError)
