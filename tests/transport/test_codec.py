"""Envelopes and Acks: round trips, and every kind of bad input refused with MessageError."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from thermokit import InvalidInputError
from thermokit.transport import (
    MAX_MESSAGE_BYTES,
    REASONS,
    SCHEMA_VERSION,
    MessageError,
    decode_ack,
    decode_envelope,
    encode_ack,
    encode_envelope,
    event_to_proto,
    pb,
)

from ._strategies import (
    data_losts,
    healths,
    live_positions,
    node_ids,
    ooi_batches,
    rule_events,
)

HEADER = {"node_id": "node-1", "boot_epoch": 3, "seq": 17, "sensor_time_s": 12.5}


def _ooi(**fields) -> pb.Ooi:
    base = {
        "id": 1,
        "object_class": pb.OBJECT_CLASS_PERSON,
        "track_id": 4,
        "confidence": 0.9,
        "position": pb.Position(x_m=1.0, y_m=2.0),
    }
    return pb.Ooi(**(base | fields))


def _batch(*oois: pb.Ooi) -> pb.OoiBatch:
    return pb.OoiBatch(time_s=12.5, frame_index=3, frame="site", oois=list(oois or [_ooi()]))


def _raw(payload: str | None = "ooi_batch", **header) -> bytes:
    """An envelope serialised without the encoder's checks (what a hostile sender can do)."""
    fields = {"schema_version": SCHEMA_VERSION, "wall_time_unix_ns": 1} | HEADER | header
    env = pb.Envelope(**fields)
    if payload == "ooi_batch":
        env.ooi_batch.CopyFrom(_batch())
    return env.SerializeToString()


# --- round trips -------------------------------------------------------------------------


def test_header_round_trip() -> None:
    data = encode_envelope(_batch(), wall_time_unix_ns=1_700_000_000_123_456_789, **HEADER)
    env = decode_envelope(data)
    assert env.schema_version == SCHEMA_VERSION == 1
    assert (env.node_id, env.boot_epoch, env.seq, env.sensor_time_s) == ("node-1", 3, 17, 12.5)
    assert env.wall_time_unix_ns == 1_700_000_000_123_456_789
    assert env.WhichOneof("payload") == "ooi_batch"
    assert env.ooi_batch == _batch()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(batch=ooi_batches, node_id=node_ids, seq=st.integers(1, 2**64 - 1))
def test_ooi_batches_round_trip(batch: pb.OoiBatch, node_id: str, seq: int) -> None:
    data = encode_envelope(
        batch, node_id=node_id, boot_epoch=1, seq=seq, sensor_time_s=batch.time_s
    )
    env = decode_envelope(data)
    assert (env.node_id, env.seq) == (node_id, seq)
    assert env.ooi_batch == batch
    assert [o.HasField("wgs84") for o in env.ooi_batch.oois] == [
        o.HasField("wgs84") for o in batch.oois
    ]
    assert [o.HasField("area_m2") for o in env.ooi_batch.oois] == [
        o.HasField("area_m2") for o in batch.oois
    ]


@settings(max_examples=60, deadline=None)
@given(events=st.lists(rule_events(), min_size=1, max_size=5))
def test_event_batches_round_trip(events) -> None:
    from thermokit.transport import event_from_proto

    batch = pb.EventBatch(events=[event_to_proto(e) for e in events])
    env = decode_envelope(encode_envelope(batch, **HEADER))
    assert [event_from_proto(m) for m in env.event_batch.events] == events


@settings(max_examples=40, deadline=None)
@given(payload=st.one_of(healths, data_losts(), live_positions))
def test_other_payloads_round_trip(payload) -> None:
    env = decode_envelope(encode_envelope(payload, **HEADER))
    assert getattr(env, env.WhichOneof("payload")) == payload


def test_health_clock_offset_is_optional() -> None:
    health = pb.Health(period_s=1.0, cpu_percent=50.0)
    assert not decode_envelope(encode_envelope(health, **HEADER)).health.HasField("clock_offset_s")
    health.clock_offset_s = 0.0
    assert decode_envelope(encode_envelope(health, **HEADER)).health.HasField("clock_offset_s")


@given(
    acked=st.dictionaries(
        st.integers(1, 2**64 - 1), st.integers(1, 2**64 - 1), min_size=1, max_size=4
    ),
    node_id=node_ids,
)
def test_acks_round_trip(acked: dict[int, int], node_id: str) -> None:
    ack = decode_ack(encode_ack(node_id, acked, central_time_unix_ns=5))
    assert ack.node_id == node_id and ack.central_time_unix_ns == 5
    assert {a.boot_epoch: a.seq for a in ack.acked} == acked


