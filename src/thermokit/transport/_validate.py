"""Checks of decoded (or about to be encoded) messages: ranges, presence, units.

Two passes. :func:`check_fields` walks every set field of any message: floats finite,
strings at most :data:`MAX_NAME_CHARS`, bytes at most :data:`MAX_THUMBNAIL_BYTES`. The
per-message checks then apply what ``proto/thermokit/node/v1/node.proto`` says of each field
(ranges, required parts, known enum values). Every failure raises :class:`MessageError`
naming the field's path (``event_batch.events[2].time_s``).
"""

from __future__ import annotations

import math
import re
from typing import Any

from google.protobuf.descriptor import FieldDescriptor
from google.protobuf.message import Message

from thermokit.transport._errors import MessageError
from thermokit.transport._pb import node_pb2 as pb

#: The schema version this code writes (``Envelope.schema_version``, ``Ack.schema_version``).
SCHEMA_VERSION = 1
#: Schema versions this code reads.
SUPPORTED_SCHEMA_VERSIONS: frozenset[int] = frozenset({1})
#: Longest string field (names of nodes, rules, frames, cameras; attribute keys), characters.
MAX_NAME_CHARS = 128
#: Largest ``bytes`` field (a thumbnail's encoded image), bytes.
MAX_THUMBNAIL_BYTES = 65_536
#: Media types a thumbnail may have.
THUMBNAIL_MEDIA_TYPES: frozenset[str] = frozenset({"image/png", "image/jpeg"})
#: ``node_id``: 1-64 characters of ``[A-Za-z0-9._-]``, starting with a letter or digit.
NODE_ID_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")
#: Absolute zero, degrees Celsius: the lowest temperature a field may hold.
ABSOLUTE_ZERO_C = -273.15

_OBJECT_CLASSES = frozenset(pb.ObjectClass.values())
_EVENT_KINDS = frozenset(pb.EventKind.values())
_LOSS_REASONS = frozenset(pb.LossReason.values())
_FLOATS = (FieldDescriptor.TYPE_DOUBLE, FieldDescriptor.TYPE_FLOAT)
#: thermokit.rules attribute keys and the value members (``AttributeValue``) they may use.
_ATTRIBUTE_MEMBERS = {
    "dwell_s": ("double_value", "int_value"),
    "count": ("int_value",),
    "previous": ("int_value",),
    "threshold": ("int_value",),
    "direction": ("string_value",),
    "track_ids": ("int_list",),
}
_NON_NEGATIVE_ATTRIBUTES = ("dwell_s", "count", "previous", "threshold")
_DIRECTIONS = frozenset({"up", "down", "in", "out"})


def _fail(where: str, what: str) -> MessageError:
    return MessageError(f"{where} {what}", reason="invalid")


def _short(text: str) -> str:
    return repr(text if len(text) <= 40 else text[:37] + "...")


_SKIP, _FLOAT, _STRING, _BYTES, _MESSAGE, _MAP = range(6)
#: Field descriptor → what :func:`check_fields` checks of it (filled on first sight).
_KIND: dict[FieldDescriptor, int] = {}


def _kind(fd: FieldDescriptor) -> int:
    kind = _KIND.get(fd)
    if kind is None:
        if fd.type in _FLOATS:
            kind = _FLOAT
        elif fd.type == FieldDescriptor.TYPE_STRING:
            kind = _STRING
        elif fd.type == FieldDescriptor.TYPE_BYTES:
            kind = _BYTES
        elif fd.type == FieldDescriptor.TYPE_MESSAGE:
            kind = _MAP if fd.message_type.GetOptions().map_entry else _MESSAGE
        else:
            kind = _SKIP  # integers, bools, enums: their ranges are the per-message checks'
        _KIND[fd] = kind
    return kind


