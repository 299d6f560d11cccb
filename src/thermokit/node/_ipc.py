"""The node's internal messages (``proto/thermokit/node/v1/internal.proto``) to bytes and back.

What crosses processes inside one node: a camera's :class:`~thermokit.node.Observation` s of
one frame (:class:`CameraObservations`, chain → fusion), heartbeats with counters (``Report``,
every process → supervisor) and commands (``Control``, supervisor → processes). Every
decoder checks the size before parsing, then the schema version and every field, and raises
:class:`~thermokit.transport.MessageError` — and nothing else — on bad input, so that a
receiver counts a malformed or hostile message (``MessageError.reason``) and goes on.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from google.protobuf.message import DecodeError, Message

from thermokit.fusion import Observation
from thermokit.transport import MessageError
from thermokit.transport._pb import internal_pb2 as ipb

#: Version of ``internal.proto`` this code writes and the only one it reads.
INTERNAL_SCHEMA_VERSION = 1
#: Largest internal message accepted, bytes (observations of one frame: ~100 bytes each).
MAX_INTERNAL_BYTES = 1 << 20
#: Most observations in one :class:`CameraObservations`.
MAX_OBSERVATIONS = 4096
#: Largest thumbnail in an observation, bytes.
MAX_THUMBNAIL_BYTES = 65_536
_MAX_NAME = 128
_MAX_TEXT = 512


@dataclass(frozen=True)
class CameraObservations:
    """The observations of one camera in one frame, as the fusion receives them.

    Attributes
    ----------
    camera_id : str
    frame_index : int
    time_s : float
        The frame's time, seconds, sensor clock.
    capture_monotonic_s : float
        When the frame was captured, seconds of the node's ``time.monotonic()`` (latency).
    process_s : float
        Time ``chain.process`` took, seconds.
    incarnation : int
        Which start of the chain process sent it (0 first, +1 per restart).
    observations : tuple of Observation
    """

    camera_id: str
    frame_index: int
    time_s: float
    capture_monotonic_s: float
    process_s: float
    incarnation: int
    observations: tuple[Observation, ...]


def _parse(msg: Message, data: object, what: str, max_bytes: int) -> None:
    if not isinstance(data, bytes | bytearray | memoryview):
        raise MessageError(
            f"a {what} is decoded from bytes, got {type(data).__name__}", reason="malformed"
        )
    size = data.nbytes if isinstance(data, memoryview) else len(data)
    if size > max_bytes:
        raise MessageError(
            f"the {what} is {size} bytes, more than the limit of {max_bytes}", reason="too_large"
        )
    try:
        msg.ParseFromString(bytes(data))
    except DecodeError as exc:
        raise MessageError(
            f"the {size} bytes are not a {what} (truncated, corrupt or another protocol): {exc}",
            reason="malformed",
        ) from exc
    version = getattr(msg, "schema_version", INTERNAL_SCHEMA_VERSION)
    if version != INTERNAL_SCHEMA_VERSION:
        raise MessageError(
            f"the {what} has internal schema version {version}, this node reads "
            f"{INTERNAL_SCHEMA_VERSION}: every process of a node must run the same thermokit "
            "(restart the whole node after an upgrade)",
            reason="schema_version",
        )


def _invalid(what: str) -> MessageError:
    return MessageError(what, reason="invalid")


def _finite(value: float, name: str, *, low: float | None = None) -> float:
    if not math.isfinite(value) or (low is not None and value < low):
        bound = "" if low is None else f" and >= {low}"
        raise _invalid(f"{name} must be finite{bound}, got {value!r}")
    return value


def _name(value: str, name: str, *, empty_ok: bool = False, limit: int = _MAX_NAME) -> str:
    if (not value and not empty_ok) or len(value) > limit:
        raise _invalid(f"{name} must be {0 if empty_ok else 1}-{limit} characters, got {value!r}")
    return value


def _opt(msg: Message, field: str) -> float:
    if not msg.HasField(field):
        return math.nan
    return _finite(getattr(msg, field), field)


def _set_opt(msg: Message, field: str, value: float) -> None:
    if math.isfinite(value):
        setattr(msg, field, value)


# -- camera observations ---------------------------------------------------------------------


def encode_observations(
    camera_id: str,
    frame_index: int,
    time_s: float,
    observations: Sequence[Observation],
    *,
    capture_monotonic_s: float,
    process_s: float,
    incarnation: int = 0,
) -> bytes:
    """Serialise one frame's observations of one camera (``CameraObservations``).

    Parameters
    ----------
    camera_id : str
        The camera (1-128 characters); every observation must carry it.
    frame_index : int
        The frame's index, >= 0.
    time_s : float
        The frame's time, seconds, finite.
    observations : sequence of Observation
        At most :data:`MAX_OBSERVATIONS`; may be empty (the camera saw nothing).
    capture_monotonic_s, process_s : float
        When the frame was captured (``time.monotonic()``) and how long the chain took, s.
    incarnation : int
        The chain process's start count.

    Raises
    ------
    MessageError
        A value out of range (reason ``"invalid"``); decoding would refuse it.
    """
    msg = ipb.CameraObservations()
    try:
        msg.schema_version = INTERNAL_SCHEMA_VERSION
        msg.camera_id = camera_id
        msg.frame_index = frame_index
        msg.time_s = time_s
        msg.capture_monotonic_s = capture_monotonic_s
        msg.process_s = process_s
        msg.incarnation = incarnation
        for obs in observations:
            if not isinstance(obs, Observation):
                raise _invalid(f"observations must be Observation, got {type(obs).__name__}")
            if obs.camera != camera_id or obs.frame_index != frame_index:
                raise _invalid(
                    f"an observation of camera {obs.camera!r}, frame {obs.frame_index} in the "
                    f"message of {camera_id!r}, frame {frame_index}"
                )
            o = msg.observations.add()
            o.x0_px, o.y0_px, o.x1_px, o.y1_px = (float(v) for v in obs.box_px)
            o.ref_u_px, o.ref_v_px = (float(v) for v in obs.ref_px)
            xyz = tuple(float(v) for v in obs.xyz_m)
            if all(math.isfinite(v) for v in xyz):
                o.position.x_m, o.position.y_m, o.position.z_m = xyz
            o.plane = obs.plane
            o.sigma_m = float(obs.sigma_m)
            _set_opt(o, "area_m2", float(obs.area_m2))
            _set_opt(o, "height_m", float(obs.height_m))
            _set_opt(o, "temp_mean_c", float(obs.temp_mean_c))
            _set_opt(o, "temp_max_c", float(obs.temp_max_c))
            _set_opt(o, "temp_min_c", float(obs.temp_min_c))
            if math.isfinite(obs.lat_deg) and math.isfinite(obs.lon_deg):
                o.lat_deg, o.lon_deg = float(obs.lat_deg), float(obs.lon_deg)
                o.alt_m = float(obs.alt_m) if math.isfinite(obs.alt_m) else 0.0
            if obs.view_xy is not None:
                o.view.east_m, o.view.north_m = (float(v) for v in obs.view_xy)
            if obs.thumbnail is not None:
                img = np.ascontiguousarray(obs.thumbnail, dtype=np.uint8)
                if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] != 3):
                    raise _invalid(f"a thumbnail is (h, w) or (h, w, 3) uint8, got {img.shape}")
                o.thumbnail.height_px, o.thumbnail.width_px = img.shape[:2]
                o.thumbnail.channels = 1 if img.ndim == 2 else 3
                o.thumbnail.pixels = img.tobytes()
    except (TypeError, ValueError) as exc:
        raise _invalid(f"an observation field is out of range or of the wrong type: {exc}") from exc
    _check_observations(msg)
    return msg.SerializeToString()


def _check_observations(msg: ipb.CameraObservations) -> None:
    _name(msg.camera_id, "camera_id")
    _finite(msg.time_s, "time_s")
    _finite(msg.capture_monotonic_s, "capture_monotonic_s", low=0.0)
    _finite(msg.process_s, "process_s", low=0.0)
    if len(msg.observations) > MAX_OBSERVATIONS:
        raise _invalid(
            f"{len(msg.observations)} observations in one frame, more than {MAX_OBSERVATIONS}"
        )
    for o in msg.observations:
        for f in ("x0_px", "y0_px", "x1_px", "y1_px", "ref_u_px", "ref_v_px"):
            _finite(getattr(o, f), f)
        if o.x0_px > o.x1_px or o.y0_px > o.y1_px:
            raise _invalid(f"box ({o.x0_px}, {o.y0_px}, {o.x1_px}, {o.y1_px}) is inverted")
        _name(o.plane, "plane", empty_ok=True)
        if o.HasField("position"):
            for f in ("x_m", "y_m", "z_m"):
                _finite(getattr(o.position, f), f)
            if not (math.isfinite(o.sigma_m) and o.sigma_m > 0):
                raise _invalid(f"sigma_m must be finite and > 0 with a position, got {o.sigma_m}")
        elif not (math.isnan(o.sigma_m) or o.sigma_m >= 0):
            raise _invalid(f"sigma_m must be >= 0 or NaN, got {o.sigma_m}")
        if o.HasField("area_m2"):
            _finite(o.area_m2, "area_m2", low=0.0)
        for f in ("height_m", "temp_mean_c", "temp_max_c", "temp_min_c"):
            _opt(o, f)
        for f in ("temp_mean_c", "temp_max_c", "temp_min_c"):
            if o.HasField(f) and getattr(o, f) < -273.15:
                raise _invalid(f"{f} is below absolute zero: {getattr(o, f)}")
        if o.HasField("lat_deg") != o.HasField("lon_deg"):
            raise _invalid("lat_deg and lon_deg come together")
        if o.HasField("lat_deg") and not (
            -90 <= o.lat_deg <= 90 and -180 <= o.lon_deg <= 180 and math.isfinite(o.alt_m)
        ):
            raise _invalid(f"WGS84 ({o.lat_deg}, {o.lon_deg}, {o.alt_m}) is out of range")
        if o.HasField("view"):
            _finite(o.view.east_m, "view.east_m")
            _finite(o.view.north_m, "view.north_m")
        if o.HasField("thumbnail"):
            p = o.thumbnail
            if not (p.width_px >= 1 and p.height_px >= 1 and p.channels in (1, 3)):
                raise _invalid(f"thumbnail {p.width_px}x{p.height_px}x{p.channels} is not valid")
            if len(p.pixels) > MAX_THUMBNAIL_BYTES or len(p.pixels) != (
                p.width_px * p.height_px * p.channels
            ):
                raise _invalid(
                    f"thumbnail has {len(p.pixels)} bytes for {p.width_px}x{p.height_px}x"
                    f"{p.channels} (at most {MAX_THUMBNAIL_BYTES})"
                )


def _patch(p: ipb.Patch) -> np.ndarray:
    shape = (p.height_px, p.width_px) if p.channels == 1 else (p.height_px, p.width_px, 3)
    return np.frombuffer(p.pixels, np.uint8).reshape(shape).copy()


def decode_observations(
    data: bytes | bytearray | memoryview, *, max_bytes: int = MAX_INTERNAL_BYTES
) -> CameraObservations:
    """Parse and check one ``CameraObservations``; raises only :class:`MessageError`.

    Returns
    -------
    CameraObservations
        With :class:`~thermokit.node.Observation` s (unknown values NaN, a point on no
        plane ``xyz_m`` NaN).
    """
    msg = ipb.CameraObservations()
    _parse(msg, data, "CameraObservations", max_bytes)
    _check_observations(msg)
    cam, idx, t = msg.camera_id, int(msg.frame_index), float(msg.time_s)
    nan3 = (math.nan, math.nan, math.nan)
    obs = tuple(
        Observation(
            camera=cam,
            frame_index=idx,
            t=t,
            box_px=(o.x0_px, o.y0_px, o.x1_px, o.y1_px),
            ref_px=(o.ref_u_px, o.ref_v_px),
            xyz_m=(o.position.x_m, o.position.y_m, o.position.z_m)
            if o.HasField("position")
            else nan3,
            plane=o.plane,
            sigma_m=o.sigma_m,
            area_m2=_opt(o, "area_m2"),
            height_m=_opt(o, "height_m"),
            temp_mean_c=_opt(o, "temp_mean_c"),
            temp_max_c=_opt(o, "temp_max_c"),
            temp_min_c=_opt(o, "temp_min_c"),
            lat_deg=_opt(o, "lat_deg"),
            lon_deg=_opt(o, "lon_deg"),
            alt_m=_opt(o, "alt_m"),
            view_xy=(o.view.east_m, o.view.north_m) if o.HasField("view") else None,
            thumbnail=_patch(o.thumbnail) if o.HasField("thumbnail") else None,
        )
        for o in msg.observations
    )
    return CameraObservations(
        cam, idx, t, msg.capture_monotonic_s, msg.process_s, msg.incarnation, obs
    )


# -- reports (heartbeats) --------------------------------------------------------------------


def encode_report(report: ipb.Report) -> bytes:
    """Serialise a ``Report`` (schema version set here); checked as :func:`decode_report` does."""
    report.schema_version = INTERNAL_SCHEMA_VERSION
    _check_report(report)
    return report.SerializeToString()


def _check_report(r: ipb.Report) -> None:
    if r.pid < 1:
        raise _invalid(f"pid must be >= 1, got {r.pid}")
    _finite(r.cpu_s, "cpu_s", low=0.0)
    _finite(r.uptime_s, "uptime_s", low=0.0)
    _name(r.last_error, "last_error", empty_ok=True, limit=_MAX_TEXT)
    body = r.WhichOneof("body")
    if body is None:
        raise MessageError("a Report without a body (chain or fusion)", reason="no_payload")
    if body == "chain":
        _name(r.chain.camera_id, "camera_id")
        _finite(r.chain.mean_process_s, "mean_process_s", low=0.0)
    else:
        f = r.fusion
        for name in (
            "latency_p50_s",
            "latency_p99_s",
            "event_latency_p50_s",
            "event_latency_p99_s",
        ):
            _finite(getattr(f, name), name, low=0.0)


def decode_report(data: bytes | bytearray | memoryview, *, max_bytes: int = 65_536) -> ipb.Report:
    """Parse and check one ``Report``; raises only :class:`MessageError`."""
    msg = ipb.Report()
    _parse(msg, data, "Report", max_bytes)
    _check_report(msg)
    return msg


# -- control ---------------------------------------------------------------------------------


def encode_stop(reason: str) -> bytes:
    """A ``Control`` that tells a process to finish (flush, close, exit)."""
    msg = ipb.Control(schema_version=INTERNAL_SCHEMA_VERSION)
    msg.stop.reason = reason[:_MAX_TEXT]
    return msg.SerializeToString()


def encode_status(status: ipb.NodeStatus) -> bytes:
    """A ``Control`` carrying the supervisor's view of the chains (for the node's Health)."""
    msg = ipb.Control(schema_version=INTERNAL_SCHEMA_VERSION)
    msg.status.CopyFrom(status)
    _check_control(msg)
    return msg.SerializeToString()


def encode_start(start_monotonic_s: float) -> bytes:
    """A ``Control`` that lets the chains read their sources (paced from ``start_monotonic_s``)."""
    msg = ipb.Control(schema_version=INTERNAL_SCHEMA_VERSION)
    msg.start.start_monotonic_s = start_monotonic_s
    _check_control(msg)
    return msg.SerializeToString()


def _check_control(msg: ipb.Control) -> None:
    which = msg.WhichOneof("command")
    if which is None:
        raise MessageError("a Control without a command", reason="no_payload")
    if which == "start":
        _finite(msg.start.start_monotonic_s, "start_monotonic_s", low=0.0)
    elif which == "stop":
        _name(msg.stop.reason, "reason", empty_ok=True, limit=_MAX_TEXT)
    else:
        for c in msg.status.chains:
            _name(c.camera_id, "camera_id")


def decode_control(data: bytes | bytearray | memoryview, *, max_bytes: int = 65_536) -> ipb.Control:
    """Parse and check one ``Control``; raises only :class:`MessageError`."""
    msg = ipb.Control()
    _parse(msg, data, "Control", max_bytes)
    _check_control(msg)
    return msg