def test_an_envelope_is_smaller_than_the_limit_by_far() -> None:
    batch = _batch(
        *[
            _ooi(id=i, boxes=[pb.CameraBox(camera_id="thermal", x2_px=1, y2_px=1)])
            for i in range(200)
        ]
    )
    assert len(encode_envelope(batch, **HEADER)) < MAX_MESSAGE_BYTES / 20


# --- hostile input -----------------------------------------------------------------------


def test_message_error_is_an_invalid_input_error_with_a_reason() -> None:
    with pytest.raises(InvalidInputError) as info:
        decode_envelope(b"\x08")
    assert isinstance(info.value, MessageError) and info.value.reason in REASONS


def test_truncated_bytes_are_refused() -> None:
    data = encode_envelope(_batch(), **HEADER)
    with pytest.raises(MessageError, match="not an Envelope \\(truncated, corrupt") as info:
        decode_envelope(data[:-1])
    assert info.value.reason == "malformed"


def test_empty_and_non_bytes_are_refused() -> None:
    with pytest.raises(MessageError, match="empty"):
        decode_envelope(b"")
    with pytest.raises(MessageError, match="decoded from bytes, got str"):
        decode_envelope("envelope")  # type: ignore[arg-type]


def test_oversized_message_is_refused_before_parsing() -> None:
    with pytest.raises(
        MessageError, match=f"{MAX_MESSAGE_BYTES + 1} bytes, more than the limit"
    ) as info:
        decode_envelope(
            b"\xff" * (MAX_MESSAGE_BYTES + 1)
        )  # garbage: parsing would fail differently
    assert info.value.reason == "too_large"
    data = encode_envelope(_batch(), **HEADER)
    with pytest.raises(MessageError, match="more than the limit of 10"):
        decode_envelope(data, max_bytes=10)
    big = _batch(*[_ooi(id=i) for i in range(20)])
    with pytest.raises(MessageError, match="split the batch"):
        encode_envelope(big, max_bytes=100, **HEADER)


@pytest.mark.parametrize(
    ("version", "match"),
    [
        (2, "schema_version is 2, this thermokit reads version\\(s\\) 1: update thermokit here"),
        (0, "schema_version is not set"),
    ],
)
def test_wrong_schema_version_is_refused(version: int, match: str) -> None:
    with pytest.raises(MessageError, match=match) as info:
        decode_envelope(_raw(schema_version=version))
    assert info.value.reason == "schema_version"


def test_envelope_without_payload_is_refused() -> None:
    with pytest.raises(
        MessageError, match="the envelope has no payload: set exactly one of ooi_batch"
    ) as info:
        decode_envelope(_raw(payload=None))
    assert info.value.reason == "no_payload"


@pytest.mark.parametrize(
    ("header", "match"),
    [
        ({"seq": 0}, "^seq is 0: it counts from 1"),
        ({"boot_epoch": 0}, "^boot_epoch is 0: it counts from 1"),
        ({"node_id": ""}, "^node_id is '': a node id is 1-64 characters"),
        ({"node_id": "a b"}, "^node_id is 'a b'"),
        ({"node_id": "x" * 65}, "^node_id is"),
        ({"sensor_time_s": math.nan}, "^sensor_time_s is nan: every number must be finite"),
    ],
)
def test_bad_header_is_refused(header: dict, match: str) -> None:
    with pytest.raises(MessageError, match=match) as info:
        decode_envelope(_raw(**header))
    assert info.value.reason == "invalid"
    with pytest.raises(MessageError, match=match):  # and the encoder never writes it
        encode_envelope(_batch(), **(HEADER | header))


@pytest.mark.parametrize(
    ("header", "match"),
    [
        ({"seq": -1}, "out of range or of the wrong type"),
        ({"boot_epoch": 2**64}, "out of range or of the wrong type"),
        ({"node_id": 7}, "out of range or of the wrong type"),
    ],
)
def test_encoder_refuses_negative_or_mistyped_header(header: dict, match: str) -> None:
    with pytest.raises(MessageError, match=match):
        encode_envelope(_batch(), **(HEADER | header))


def test_encoder_refuses_a_foreign_payload() -> None:
    with pytest.raises(MessageError, match=r"payload must be one of OoiBatch.*got Position"):
        encode_envelope(pb.Position(), **HEADER)  # type: ignore[arg-type]


NAN = math.nan


