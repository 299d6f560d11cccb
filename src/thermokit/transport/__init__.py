"""The node protocol: protobuf messages between sensor nodes and the central unit.

The schema is ``proto/thermokit/node/v1/node.proto`` (described in ``docs/protocol.md``);
its generated Python is the module :data:`pb` (``pb.Envelope``, ``pb.OoiBatch``,
``pb.Event``, …). This package is the checked boundary around it and the link that
carries it:

- :func:`encode_envelope` / :func:`decode_envelope`: one payload (OOI batch, event batch,
  health, data lost, live positions) in an ``Envelope`` with ``(node_id, boot_epoch, seq)``,
  time and schema version; :func:`encode_ack` / :func:`decode_ack`: the central's
  cumulative acknowledgement. Decoding checks the size before parsing, then the schema
  version, header, payload and every field, and raises :class:`MessageError` (an
  :class:`~thermokit.InvalidInputError`) — and nothing else — on bad input.
- :func:`event_to_proto` / :func:`event_from_proto`: :class:`thermokit.rules.Event` ↔ the
  ``Event`` message, lossless.
- The link (``docs/central.md``): :class:`NodeLink` (the node's CurveZMQ DEALER draining an
  on-disk :class:`Outbox`), :class:`CentralLink` (the central's ROUTER behind a ZAP
  allow-list; identity from the handshake), :class:`AckBook` (the central's cumulative-ack
  bookkeeping), :func:`new_keypair` / :func:`load_keypair` / :func:`load_allow_list`
  (``thermokit keys new``), and the wire frames (:func:`pack_frame` / :func:`unpack_frame`:
  batches, zlib / zstd compression, decompressed size bounded before decoding).

Needs the ``node`` extra (``protobuf``); the link needs ``pyzmq`` too (``node`` or
``central``), zstd compression ``zstandard`` (``central``).
"""

from importlib.util import find_spec

if find_spec("google") is None or find_spec("google.protobuf") is None:  # pragma: no cover
    raise ImportError(  # a clear message instead of the generated code's ModuleNotFoundError
        "thermokit.transport needs protobuf, an optional extra: pip install 'thermokit[node]'"
    )

from thermokit.transport._codec import (
    MAX_MESSAGE_BYTES,
    Payload,
    decode_ack,
    decode_envelope,
    encode_ack,
    encode_envelope,
)
from thermokit.transport._errors import REASONS, MessageError
from thermokit.transport._events import (
    KIND_TO_PROTO,
    OBJECT_CLASS_TO_PROTO,
    event_from_proto,
    event_to_proto,
)
from thermokit.transport._keys import KeyPair, load_allow_list, load_keypair, new_keypair
from thermokit.transport._link_acks import AckBook
from thermokit.transport._link_central import CentralLink, CentralLinkStats, Incoming, LinkError
from thermokit.transport._link_node import NodeLink, NodeLinkStats
from thermokit.transport._link_wire import CODECS, MAX_FRAME_BYTES, pack_frame, unpack_frame
from thermokit.transport._outbox import Outbox, OutboxMessage, OutboxStats
from thermokit.transport._pb import node_pb2 as pb
from thermokit.transport._validate import (
    MAX_NAME_CHARS,
    MAX_THUMBNAIL_BYTES,
    SCHEMA_VERSION,
    SUPPORTED_SCHEMA_VERSIONS,
)

__all__ = [
    "CODECS",
    "KIND_TO_PROTO",
    "MAX_FRAME_BYTES",
    "MAX_MESSAGE_BYTES",
    "MAX_NAME_CHARS",
    "MAX_THUMBNAIL_BYTES",
    "OBJECT_CLASS_TO_PROTO",
    "REASONS",
    "SCHEMA_VERSION",
    "SUPPORTED_SCHEMA_VERSIONS",
    "AckBook",
    "CentralLink",
    "CentralLinkStats",
    "Incoming",
    "KeyPair",
    "LinkError",
    "MessageError",
    "NodeLink",
    "NodeLinkStats",
    "Outbox",
    "OutboxMessage",
    "OutboxStats",
    "Payload",
    "decode_ack",
    "decode_envelope",
    "encode_ack",
    "encode_envelope",
    "event_from_proto",
    "event_to_proto",
    "load_allow_list",
    "load_keypair",
    "new_keypair",
    "pack_frame",
    "pb",
    "unpack_frame",
]