def _check_scalar(kind: int, value: Any, where: str) -> None:
    if kind == _FLOAT:
        if not math.isfinite(value):
            raise _fail(
                where,
                f"is {value}: every number must be finite (leave a part out when it is unknown)",
            )
    elif kind == _STRING:
        if len(value) > MAX_NAME_CHARS:
            raise _fail(
                where,
                f"has {len(value)} characters, more than {MAX_NAME_CHARS}: use a shorter name",
            )
    elif kind == _BYTES and len(value) > MAX_THUMBNAIL_BYTES:
        raise _fail(
            where,
            f"has {len(value)} bytes, more than {MAX_THUMBNAIL_BYTES}: downscale the thumbnail",
        )


def _fields_ok(msg: Message) -> bool:
    """:func:`check_fields` without the messages: True when every field is fine.

    The fast path of every decoded envelope: it builds no field paths (string formatting
    per field was a third of the check's time); only a message that fails it is walked
    again by :func:`_check_fields` to say where and why.
    """
    isfinite = math.isfinite
    for fd, value in msg.ListFields():
        kind = _KIND.get(fd)
        if kind is None:
            kind = _kind(fd)
        if kind == _SKIP:
            continue
        if kind == _FLOAT:
            if fd.is_repeated:
                if not all(map(isfinite, value)):
                    return False
            elif not isfinite(value):
                return False
        elif kind == _MESSAGE:
            if fd.is_repeated:
                for item in value:
                    if not _fields_ok(item):
                        return False
            elif not _fields_ok(value):
                return False
        elif kind == _STRING:
            if fd.is_repeated:
                if any(len(v) > MAX_NAME_CHARS for v in value):
                    return False
            elif len(value) > MAX_NAME_CHARS:
                return False
        elif kind == _BYTES:
            if fd.is_repeated:
                if any(len(v) > MAX_THUMBNAIL_BYTES for v in value):
                    return False
            elif len(value) > MAX_THUMBNAIL_BYTES:
                return False
        else:  # a map (event attributes): keys and values
            entry = fd.message_type
            key_kind = _kind(entry.fields_by_name["key"])
            value_kind = _kind(entry.fields_by_name["value"])
            for key, item in value.items():
                if key_kind == _STRING and len(key) > MAX_NAME_CHARS:
                    return False
                if value_kind == _MESSAGE:
                    if not _fields_ok(item):
                        return False
                elif value_kind != _SKIP:
                    return False  # scalar map values: the full walk checks them
    return True


def check_fields(msg: Message, path: str) -> None:
    """Every set field of ``msg`` and its parts: floats finite, strings and bytes bounded."""
    if not _fields_ok(msg):
        _check_fields(msg, path)


def _check_fields(msg: Message, path: str) -> None:
    isfinite = math.isfinite
    for fd, value in msg.ListFields():
        kind = _KIND.get(fd)
        if kind is None:
            kind = _kind(fd)
        if kind == _SKIP:
            continue
        if kind == _FLOAT and not fd.is_repeated:  # the common case, kept short
            if not isfinite(value):
                _check_scalar(kind, value, f"{path}.{fd.name}" if path else fd.name)
            continue
        where = f"{path}.{fd.name}" if path else fd.name
        if kind == _MESSAGE:
            if fd.is_repeated:
                for i, item in enumerate(value):
                    _check_fields(item, f"{where}[{i}]")
            else:
                _check_fields(value, where)
        elif kind == _MAP:
            key_kind = _kind(fd.message_type.fields_by_name["key"])
            value_kind = _kind(fd.message_type.fields_by_name["value"])
            for key, item in value.items():
                _check_scalar(key_kind, key, f"{where} key {_short(str(key))}")
                if value_kind == _MESSAGE:
                    _check_fields(item, f"{where}[{_short(str(key))}]")
                else:
                    _check_scalar(value_kind, item, f"{where}[{_short(str(key))}]")
        elif fd.is_repeated:
            for i, item in enumerate(value):
                _check_scalar(kind, item, f"{where}[{i}]")
        else:
            _check_scalar(kind, value, where)


