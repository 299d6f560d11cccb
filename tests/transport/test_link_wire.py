"""Wire frames: batching, compression, bounded decompression, refusal of anything else."""

from __future__ import annotations

import zlib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from thermokit.transport import CODECS, MessageError, pack_frame, unpack_frame


@pytest.mark.parametrize("codec", list(CODECS))
def test_round_trip(codec):
    records = [bytes([i]) * (i + 1) for i in range(50)]
    frame = pack_frame(records, codec)
    assert unpack_frame(frame) == records
    if codec != "none":
        assert len(frame) < sum(len(r) + 4 for r in records)


@pytest.mark.parametrize("codec", ["zlib", "zstd"])
def test_decompression_bomb_is_refused_before_it_is_decoded(codec):
    frame = pack_frame([b"\0" * (8 << 20)], codec)  # 8 MiB of zeros, a few KiB on the wire
    assert len(frame) < 1 << 16
    with pytest.raises(MessageError) as err:
        unpack_frame(frame, max_frame_bytes=4 << 20)
    assert err.value.reason == "too_large"


@pytest.mark.parametrize(
    ("frame", "reason"),
    [
        (b"", "malformed"),
        (b"XX\x01\x00abc", "malformed"),
        (b"TK\x09\x00", "schema_version"),
        (b"TK\x01\x07abc", "malformed"),
        (b"TK\x01\x00\x00\x00\x00\x09ab", "malformed"),  # record longer than the frame
        (b"TK\x01\x00\x00\x00", "malformed"),  # truncated length
        (b"TK\x01\x01" + zlib.compress(b"\x00\x00\x00\x02ab")[:-3], "malformed"),
        (b"TK\x01\x00", "malformed"),  # empty
    ],
)
def test_bad_frames(frame, reason):
    with pytest.raises(MessageError) as err:
        unpack_frame(frame)
    assert err.value.reason == reason


def test_unknown_codec_name():
    from thermokit.transport._link_wire import check_codec

    with pytest.raises(MessageError, match="compression must be one of"):
        check_codec("lz4")


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300))
def test_fuzzed_frames_raise_message_error_only(data):
    for frame in (data, b"TK\x01\x00" + data, b"TK\x01\x01" + data, b"TK\x01\x02" + data):
        try:
            out = unpack_frame(frame)
        except MessageError as exc:
            assert exc.reason in ("malformed", "too_large", "schema_version")
        else:
            assert all(isinstance(r, bytes) and r for r in out)
