"""Envelopes and Acks to bytes and back, checked on both ways."""

from __future__ import annotations

import time
from collections.abc import Mapping

from google.protobuf.message import DecodeError, Message

from thermokit.transport._errors import MessageError
from thermokit.transport._pb import node_pb2 as pb
from thermokit.transport._validate import SCHEMA_VERSION, check_ack, check_envelope

#: Largest message a decoder accepts (and an encoder writes) by default, bytes (1 MiB).
MAX_MESSAGE_BYTES = 1 << 20

Payload = pb.OoiBatch | pb.EventBatch | pb.Health | pb.DataLost | pb.LivePositions
#: Payload message type → the ``Envelope.payload`` member that holds it.
_PAYLOAD_FIELD: dict[type[Message], str] = {
    pb.OoiBatch: "ooi_batch",
    pb.EventBatch: "event_batch",
    pb.Health: "health",
    pb.DataLost: "data_lost",
    pb.LivePositions: "live_positions",
}


def _check_max_bytes(max_bytes: int) -> None:
    if isinstance(max_bytes, bool) or not isinstance(max_bytes, int) or max_bytes < 1:
        raise MessageError(f"max_bytes must be a positive int, got {max_bytes!r}")


def _serialize(msg: Message, max_bytes: int, what: str) -> bytes:
    data = msg.SerializeToString()
    if len(data) > max_bytes:
        raise MessageError(
            f"the {what} is {len(data)} bytes, more than the limit of {max_bytes}: "
            "split the batch (or leave the thumbnails out)",
            reason="too_large",
        )
    return data


def _parse(msg: Message, data: bytes | bytearray | memoryview, max_bytes: int, what: str) -> None:
    _check_max_bytes(max_bytes)
    if not isinstance(data, bytes | bytearray | memoryview):
        raise MessageError(
            f"an {what} is decoded from bytes, got {type(data).__name__}", reason="malformed"
        )
    size = len(data) if not isinstance(data, memoryview) else data.nbytes
    if size > max_bytes:  # before parsing: an oversized message costs no parse time
        raise MessageError(
            f"the {what} is {size} bytes, more than the limit of {max_bytes}: the sender "
            "must split its batches (or raise max_bytes on both sides)",
            reason="too_large",
        )
    if size == 0:
        raise MessageError(f"the {what} is empty (0 bytes)", reason="malformed")
    try:
        msg.ParseFromString(bytes(data))
    except DecodeError as exc:
        raise MessageError(
            f"the {size} bytes are not an {what} (truncated, corrupt or another protocol): "
            f"{exc}; the sender must send whole messages serialised with this schema",
            reason="malformed",
        ) from exc


def encode_envelope(
    payload: Payload,
    *,
    node_id: str,
    boot_epoch: int,
    seq: int,
    sensor_time_s: float,
    wall_time_unix_ns: int | None = None,
    max_bytes: int = MAX_MESSAGE_BYTES,
) -> bytes:
    """Wrap one payload into an :class:`Envelope` of this schema version and serialise it.

    The envelope is checked as :func:`decode_envelope` checks it, so that nothing a node
    sends is refused for its content at the central.

    Parameters
    ----------
    payload : OoiBatch, EventBatch, Health, DataLost or LivePositions
        The message (``thermokit.transport.pb``); copied into the envelope.
    node_id : str
        The node's name (1-64 characters of ``[A-Za-z0-9._-]``): the name of its key in the
        central's allow-list.
    boot_epoch : int
        The node's boot counter, >= 1.
    seq : int
        Sequence number, >= 1, of the payload's stream in this boot epoch
        (``docs/protocol.md``: the reliable stream, or the live stream for LivePositions).
    sensor_time_s : float
        When the payload was made, seconds on the node's sensor clock; finite.
    wall_time_unix_ns : int, optional
        The node's wall clock at the same moment, ns since 1970 UTC; default now
        (``time.time_ns()``); 0 = the node has no wall clock.
    max_bytes : int
        Refuse to write a message larger than this, bytes.

    Returns
    -------
    bytes
        The serialised envelope.

    Raises
    ------
    MessageError
        A field is out of range (reason ``"invalid"``) or the message is too large
        (``"too_large"``).
    """
    _check_max_bytes(max_bytes)
    field = _PAYLOAD_FIELD.get(type(payload))
    if field is None:
        raise MessageError(
            f"payload must be one of {', '.join(t.__name__ for t in _PAYLOAD_FIELD)} "
            f"(thermokit.transport.pb), got {type(payload).__name__}"
        )
    env = pb.Envelope()
    try:
        env.schema_version = SCHEMA_VERSION
        env.node_id = node_id
        env.boot_epoch = boot_epoch
        env.seq = seq
        env.sensor_time_s = sensor_time_s
        env.wall_time_unix_ns = time.time_ns() if wall_time_unix_ns is None else wall_time_unix_ns
    except (TypeError, ValueError) as exc:  # protobuf refuses a wrong type or a negative uint
        raise MessageError(
            f"an envelope header field is out of range or of the wrong type: {exc}"
        ) from exc
    getattr(env, field).CopyFrom(payload)
    check_envelope(env)
    return _serialize(env, max_bytes, "Envelope")