def check_schema_version(version: int, where: str) -> None:
    """``version`` is one this code reads."""
    if version == 0:
        raise MessageError(
            f"{where} is not set (0): the sender must write the schema version "
            f"({SCHEMA_VERSION}); is this a thermokit node-protocol message?",
            reason="schema_version",
        )
    if version not in SUPPORTED_SCHEMA_VERSIONS:
        known = ", ".join(str(v) for v in sorted(SUPPORTED_SCHEMA_VERSIONS))
        raise MessageError(
            f"{where} is {version}, this thermokit reads version(s) {known}: "
            + (
                "update thermokit here (update the central units before the nodes)"
                if version > max(SUPPORTED_SCHEMA_VERSIONS)
                else "the sender's schema is no longer supported; update the sender"
            ),
            reason="schema_version",
        )


def check_node_id(node_id: str, where: str) -> None:
    """``node_id`` is 1-64 characters of ``[A-Za-z0-9._-]``."""
    if NODE_ID_PATTERN.fullmatch(node_id) is None:
        raise _fail(
            where,
            f"is {_short(node_id)}: a node id is 1-64 characters of A-Z a-z 0-9 . _ -, "
            "starting with a letter or digit (the name of the node's key at the central)",
        )


def _positive(value: int, where: str) -> None:
    if value < 1:
        raise _fail(where, f"is {value}: it counts from 1 (0 means it was not set)")


def _name(value: str, where: str) -> None:
    if not value:
        raise _fail(where, "is empty: give the name")


def _object_class(value: int, where: str, *, unspecified_ok: bool) -> None:
    if value not in _OBJECT_CLASSES:
        raise _fail(where, f"is {value}, not an ObjectClass of this schema version")
    if value == pb.OBJECT_CLASS_UNSPECIFIED and not unspecified_ok:
        raise _fail(where, "is not set: use OBJECT_CLASS_UNKNOWN for an unclassified object")


def _track_id(value: int, where: str, *, minimum: int) -> None:
    if value < minimum:
        raise _fail(where, f"is {value}: track ids are >= 0 (-1 = no track where allowed)")


def _range(value: float, low: float, high: float, where: str, unit: str) -> None:
    if not low <= value <= high:
        raise _fail(where, f"is {value}, outside {low}..{high} {unit}")


def _wgs84(msg: pb.Wgs84, where: str) -> None:
    _range(msg.lat_deg, -90.0, 90.0, f"{where}.lat_deg", "degrees")
    _range(msg.lon_deg, -180.0, 180.0, f"{where}.lon_deg", "degrees")


def _velocity_position(msg: pb.Ooi | pb.LivePosition, where: str) -> None:
    if not msg.HasField("position"):
        raise _fail(f"{where}.position", "is missing: every object needs its site position")
    if msg.HasField("wgs84"):
        _wgs84(msg.wgs84, f"{where}.wgs84")


def _check_ooi(ooi: pb.Ooi, where: str) -> None:
    _object_class(ooi.object_class, f"{where}.object_class", unspecified_ok=False)
    _track_id(ooi.track_id, f"{where}.track_id", minimum=-1)
    _range(ooi.confidence, 0.0, 1.0, f"{where}.confidence", "(a probability)")
    _velocity_position(ooi, where)
    if ooi.HasField("area_m2") and ooi.area_m2 < 0:
        raise _fail(f"{where}.area_m2", f"is {ooi.area_m2}: an area is >= 0 m²")
    if ooi.HasField("covariance"):
        c = ooi.covariance
        if c.xx_m2 < 0 or c.yy_m2 < 0 or c.xy_m2 * c.xy_m2 > c.xx_m2 * c.yy_m2 * (1 + 1e-9):
            raise _fail(
                f"{where}.covariance",
                f"({c.xx_m2}, {c.xy_m2}, {c.yy_m2}) is not positive semi-definite: "
                "xx, yy >= 0 and xy² <= xx·yy",
            )
    if ooi.HasField("temperature"):
        t = ooi.temperature
        if not ABSOLUTE_ZERO_C <= t.min_c <= t.mean_c <= t.max_c:
            raise _fail(
                f"{where}.temperature",
                f"(min {t.min_c}, mean {t.mean_c}, max {t.max_c}) °C must satisfy "
                f"{ABSOLUTE_ZERO_C} <= min <= mean <= max",
            )
    for i, box in enumerate(ooi.boxes):
        w = f"{where}.boxes[{i}]"
        _name(box.camera_id, f"{w}.camera_id")
        if box.x2_px < box.x1_px or box.y2_px < box.y1_px:
            raise _fail(
                w,
                f"({box.x1_px}, {box.y1_px}, {box.x2_px}, {box.y2_px}) px is not x1 <= x2, "
                "y1 <= y2 (xyxy)",
            )