@pytest.mark.parametrize(
    ("ooi", "match"),
    [
        (_ooi(position=pb.Position(x_m=NAN)), r"ooi_batch\.oois\[0\]\.position\.x_m is nan"),
        (_ooi(velocity=pb.Velocity(vy_m_per_s=math.inf)), r"velocity\.vy_m_per_s is inf"),
        (_ooi(position=None), r"oois\[0\]\.position is missing"),
        (
            _ooi(object_class=pb.OBJECT_CLASS_UNSPECIFIED),
            "object_class is not set: use OBJECT_CLASS_UNKNOWN",
        ),
        (_ooi(object_class=99), "object_class is 99, not an ObjectClass"),
        (_ooi(confidence=1.5), "confidence is 1.5, outside 0.0..1.0"),
        (_ooi(track_id=-2), "track_id is -2"),
        (_ooi(area_m2=-1.0), "area_m2 is -1.0"),
        (_ooi(wgs84=pb.Wgs84(lat_deg=91)), r"wgs84\.lat_deg is 91.0, outside -90.0..90.0"),
        (_ooi(covariance=pb.Covariance2(xx_m2=1, yy_m2=1, xy_m2=2)), "not positive semi-definite"),
        (
            _ooi(temperature=pb.TemperatureStats(min_c=30, mean_c=20, max_c=40)),
            "min <= mean <= max",
        ),
        (
            _ooi(boxes=[pb.CameraBox(camera_id="c", x1_px=5, x2_px=1)]),
            r"boxes\[0\].*is not x1 <= x2",
        ),
        (_ooi(boxes=[pb.CameraBox()]), r"boxes\[0\]\.camera_id is empty"),
        (_ooi(boxes=[pb.CameraBox(camera_id="c" * 129)]), "has 129 characters, more than 128"),
    ],
)
def test_bad_ooi_is_refused(ooi: pb.Ooi, match: str) -> None:
    env = pb.Envelope(schema_version=1, **HEADER)
    env.ooi_batch.CopyFrom(_batch(ooi))
    with pytest.raises(MessageError, match=match):
        decode_envelope(env.SerializeToString())
    with pytest.raises(MessageError, match=match.removeprefix("ooi_batch")):
        encode_envelope(_batch(ooi), **HEADER)


def _event(**fields) -> pb.Event:
    base = {
        "kind": pb.EVENT_KIND_ENTER,
        "time_s": 1.0,
        "track_id": 2,
        "rule": "lot",
        "frame": "site",
    }
    return pb.Event(**(base | fields))


def _attrs(**values: pb.AttributeValue) -> dict[str, pb.AttributeValue]:
    return values


@pytest.mark.parametrize(
    ("batch", "match"),
    [
        (pb.EventBatch(), r"event_batch\.events is empty"),
        (
            pb.EventBatch(events=[_event(kind=pb.EVENT_KIND_UNSPECIFIED)]),
            "kind is 0, not an EventKind",
        ),
        (
            pb.EventBatch(events=[_event(kind=pb.EVENT_KIND_DATA_LOST)]),
            "report dropped messages with a DataLost",
        ),
        (pb.EventBatch(events=[_event(rule="")]), r"events\[0\]\.rule is empty"),
        (pb.EventBatch(events=[_event(wgs84=pb.Wgs84())]), "wgs84 is set without a position"),
        (
            pb.EventBatch(
                events=[_event(attributes=_attrs(count=pb.AttributeValue(string_value="3")))]
            ),
            "is a string_value, thermokit.rules writes count as int_value",
        ),
        (
            pb.EventBatch(
                events=[_event(attributes=_attrs(dwell_s=pb.AttributeValue(double_value=-1.0)))]
            ),
            "dwell_s is >= 0",
        ),
        (
            pb.EventBatch(
                events=[_event(attributes=_attrs(direction=pb.AttributeValue(string_value="left")))]
            ),
            "not one of up, down, in, out",
        ),
        (pb.EventBatch(events=[_event(attributes=_attrs(x=pb.AttributeValue()))]), "has no value"),
        (
            pb.EventBatch(
                events=[
                    _event(thumbnail=pb.Thumbnail(media_type="image/gif", data=b"G", camera_id="c"))
                ]
            ),
            "thumbnail.media_type is 'image/gif'",
        ),
        (
            pb.EventBatch(
                events=[
                    _event(
                        thumbnail=pb.Thumbnail(
                            media_type="image/png", data=b"x" * 65537, camera_id="c"
                        )
                    )
                ]
            ),
            "has 65537 bytes, more than 65536: downscale the thumbnail",
        ),
    ],
)
def test_bad_event_batch_is_refused(batch: pb.EventBatch, match: str) -> None:
    with pytest.raises(MessageError, match=match):
        encode_envelope(batch, **HEADER)
    env = pb.Envelope(schema_version=1, **HEADER)
    env.event_batch.CopyFrom(batch)
    env.event_batch.SetInParent()
    with pytest.raises(MessageError, match=match):
        decode_envelope(env.SerializeToString())