def decode_envelope(
    data: bytes | bytearray | memoryview, *, max_bytes: int = MAX_MESSAGE_BYTES
) -> pb.Envelope:
    """Parse and check one :class:`Envelope`.

    The size is checked before parsing; after parsing the schema version, the header
    (node id, boot epoch >= 1, seq >= 1), the presence of a payload and every field of it
    (finite numbers, ranges, known enum values, string lengths).

    Parameters
    ----------
    data : bytes-like
        One serialised envelope (one ZeroMQ frame).
    max_bytes : int
        Largest accepted message, bytes.

    Returns
    -------
    Envelope
        The checked message; ``envelope.WhichOneof("payload")`` names its payload.

    Raises
    ------
    MessageError
        Anything wrong with ``data``, and only this; :attr:`MessageError.reason` says what
        (``"too_large"``, ``"malformed"``, ``"schema_version"``, ``"no_payload"``,
        ``"invalid"``).
    """
    env = pb.Envelope()
    _parse(env, data, max_bytes, "Envelope")
    check_envelope(env)
    return env


def encode_ack(
    node_id: str,
    acked: Mapping[int, int],
    *,
    central_time_unix_ns: int | None = None,
) -> bytes:
    """Serialise a cumulative :class:`Ack` (central → node).

    Parameters
    ----------
    node_id : str
        The node it is for (the identity from the CurveZMQ handshake).
    acked : mapping of int to int
        Boot epoch → highest contiguous sequence number of its reliable stream that is
        stored or declared lost (every seq from 1 to it). At least one entry.
    central_time_unix_ns : int, optional
        The central's wall clock, ns since 1970 UTC; default now.

    Raises
    ------
    MessageError
        An entry or the node id is out of range.
    """
    ack = pb.Ack()
    try:
        ack.schema_version = SCHEMA_VERSION
        ack.node_id = node_id
        ack.central_time_unix_ns = (
            time.time_ns() if central_time_unix_ns is None else central_time_unix_ns
        )
        for boot_epoch, seq in sorted(acked.items()):
            ack.acked.add(boot_epoch=boot_epoch, seq=seq)
    except (TypeError, ValueError) as exc:
        raise MessageError(f"an Ack field is out of range or of the wrong type: {exc}") from exc
    check_ack(ack)
    return _serialize(ack, MAX_MESSAGE_BYTES, "Ack")


def decode_ack(data: bytes | bytearray | memoryview, *, max_bytes: int = 65_536) -> pb.Ack:
    """Parse and check one :class:`Ack`; raises :class:`MessageError` (only) on bad input."""
    ack = pb.Ack()
    _parse(ack, data, max_bytes, "Ack")
    check_ack(ack)
    return ack