def check_ooi_batch(batch: pb.OoiBatch, where: str) -> None:
    """An OOI batch: a frame name and valid OOIs (any number)."""
    _name(batch.frame, f"{where}.frame")
    for i, ooi in enumerate(batch.oois):
        _check_ooi(ooi, f"{where}.oois[{i}]")


def _check_attribute(key: str, value: pb.AttributeValue, where: str) -> None:
    member = value.WhichOneof("value")
    if member is None:
        raise _fail(where, "has no value: set one of double / int / string / bool / int_list")
    if key == "":
        raise _fail(where, "has an empty key")
    allowed = _ATTRIBUTE_MEMBERS.get(key)
    if allowed is None:
        return  # an attribute of a later rule: any value
    if member not in allowed:
        raise _fail(where, f"is a {member}, thermokit.rules writes {key} as {' or '.join(allowed)}")
    if key in _NON_NEGATIVE_ATTRIBUTES and getattr(value, member) < 0:
        raise _fail(where, f"is {getattr(value, member)}: {key} is >= 0")
    if key == "direction" and value.string_value not in _DIRECTIONS:
        raise _fail(where, f"is {_short(value.string_value)}, not one of up, down, in, out")


def check_event(event: pb.Event, where: str) -> None:
    """One event (also used by :func:`~thermokit.transport.event_from_proto`)."""
    if event.kind not in _EVENT_KINDS or event.kind == pb.EVENT_KIND_UNSPECIFIED:
        raise _fail(f"{where}.kind", f"is {event.kind}, not an EventKind of this schema version")
    if event.kind == pb.EVENT_KIND_DATA_LOST:
        raise _fail(
            f"{where}.kind",
            "is EVENT_KIND_DATA_LOST, which is reserved for the central's store: "
            "report dropped messages with a DataLost payload",
        )
    _name(event.rule, f"{where}.rule")
    _name(event.frame, f"{where}.frame")
    _track_id(event.track_id, f"{where}.track_id", minimum=-1)
    _object_class(event.object_class, f"{where}.object_class", unspecified_ok=True)
    if event.HasField("wgs84"):
        if not event.HasField("position"):
            raise _fail(f"{where}.wgs84", "is set without a position: send both or neither")
        _wgs84(event.wgs84, f"{where}.wgs84")
    for key, value in event.attributes.items():
        _check_attribute(key, value, f"{where}.attributes[{_short(key)}]")
    if event.HasField("thumbnail"):
        thumb = event.thumbnail
        if thumb.media_type not in THUMBNAIL_MEDIA_TYPES:
            raise _fail(
                f"{where}.thumbnail.media_type",
                f"is {_short(thumb.media_type)}, not one of "
                f"{', '.join(sorted(THUMBNAIL_MEDIA_TYPES))}",
            )
        if not thumb.data:
            raise _fail(f"{where}.thumbnail.data", "is empty: leave the thumbnail out instead")
        _name(thumb.camera_id, f"{where}.thumbnail.camera_id")


def check_event_batch(batch: pb.EventBatch, where: str) -> None:
    """An event batch: at least one valid event."""
    if not batch.events:
        raise _fail(f"{where}.events", "is empty: send an event batch only with events")
    for i, event in enumerate(batch.events):
        check_event(event, f"{where}.events[{i}]")


