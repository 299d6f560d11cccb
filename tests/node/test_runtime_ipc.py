"""The node's internal messages: round trips, and hostile bytes rejected (never a crash)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("google.protobuf")

from thermokit.fusion import Observation
from thermokit.node._ipc import (
    MAX_OBSERVATIONS,
    decode_control,
    decode_observations,
    decode_report,
    encode_observations,
    encode_report,
    encode_status,
    encode_stop,
)
from thermokit.transport import MessageError
from thermokit.transport._pb import internal_pb2 as ipb

NAN = math.nan


def _obs(rng: np.random.Generator, camera: str = "thermal", k: int = 7) -> Observation:
    x0, y0 = rng.uniform(0, 600, 2)
    w, h = rng.uniform(1, 40, 2)
    return Observation(
        camera=camera, frame_index=k, t=0.7, box_px=(x0, y0, x0 + w, y0 + h),
        ref_px=(x0 + w / 2, y0 + h), xyz_m=tuple(rng.uniform(-30, 30, 3)), plane="lot",
        sigma_m=float(rng.uniform(0.01, 1)), area_m2=float(rng.uniform(0, 9)),
        height_m=float(rng.uniform(0, 2)), temp_mean_c=30.5, temp_max_c=34.0,
        temp_min_c=25.0, lat_deg=48.1, lon_deg=11.6, alt_m=520.0, view_xy=(0.6, 0.8),
    )  # fmt: skip


def test_observations_round_trip(rng: np.random.Generator) -> None:
    obs = [_obs(rng) for _ in range(5)]
    off_plane = Observation("thermal", 7, 0.7, (1, 2, 3, 4), (2, 4), (NAN, NAN, NAN), "", NAN)
    thumb = rng.integers(0, 255, (6, 4, 3), dtype=np.uint8)
    with_thumb = Observation(
        "thermal", 7, 0.7, (1, 2, 3, 4), (2, 4), (1.0, 2.0, 0.0), "lot", 0.1, thumbnail=thumb
    )
    data = encode_observations(
        "thermal", 7, 0.7, [*obs, off_plane, with_thumb], capture_monotonic_s=12.5,
        process_s=0.004, incarnation=2,
    )  # fmt: skip
    msg = decode_observations(data)
    assert (msg.camera_id, msg.frame_index, msg.time_s, msg.incarnation) == ("thermal", 7, 0.7, 2)
    assert (msg.capture_monotonic_s, msg.process_s) == (12.5, 0.004)
    assert msg.observations[:5] == tuple(obs)  # every field, exactly (float64 on the wire)
    back = msg.observations[5]
    assert all(math.isnan(v) for v in back.xyz_m) and back.plane == ""
    assert math.isnan(back.area_m2) and math.isnan(back.lat_deg) and back.view_xy is None
    assert back.thumbnail is None
    np.testing.assert_array_equal(msg.observations[6].thumbnail, thumb)
    empty = decode_observations(
        encode_observations("hdr", 0, 0.0, [], capture_monotonic_s=0.0, process_s=0.0)
    )
    assert empty.observations == () and empty.camera_id == "hdr"


def test_encoding_refuses_what_decoding_would_refuse(rng: np.random.Generator) -> None:
    good = _obs(rng)
    with pytest.raises(MessageError, match="observation of camera 'hdr', frame 7"):
        encode_observations(
            "thermal", 7, 0.7, [_obs(rng, "hdr")], capture_monotonic_s=1.0, process_s=0.0
        )
    bad_box = Observation("thermal", 7, 0.7, (5, 2, 3, 4), (2, 4), (1, 2, 0), "lot", 0.1)
    with pytest.raises(MessageError, match="inverted"):
        encode_observations("thermal", 7, 0.7, [bad_box], capture_monotonic_s=1.0, process_s=0.0)
    with pytest.raises(MessageError, match="time_s must be finite"):
        encode_observations("thermal", 7, NAN, [good], capture_monotonic_s=1.0, process_s=0.0)
    with pytest.raises(MessageError, match="out of range"):
        encode_observations("thermal", -1, 0.7, [good], capture_monotonic_s=1.0, process_s=0.0)
    with pytest.raises(MessageError, match="camera_id must be 1-128"):
        encode_observations("", 1, 0.7, [], capture_monotonic_s=1.0, process_s=0.0)


def _valid_bytes(rng: np.random.Generator) -> bytes:
    obs = [_obs(rng) for _ in range(3)]
    return encode_observations("thermal", 7, 0.7, obs, capture_monotonic_s=1.0, process_s=0.01)


def test_hostile_bytes_are_rejected_with_a_reason_never_a_crash(
    rng: np.random.Generator,
) -> None:
    valid = _valid_bytes(rng)
    cases: list[bytes] = [b"", b"\xff" * 64, valid[: len(valid) // 2], b"\x0a\xff\xff\xff\xff\x0f"]
    cases += [rng.bytes(int(n)) for n in rng.integers(1, 300, 200)]
    flipped = bytearray(valid)
    for i in rng.integers(0, len(valid), 300):
        mutated = bytearray(flipped)
        mutated[i] ^= int(rng.integers(1, 256))
        cases.append(bytes(mutated))
    accepted = 0
    for data in cases:
        try:
            msg = decode_observations(data)
        except MessageError as exc:
            assert exc.reason in ("malformed", "invalid", "schema_version", "too_large")
        else:  # a mutation may still be a valid message: then it is a checked one
            accepted += 1
            for o in msg.observations:
                assert o.box_px[0] <= o.box_px[2] and o.box_px[1] <= o.box_px[3]
                assert all(math.isfinite(v) for v in (*o.box_px, *o.ref_px))
    assert accepted < len(cases)
    with pytest.raises(MessageError) as too_large:
        decode_observations(b"\x00" * 2_000_000)
    assert too_large.value.reason == "too_large"
    with pytest.raises(MessageError, match="from bytes"):
        decode_observations("not bytes")  # type: ignore[arg-type]


def test_hostile_field_values_are_rejected() -> None:
    def message(**fields: object) -> ipb.CameraObservations:
        m = ipb.CameraObservations(
            schema_version=1, camera_id="thermal", frame_index=1, time_s=0.1,
            capture_monotonic_s=1.0, process_s=0.0,
        )  # fmt: skip
        o = m.observations.add(x0_px=1, y0_px=1, x1_px=2, y1_px=2, ref_u_px=1.5, ref_v_px=2)
        for k, v in fields.items():
            target, name = (o, k) if k != "schema_version" else (m, k)
            if "." in name:
                sub, name = name.split(".")
                target = getattr(o, sub)
            setattr(target, name, v)
        return m

    bad = {
        "schema_version": (2, "internal schema version 2, this node reads 1"),
        "x0_px": (float("inf"), "x0_px must be finite"),
        "ref_v_px": (NAN, "ref_v_px must be finite"),
        "area_m2": (-1.0, "area_m2 must be finite and >= 0"),
        "temp_min_c": (-300.0, "below absolute zero"),
        "lat_deg": (95.0, "lat_deg and lon_deg come together"),
        "plane": ("x" * 200, "plane must be 0-128"),
        "thumbnail.width_px": (5, "thumbnail 5x0x0 is not valid"),
    }
    for field, (value, match) in bad.items():
        with pytest.raises(MessageError, match=match):
            decode_observations(message(**{field: value}).SerializeToString())
    m = message(**{"position.x_m": 1.0})  # a position needs a positive sigma
    with pytest.raises(MessageError, match="sigma_m must be finite and > 0"):
        decode_observations(m.SerializeToString())
    m = ipb.CameraObservations(schema_version=1, camera_id="thermal", time_s=0.0)
    for _ in range(MAX_OBSERVATIONS + 1):
        m.observations.add()
    with pytest.raises(MessageError, match="more than 4096"):
        decode_observations(m.SerializeToString())


def test_reports_and_controls_round_trip_and_refuse_garbage() -> None:
    r = ipb.Report(pid=123, incarnation=1, cpu_s=0.5, uptime_s=2.0)
    r.chain.camera_id = "thermal"
    r.chain.frames_read, r.chain.frames_dropped = 20, 3
    back = decode_report(encode_report(r))
    assert back.chain.frames_dropped == 3 and back.WhichOneof("body") == "chain"
    assert decode_control(encode_stop("SIGTERM")).stop.reason == "SIGTERM"
    st = ipb.NodeStatus()
    st.chains.add(camera_id="hdr", restarts=2, running=True)
    assert decode_control(encode_status(st)).status.chains[0].restarts == 2
    with pytest.raises(MessageError) as no_body:
        decode_report(ipb.Report(schema_version=1, pid=1).SerializeToString())
    assert no_body.value.reason == "no_payload"
    with pytest.raises(MessageError, match="pid must be >= 1"):
        encode_report(ipb.Report(chain=ipb.ChainStats(camera_id="x")))
    with pytest.raises(MessageError):
        decode_control(b"\xff\xff")
    with pytest.raises(MessageError) as version:
        decode_control(ipb.Control(schema_version=9, stop=ipb.Stop()).SerializeToString())
    assert version.value.reason == "schema_version"