@pytest.mark.parametrize(
    ("payload", "match"),
    [
        (pb.Health(period_s=0.0), r"health\.period_s is 0.0: the window is > 0 s"),
        (pb.Health(period_s=1.0, cpu_percent=101), "cpu_percent is 101.0, outside 0.0..100.0"),
        (pb.Health(period_s=1.0, cameras=[pb.CameraHealth()]), r"cameras\[0\]\.camera_id is empty"),
        (
            pb.Health(
                period_s=1.0, temperatures=[pb.SensorTemperature(sensor="cpu", temperature_c=-300)]
            ),
            "below absolute zero",
        ),
        (pb.DataLost(boot_epoch=1, reason=pb.LOSS_REASON_OUTBOX_FULL), "seq_ranges is empty"),
        (pb.DataLost(boot_epoch=0), r"data_lost\.boot_epoch is 0"),
        (pb.DataLost(boot_epoch=1), r"data_lost\.reason is 0"),
        (
            pb.DataLost(boot_epoch=1, reason=1, seq_ranges=[pb.SeqRange(first=5, last=4)]),
            r"seq_ranges\[0\] is 5..4: 1 <= first <= last",
        ),
        (
            pb.DataLost(
                boot_epoch=1,
                reason=1,
                seq_ranges=[pb.SeqRange(first=1, last=1)],
                first_sensor_time_s=2.0,
                last_sensor_time_s=1.0,
            ),
            "is before first_sensor_time_s",
        ),
        (pb.LivePositions(frame=""), r"live_positions\.frame is empty"),
        (
            pb.LivePositions(
                frame="site", positions=[pb.LivePosition(track_id=-1, object_class=1)]
            ),
            r"positions\[0\]\.track_id is -1",
        ),
        (
            pb.LivePositions(frame="site", positions=[pb.LivePosition(track_id=1, object_class=1)]),
            r"positions\[0\]\.position is missing",
        ),
    ],
)
def test_bad_other_payloads_are_refused(payload, match: str) -> None:
    with pytest.raises(MessageError, match=match):
        encode_envelope(payload, **HEADER)


@pytest.mark.parametrize(
    ("ack", "match"),
    [
        (pb.Ack(schema_version=1, node_id="n"), "acked is empty"),
        (
            pb.Ack(schema_version=3, node_id="n", acked=[pb.AckedSeq(boot_epoch=1, seq=1)]),
            "schema_version is 3",
        ),
        (
            pb.Ack(schema_version=1, node_id="n", acked=[pb.AckedSeq(boot_epoch=1)]),
            r"acked\[0\]\.seq is 0",
        ),
        (
            pb.Ack(schema_version=1, node_id="n", acked=[pb.AckedSeq(boot_epoch=1, seq=1)] * 2),
            r"acked\[1\]\.boot_epoch 1 is listed twice",
        ),
    ],
)
def test_bad_ack_is_refused(ack: pb.Ack, match: str) -> None:
    with pytest.raises(MessageError, match=match):
        decode_ack(ack.SerializeToString())


def test_encode_ack_refuses_bad_entries() -> None:
    with pytest.raises(MessageError, match="out of range"):
        encode_ack("n", {-1: 3})
    with pytest.raises(MessageError, match=r"acked\[0\]\.seq is 0"):
        encode_ack("n", {1: 0})


def _decode_or_refuse(data: bytes) -> None:
    """The decoder's contract: a checked Envelope, or MessageError — nothing else."""
    try:
        env = decode_envelope(data)
    except MessageError as exc:
        assert exc.reason in REASONS
    else:
        assert env.WhichOneof("payload") is not None and env.seq >= 1


@settings(max_examples=500, deadline=None)
@given(data=st.binary(max_size=512))
@example(data=b"\x08\x01")
@example(data=b"\x0a\xff\xff\xff\xff\x0f")  # a length far past the end
@example(data=b"\x12\x02\xff\xfe")  # node_id that is not UTF-8
@example(data=b"\x0b" * 5000)  # groups nested deeper than any parser recursion limit
def test_random_bytes_raise_only_message_error(data: bytes) -> None:
    _decode_or_refuse(data)


@settings(max_examples=300, deadline=None)
@given(
    batch=ooi_batches,
    cut=st.integers(0, 10_000),
    flips=st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)), max_size=4),
)
def test_mutated_envelopes_raise_only_message_error(batch, cut, flips) -> None:
    data = bytearray(encode_envelope(batch, **HEADER))
    for at, value in flips:
        data[at % len(data)] = value
    _decode_or_refuse(bytes(data[: max(1, cut % (len(data) + 1))]))


@settings(max_examples=200, deadline=None)
@given(data=st.binary(max_size=256))
def test_random_bytes_as_ack_raise_only_message_error(data: bytes) -> None:
    try:
        ack = decode_ack(data)
    except MessageError as exc:
        assert exc.reason in REASONS
    else:
        assert ack.acked and ack.schema_version == SCHEMA_VERSION


def test_importing_thermokit_does_not_import_protobuf() -> None:
    code = (
        "import sys, thermokit, thermokit.rules; "
        "assert 'google.protobuf' not in sys.modules, 'protobuf imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
