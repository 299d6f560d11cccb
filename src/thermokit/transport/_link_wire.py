"""The link's wire format: several envelopes per ZeroMQ frame, optionally compressed.

A frame node → central is a 4-byte header ``b"TK"``, the format version (1) and the codec
(0 none, 1 zlib, 2 zstd), then the body: the concatenation of ``(uint32 big-endian length,
envelope bytes)`` records, compressed by the codec. The receiver bounds the *decompressed*
size (``max_frame_bytes``) before it decodes anything, and each envelope by
``MAX_MESSAGE_BYTES`` (``decode_envelope``). The central's Acks go back as plain ``Ack``
messages, one per frame.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Sequence

from thermokit.transport._errors import MessageError

MAGIC = b"TK"
WIRE_VERSION = 1
#: Codec name → header byte.
CODECS = {"none": 0, "zlib": 1, "zstd": 2}
#: Largest decompressed frame a receiver accepts by default, bytes (4 MiB).
MAX_FRAME_BYTES = 4 << 20
_LEN = struct.Struct(">I")


def check_codec(codec: str) -> str:
    """Check a codec name; ``zstd`` needs the ``zstandard`` package (the ``central`` extra)."""
    if codec not in CODECS:
        raise MessageError(f"compression must be one of {', '.join(CODECS)}, got {codec!r}")
    if codec == "zstd":
        try:
            import zstandard  # noqa: F401
        except ImportError as exc:
            raise MessageError(
                "zstd compression needs the zstandard package: pip install "
                "'thermokit[central]', or use compression='zlib'"
            ) from exc
    return codec


def pack_frame(envelopes: Sequence[bytes], codec: str = "zlib", level: int = 3) -> bytes:
    """Pack encoded envelopes into one wire frame (``codec``: none, zlib or zstd)."""
    body = b"".join(_LEN.pack(len(e)) + e for e in envelopes)
    if codec == "zlib":
        body = zlib.compress(body, level)
    elif codec == "zstd":
        import zstandard

        body = zstandard.ZstdCompressor(level=level).compress(body)
    return MAGIC + bytes((WIRE_VERSION, CODECS[codec])) + body


def _decompress(codec: int, body: bytes, limit: int) -> bytes:
    if codec == 0:
        out = body
    elif codec == 1:
        d = zlib.decompressobj()
        try:
            out = d.decompress(body, limit + 1)
        except zlib.error as exc:
            raise MessageError(f"corrupt zlib frame: {exc}", reason="malformed") from exc
        if len(out) <= limit and not d.eof:
            raise MessageError("truncated zlib frame", reason="malformed")
    elif codec == 2:
        import io

        import zstandard

        try:
            with zstandard.ZstdDecompressor().stream_reader(io.BytesIO(body)) as reader:
                out = reader.read(limit + 1)
        except zstandard.ZstdError as exc:
            raise MessageError(f"corrupt zstd frame: {exc}", reason="malformed") from exc
    else:
        raise MessageError(f"unknown codec byte {codec}", reason="malformed")
    if len(out) > limit:
        raise MessageError(
            f"the frame decompresses to more than {limit} bytes: the sender must send "
            "smaller batches",
            reason="too_large",
        )
    return out


def unpack_frame(frame: bytes, *, max_frame_bytes: int = MAX_FRAME_BYTES) -> list[bytes]:
    """Split one wire frame into its encoded envelopes (not yet decoded).

    Raises
    ------
    MessageError
        Not a frame of this format (``malformed``), or larger than ``max_frame_bytes``
        once decompressed (``too_large``, checked while decompressing).
    """
    if len(frame) < 4 or frame[:2] != MAGIC:
        raise MessageError("not a thermokit link frame (bad magic)", reason="malformed")
    if frame[2] != WIRE_VERSION:
        raise MessageError(
            f"link frame format {frame[2]} is not supported (this code reads {WIRE_VERSION}): "
            "update the central",
            reason="schema_version",
        )
    if len(frame) - 4 > max_frame_bytes:
        raise MessageError(f"the frame is over {max_frame_bytes} bytes", reason="too_large")
    body = _decompress(frame[3], frame[4:], max_frame_bytes)
    out: list[bytes] = []
    pos, end = 0, len(body)
    while pos < end:
        if pos + 4 > end:
            raise MessageError("truncated record length in a link frame", reason="malformed")
        (n,) = _LEN.unpack_from(body, pos)
        pos += 4
        if n == 0 or pos + n > end:
            raise MessageError("truncated or empty record in a link frame", reason="malformed")
        out.append(body[pos : pos + n])
        pos += n
    if not out:
        raise MessageError("an empty link frame", reason="malformed")
    return out
