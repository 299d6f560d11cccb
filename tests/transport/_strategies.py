"""Hypothesis strategies for valid node-protocol messages (tests only)."""

from __future__ import annotations

from hypothesis import strategies as st

from thermokit.rules import NO_TRACK, Event
from thermokit.transport import MAX_NAME_CHARS, pb
from thermokit.transport._validate import NODE_ID_PATTERN

INT64 = st.integers(-(2**63), 2**63 - 1)
UINT64 = st.integers(0, 2**64 - 1)
finite = st.floats(allow_nan=False, allow_infinity=False)
non_negative = st.floats(min_value=0.0, allow_nan=False, allow_infinity=False)
names = st.text(min_size=1, max_size=MAX_NAME_CHARS)
node_ids = st.from_regex(NODE_ID_PATTERN, fullmatch=True)
track_ids = st.integers(-1, 2**63 - 1)
classes = st.sampled_from(
    [pb.OBJECT_CLASS_PERSON, pb.OBJECT_CLASS_CAR, pb.OBJECT_CLASS_DEBRIS, pb.OBJECT_CLASS_UNKNOWN]
)
positions = st.builds(pb.Position, x_m=finite, y_m=finite, z_m=finite)
wgs84s = st.builds(
    pb.Wgs84,
    lat_deg=st.floats(-90, 90),
    lon_deg=st.floats(-180, 180),
    alt_m=st.floats(-500, 9000),
)
velocities = st.builds(pb.Velocity, vx_m_per_s=finite, vy_m_per_s=finite)
KNOWN_KEYS = frozenset({"dwell_s", "count", "previous", "threshold", "direction", "track_ids"})


@st.composite
def covariances(draw: st.DrawFn) -> pb.Covariance2:
    xx, yy = draw(st.floats(0, 1e6)), draw(st.floats(0, 1e6))
    rho = draw(st.floats(-1, 1))
    return pb.Covariance2(xx_m2=xx, yy_m2=yy, xy_m2=rho * (xx * yy) ** 0.5 * (1 - 1e-12))


@st.composite
def temperatures(draw: st.DrawFn) -> pb.TemperatureStats:
    low, mid, high = sorted(draw(st.lists(st.floats(-273.15, 2000), min_size=3, max_size=3)))
    return pb.TemperatureStats(min_c=low, mean_c=mid, max_c=high)


@st.composite
def boxes(draw: st.DrawFn) -> pb.CameraBox:
    x1, x2 = sorted(draw(st.lists(st.floats(-1e4, 1e4), min_size=2, max_size=2)))
    y1, y2 = sorted(draw(st.lists(st.floats(-1e4, 1e4), min_size=2, max_size=2)))
    return pb.CameraBox(
        camera_id=draw(names), x1_px=x1, y1_px=y1, x2_px=x2, y2_px=y2, estimated=draw(st.booleans())
    )


@st.composite
def oois(draw: st.DrawFn) -> pb.Ooi:
    ooi = pb.Ooi(
        id=draw(UINT64),
        object_class=draw(classes),
        track_id=draw(track_ids),
        confidence=draw(st.floats(0, 1)),
        position=draw(positions),
        boxes=draw(st.lists(boxes(), max_size=3)),
    )
    for name, strategy in (
        ("wgs84", wgs84s),
        ("velocity", velocities),
        ("covariance", covariances()),
        ("temperature", temperatures()),
    ):
        if draw(st.booleans()):
            getattr(ooi, name).CopyFrom(draw(strategy))
    if draw(st.booleans()):
        ooi.area_m2 = draw(non_negative)
    return ooi


ooi_batches = st.builds(
    pb.OoiBatch,
    time_s=finite,
    frame_index=UINT64,
    frame=names,
    oois=st.lists(oois(), max_size=8),
)