def check_health(health: pb.Health, where: str) -> None:
    """A health report: period > 0, CPU percent 0..100, named cameras and sensors."""
    if not health.period_s > 0:
        raise _fail(f"{where}.period_s", f"is {health.period_s}: the window is > 0 s")
    if health.uptime_s < 0:
        raise _fail(f"{where}.uptime_s", f"is {health.uptime_s}: an uptime is >= 0 s")
    _range(health.cpu_percent, 0.0, 100.0, f"{where}.cpu_percent", "percent of all cores")
    for i, camera in enumerate(health.cameras):
        _name(camera.camera_id, f"{where}.cameras[{i}].camera_id")
    for i, sensor in enumerate(health.temperatures):
        _name(sensor.sensor, f"{where}.temperatures[{i}].sensor")
        if sensor.temperature_c < ABSOLUTE_ZERO_C:
            raise _fail(
                f"{where}.temperatures[{i}].temperature_c",
                f"is {sensor.temperature_c} °C, below absolute zero",
            )


def check_data_lost(lost: pb.DataLost, where: str) -> None:
    """A data-lost report: the boot epoch, a reason and at least one valid seq range."""
    _positive(lost.boot_epoch, f"{where}.boot_epoch")
    if lost.reason not in _LOSS_REASONS or lost.reason == pb.LOSS_REASON_UNSPECIFIED:
        raise _fail(f"{where}.reason", f"is {lost.reason}, not a LossReason of this schema")
    if not lost.seq_ranges:
        raise _fail(f"{where}.seq_ranges", "is empty: list the sequence numbers that were lost")
    for i, r in enumerate(lost.seq_ranges):
        if not 1 <= r.first <= r.last:
            raise _fail(f"{where}.seq_ranges[{i}]", f"is {r.first}..{r.last}: 1 <= first <= last")
    if lost.last_sensor_time_s < lost.first_sensor_time_s:
        raise _fail(
            f"{where}.last_sensor_time_s",
            f"({lost.last_sensor_time_s} s) is before first_sensor_time_s "
            f"({lost.first_sensor_time_s} s)",
        )


def check_live_positions(live: pb.LivePositions, where: str) -> None:
    """Live positions: a frame name and tracked objects with positions."""
    _name(live.frame, f"{where}.frame")
    for i, p in enumerate(live.positions):
        w = f"{where}.positions[{i}]"
        _track_id(p.track_id, f"{w}.track_id", minimum=0)
        _object_class(p.object_class, f"{w}.object_class", unspecified_ok=False)
        _velocity_position(p, w)


_PAYLOAD_CHECKS = {
    "ooi_batch": check_ooi_batch,
    "event_batch": check_event_batch,
    "health": check_health,
    "data_lost": check_data_lost,
    "live_positions": check_live_positions,
}


def check_envelope(env: pb.Envelope) -> None:
    """A whole envelope: header, exactly one payload, every field."""
    check_schema_version(env.schema_version, "schema_version")
    check_node_id(env.node_id, "node_id")
    _positive(env.boot_epoch, "boot_epoch")
    _positive(env.seq, "seq")
    payload = env.WhichOneof("payload")
    if payload is None:
        raise MessageError(
            "the envelope has no payload: set exactly one of " + ", ".join(_PAYLOAD_CHECKS),
            reason="no_payload",
        )
    check_fields(env, "")
    _PAYLOAD_CHECKS[payload](getattr(env, payload), payload)


def check_ack(ack: pb.Ack) -> None:
    """An Ack: header and one valid entry per boot epoch."""
    check_schema_version(ack.schema_version, "schema_version")
    check_node_id(ack.node_id, "node_id")
    check_fields(ack, "")
    if not ack.acked:
        raise _fail("acked", "is empty: an Ack acknowledges at least one boot epoch")
    seen: set[int] = set()
    for i, entry in enumerate(ack.acked):
        _positive(entry.boot_epoch, f"acked[{i}].boot_epoch")
        _positive(entry.seq, f"acked[{i}].seq")
        if entry.boot_epoch in seen:
            raise _fail(f"acked[{i}].boot_epoch", f"{entry.boot_epoch} is listed twice")
        seen.add(entry.boot_epoch)
