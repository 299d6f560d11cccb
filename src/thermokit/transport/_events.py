"""``thermokit.rules.Event`` ↔ the ``Event`` message, lossless both ways for rule events."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from thermokit.rules import Event
from thermokit.transport._errors import MessageError
from thermokit.transport._pb import node_pb2 as pb
from thermokit.transport._validate import check_event, check_fields

#: ``thermokit.rules`` event kind → ``EventKind`` value (EVENT_KIND_DATA_LOST has no kind).
KIND_TO_PROTO: dict[str, int] = {
    "enter": pb.EVENT_KIND_ENTER,
    "leave": pb.EVENT_KIND_LEAVE,
    "dwell": pb.EVENT_KIND_DWELL,
    "count": pb.EVENT_KIND_COUNT,
    "cross": pb.EVENT_KIND_CROSS,
}
_KIND_FROM_PROTO = {v: k for k, v in KIND_TO_PROTO.items()}
#: Object class name (as in the node's ``oois.jsonl``) → ``ObjectClass`` value.
OBJECT_CLASS_TO_PROTO: dict[str, int] = {
    "person": pb.OBJECT_CLASS_PERSON,
    "car": pb.OBJECT_CLASS_CAR,
    "debris": pb.OBJECT_CLASS_DEBRIS,
    "unknown": pb.OBJECT_CLASS_UNKNOWN,
}


def _is_int(value: object) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)


def _int64(key: str, value: object) -> int:
    number = int(value)  # type: ignore[call-overload]
    if not -(2**63) <= number < 2**63:
        raise MessageError(f"event attribute {key!r} holds {number}, which does not fit int64")
    return number


def _attribute_to_proto(key: str, value: object, out: pb.AttributeValue) -> None:
    if isinstance(value, bool | np.bool_):
        out.bool_value = bool(value)
    elif _is_int(value):
        out.int_value = _int64(key, value)
    elif isinstance(value, float | np.floating):
        out.double_value = float(value)
    elif isinstance(value, str):
        out.string_value = value
    elif isinstance(value, Sequence | np.ndarray) and all(_is_int(v) for v in value):
        out.int_list.SetInParent()  # an empty list is a list, not a missing value
        out.int_list.values.extend(_int64(key, v) for v in value)
    else:
        raise MessageError(
            f"event attribute {key!r} is {type(value).__name__} {value!r}: an attribute "
            "that is sent is an int, float, str, bool or a sequence of ints"
        )


def _attribute_from_proto(value: pb.AttributeValue) -> object:
    member = value.WhichOneof("value")
    if member == "int_list":
        return tuple(int(v) for v in value.int_list.values)
    return getattr(value, str(member))


def event_to_proto(
    event: Event,
    *,
    wgs84: tuple[float, float, float] | None = None,
    object_class: str | None = None,
) -> pb.Event:
    """The ``Event`` message of a rule event (no thumbnail: the node adds one if enabled).

    Parameters
    ----------
    event : thermokit.rules.Event
        The rule event. Its attributes must be ints, floats, strings, bools or sequences
        of ints (what :class:`~thermokit.rules.ZoneMonitor` writes); sequences are sent as
        integer lists and come back as tuples.
    wgs84 : (lat_deg, lon_deg, alt_m), optional
        The event's position in WGS84 (only with a position).
    object_class : {"person", "car", "debris", "unknown"}, optional
        Class of the track's object; None when the event is not about one object.

    Returns
    -------
    thermokit.transport.pb.Event
        Checked as the decoder checks it.

    Raises
    ------
    MessageError
        An attribute of a type that cannot be sent, a non-finite number, a name too long,
        an unknown class, WGS84 without a position.
    """
    if not isinstance(event, Event):
        raise MessageError(f"event must be a thermokit.rules.Event, got {type(event).__name__}")
    msg = pb.Event(
        kind=KIND_TO_PROTO[event.kind],  # type: ignore[arg-type]
        time_s=event.time_s,
        rule=event.rule,
        frame=event.frame,
    )
    try:
        msg.track_id = event.track_id
    except ValueError as exc:
        raise MessageError(f"event track_id {event.track_id} does not fit int64") from exc
    if object_class is not None:
        if object_class not in OBJECT_CLASS_TO_PROTO:
            raise MessageError(
                f"object_class must be one of {', '.join(OBJECT_CLASS_TO_PROTO)} or None, "
                f"got {object_class!r}"
            )
        msg.object_class = OBJECT_CLASS_TO_PROTO[object_class]  # type: ignore[assignment]
    if event.position_xy_m is not None:
        x, y = event.position_xy_m
        msg.position.x_m, msg.position.y_m = x, y
    if wgs84 is not None:
        try:
            lat, lon, alt = (float(v) for v in wgs84)
        except (TypeError, ValueError) as exc:
            raise MessageError(
                f"wgs84 must be (lat_deg, lon_deg, alt_m) or None, got {wgs84!r}"
            ) from exc
        msg.wgs84.lat_deg, msg.wgs84.lon_deg, msg.wgs84.alt_m = lat, lon, alt
    for key, value in event.attributes.items():
        _attribute_to_proto(key, value, msg.attributes[key])
    check_fields(msg, "event")
    check_event(msg, "event")
    return msg


def event_from_proto(msg: pb.Event) -> Event:
    """The :class:`thermokit.rules.Event` of an ``Event`` message.

    ``event_from_proto(event_to_proto(e)) == e`` for every rule event whose attributes
    :func:`event_to_proto` accepts (sequences come back as tuples). The message's
    ``object_class``, ``wgs84``, ``position.z_m`` and ``thumbnail`` have no place in a rule
    event and are not returned: read them from the message.

    Raises
    ------
    MessageError
        The message is not a valid event (as :func:`decode_envelope` checks it).
    """
    if not isinstance(msg, pb.Event):
        raise MessageError(f"msg must be a thermokit.transport.pb.Event, got {type(msg).__name__}")
    check_fields(msg, "event")
    check_event(msg, "event")
    position = (msg.position.x_m, msg.position.y_m) if msg.HasField("position") else None
    return Event(
        kind=_KIND_FROM_PROTO[msg.kind],  # type: ignore[arg-type]
        time_s=msg.time_s,
        track_id=msg.track_id,
        rule=msg.rule,
        position_xy_m=position,
        frame=msg.frame,
        attributes={k: _attribute_from_proto(v) for k, v in msg.attributes.items()},
    )