_extra_values = st.one_of(
    INT64,
    finite,
    st.text(max_size=MAX_NAME_CHARS),
    st.booleans(),
    st.lists(INT64, max_size=5).map(tuple),
)
extra_attributes = st.dictionaries(
    names.filter(lambda k: k not in KNOWN_KEYS), _extra_values, max_size=3
)


@st.composite
def rule_events(draw: st.DrawFn) -> Event:
    """A thermokit.rules.Event of any kind with the attributes ZoneMonitor writes for it."""
    kind = draw(st.sampled_from(["enter", "leave", "dwell", "count", "cross"]))
    xy = st.tuples(finite, finite)
    position = draw(st.none() | xy)
    track = draw(track_ids)
    attributes: dict[str, object] = {}
    if kind == "dwell":
        attributes["dwell_s"] = draw(non_negative)
    elif kind == "count":
        track, position = NO_TRACK, None
        count, previous, threshold = draw(
            st.lists(st.integers(0, 2**63 - 1), min_size=3, max_size=3)
        )
        attributes |= {
            "count": count,
            "previous": previous,
            "threshold": threshold,
            "direction": draw(st.sampled_from(["up", "down"])),
            "track_ids": tuple(draw(st.lists(st.integers(0, 2**63 - 1), max_size=6))),
        }
    elif kind == "cross":
        position = draw(xy)
        attributes["direction"] = draw(st.sampled_from(["in", "out"]))
    attributes |= draw(extra_attributes)
    return Event(kind, draw(finite), track, draw(names), position, draw(names), attributes)  # type: ignore[arg-type]


healths = st.builds(
    pb.Health,
    period_s=st.floats(1e-3, 1e6),
    uptime_s=non_negative,
    cpu_percent=st.floats(0, 100),
    outbox_messages=UINT64,
    outbox_bytes=UINT64,
    outbox_capacity_bytes=UINT64,
    disk_free_bytes=UINT64,
    queue_depth=st.integers(0, 2**32 - 1),
    cameras=st.lists(
        st.builds(
            pb.CameraHealth,
            camera_id=names,
            frames=UINT64,
            dropped_frames=UINT64,
            queue_depth=st.integers(0, 2**32 - 1),
            restarts=st.integers(0, 2**32 - 1),
            running=st.booleans(),
        ),
        max_size=3,
    ),
    temperatures=st.lists(
        st.builds(pb.SensorTemperature, sensor=names, temperature_c=st.floats(-273.15, 500)),
        max_size=3,
    ),
)


@st.composite
def data_losts(draw: st.DrawFn) -> pb.DataLost:
    ranges = [
        pb.SeqRange(first=a, last=b)
        for a, b in (
            sorted(pair)
            for pair in draw(
                st.lists(
                    st.lists(st.integers(1, 2**64 - 1), min_size=2, max_size=2),
                    min_size=1,
                    max_size=4,
                )
            )
        )
    ]
    t0, t1 = sorted(draw(st.lists(finite, min_size=2, max_size=2)))
    return pb.DataLost(
        boot_epoch=draw(st.integers(1, 2**64 - 1)),
        reason=draw(
            st.sampled_from(
                [
                    pb.LOSS_REASON_OUTBOX_FULL,
                    pb.LOSS_REASON_DISK_FULL,
                    pb.LOSS_REASON_OUTBOX_CORRUPT,
                ]
            )
        ),
        ooi_batches=draw(UINT64),
        oois=draw(UINT64),
        events=draw(UINT64),
        other_messages=draw(UINT64),
        bytes=draw(UINT64),
        first_sensor_time_s=t0,
        last_sensor_time_s=t1,
        seq_ranges=ranges,
    )


live_positions = st.builds(
    pb.LivePositions,
    time_s=finite,
    frame=names,
    positions=st.lists(
        st.builds(
            pb.LivePosition,
            track_id=st.integers(0, 2**63 - 1),
            object_class=classes,
            position=positions,
            wgs84=st.none() | wgs84s,
            velocity=st.none() | velocities,
        ),
        max_size=8,
    ),
)
