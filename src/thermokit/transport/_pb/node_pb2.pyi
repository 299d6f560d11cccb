from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class ObjectClass(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    OBJECT_CLASS_UNSPECIFIED: _ClassVar[ObjectClass]
    OBJECT_CLASS_PERSON: _ClassVar[ObjectClass]
    OBJECT_CLASS_CAR: _ClassVar[ObjectClass]
    OBJECT_CLASS_DEBRIS: _ClassVar[ObjectClass]
    OBJECT_CLASS_UNKNOWN: _ClassVar[ObjectClass]

class EventKind(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    EVENT_KIND_UNSPECIFIED: _ClassVar[EventKind]
    EVENT_KIND_ENTER: _ClassVar[EventKind]
    EVENT_KIND_LEAVE: _ClassVar[EventKind]
    EVENT_KIND_DWELL: _ClassVar[EventKind]
    EVENT_KIND_COUNT: _ClassVar[EventKind]
    EVENT_KIND_CROSS: _ClassVar[EventKind]
    EVENT_KIND_DATA_LOST: _ClassVar[EventKind]

class LossReason(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    LOSS_REASON_UNSPECIFIED: _ClassVar[LossReason]
    LOSS_REASON_OUTBOX_FULL: _ClassVar[LossReason]
    LOSS_REASON_DISK_FULL: _ClassVar[LossReason]
    LOSS_REASON_OUTBOX_CORRUPT: _ClassVar[LossReason]
OBJECT_CLASS_UNSPECIFIED: ObjectClass
OBJECT_CLASS_PERSON: ObjectClass
OBJECT_CLASS_CAR: ObjectClass
OBJECT_CLASS_DEBRIS: ObjectClass
OBJECT_CLASS_UNKNOWN: ObjectClass
EVENT_KIND_UNSPECIFIED: EventKind
EVENT_KIND_ENTER: EventKind
EVENT_KIND_LEAVE: EventKind
EVENT_KIND_DWELL: EventKind
EVENT_KIND_COUNT: EventKind
EVENT_KIND_CROSS: EventKind
EVENT_KIND_DATA_LOST: EventKind
LOSS_REASON_UNSPECIFIED: LossReason
LOSS_REASON_OUTBOX_FULL: LossReason
LOSS_REASON_DISK_FULL: LossReason
LOSS_REASON_OUTBOX_CORRUPT: LossReason

class Envelope(_message.Message):
    __slots__ = ("schema_version", "node_id", "boot_epoch", "seq", "sensor_time_s", "wall_time_unix_ns", "ooi_batch", "event_batch", "health", "data_lost", "live_positions")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    NODE_ID_FIELD_NUMBER: _ClassVar[int]
    BOOT_EPOCH_FIELD_NUMBER: _ClassVar[int]
    SEQ_FIELD_NUMBER: _ClassVar[int]
    SENSOR_TIME_S_FIELD_NUMBER: _ClassVar[int]
    WALL_TIME_UNIX_NS_FIELD_NUMBER: _ClassVar[int]
    OOI_BATCH_FIELD_NUMBER: _ClassVar[int]
    EVENT_BATCH_FIELD_NUMBER: _ClassVar[int]
    HEALTH_FIELD_NUMBER: _ClassVar[int]
    DATA_LOST_FIELD_NUMBER: _ClassVar[int]
    LIVE_POSITIONS_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    node_id: str
    boot_epoch: int
    seq: int
    sensor_time_s: float
    wall_time_unix_ns: int
    ooi_batch: OoiBatch
    event_batch: EventBatch
    health: Health
    data_lost: DataLost
    live_positions: LivePositions
    def __init__(self, schema_version: _Optional[int] = ..., node_id: _Optional[str] = ..., boot_epoch: _Optional[int] = ..., seq: _Optional[int] = ..., sensor_time_s: _Optional[float] = ..., wall_time_unix_ns: _Optional[int] = ..., ooi_batch: _Optional[_Union[OoiBatch, _Mapping]] = ..., event_batch: _Optional[_Union[EventBatch, _Mapping]] = ..., health: _Optional[_Union[Health, _Mapping]] = ..., data_lost: _Optional[_Union[DataLost, _Mapping]] = ..., live_positions: _Optional[_Union[LivePositions, _Mapping]] = ...) -> None: ...

class Ack(_message.Message):
    __slots__ = ("schema_version", "node_id", "central_time_unix_ns", "acked")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    NODE_ID_FIELD_NUMBER: _ClassVar[int]
    CENTRAL_TIME_UNIX_NS_FIELD_NUMBER: _ClassVar[int]
    ACKED_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    node_id: str
    central_time_unix_ns: int
    acked: _containers.RepeatedCompositeFieldContainer[AckedSeq]
    def __init__(self, schema_version: _Optional[int] = ..., node_id: _Optional[str] = ..., central_time_unix_ns: _Optional[int] = ..., acked: _Optional[_Iterable[_Union[AckedSeq, _Mapping]]] = ...) -> None: ...

class AckedSeq(_message.Message):
    __slots__ = ("boot_epoch", "seq")
    BOOT_EPOCH_FIELD_NUMBER: _ClassVar[int]
    SEQ_FIELD_NUMBER: _ClassVar[int]
    boot_epoch: int
    seq: int
    def __init__(self, boot_epoch: _Optional[int] = ..., seq: _Optional[int] = ...) -> None: ...

class Position(_message.Message):
    __slots__ = ("x_m", "y_m", "z_m")
    X_M_FIELD_NUMBER: _ClassVar[int]
    Y_M_FIELD_NUMBER: _ClassVar[int]
    Z_M_FIELD_NUMBER: _ClassVar[int]
    x_m: float
    y_m: float
    z_m: float
    def __init__(self, x_m: _Optional[float] = ..., y_m: _Optional[float] = ..., z_m: _Optional[float] = ...) -> None: ...

class Wgs84(_message.Message):
    __slots__ = ("lat_deg", "lon_deg", "alt_m")
    LAT_DEG_FIELD_NUMBER: _ClassVar[int]
    LON_DEG_FIELD_NUMBER: _ClassVar[int]
    ALT_M_FIELD_NUMBER: _ClassVar[int]
    lat_deg: float
    lon_deg: float
    alt_m: float
    def __init__(self, lat_deg: _Optional[float] = ..., lon_deg: _Optional[float] = ..., alt_m: _Optional[float] = ...) -> None: ...

class Velocity(_message.Message):
    __slots__ = ("vx_m_per_s", "vy_m_per_s")
    VX_M_PER_S_FIELD_NUMBER: _ClassVar[int]
    VY_M_PER_S_FIELD_NUMBER: _ClassVar[int]
    vx_m_per_s: float
    vy_m_per_s: float
    def __init__(self, vx_m_per_s: _Optional[float] = ..., vy_m_per_s: _Optional[float] = ...) -> None: ...

class Covariance2(_message.Message):
    __slots__ = ("xx_m2", "xy_m2", "yy_m2")
    XX_M2_FIELD_NUMBER: _ClassVar[int]
    XY_M2_FIELD_NUMBER: _ClassVar[int]
    YY_M2_FIELD_NUMBER: _ClassVar[int]
    xx_m2: float
    xy_m2: float
    yy_m2: float
    def __init__(self, xx_m2: _Optional[float] = ..., xy_m2: _Optional[float] = ..., yy_m2: _Optional[float] = ...) -> None: ...

class OoiBatch(_message.Message):
    __slots__ = ("time_s", "frame_index", "frame", "oois")
    TIME_S_FIELD_NUMBER: _ClassVar[int]
    FRAME_INDEX_FIELD_NUMBER: _ClassVar[int]
    FRAME_FIELD_NUMBER: _ClassVar[int]
    OOIS_FIELD_NUMBER: _ClassVar[int]
    time_s: float
    frame_index: int
    frame: str
    oois: _containers.RepeatedCompositeFieldContainer[Ooi]
    def __init__(self, time_s: _Optional[float] = ..., frame_index: _Optional[int] = ..., frame: _Optional[str] = ..., oois: _Optional[_Iterable[_Union[Ooi, _Mapping]]] = ...) -> None: ...

class Ooi(_message.Message):
    __slots__ = ("id", "object_class", "track_id", "confidence", "position", "wgs84", "velocity", "covariance", "area_m2", "temperature", "boxes")
    ID_FIELD_NUMBER: _ClassVar[int]
    OBJECT_CLASS_FIELD_NUMBER: _ClassVar[int]
    TRACK_ID_FIELD_NUMBER: _ClassVar[int]
    CONFIDENCE_FIELD_NUMBER: _ClassVar[int]
    POSITION_FIELD_NUMBER: _ClassVar[int]
    WGS84_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_FIELD_NUMBER: _ClassVar[int]
    COVARIANCE_FIELD_NUMBER: _ClassVar[int]
    AREA_M2_FIELD_NUMBER: _ClassVar[int]
    TEMPERATURE_FIELD_NUMBER: _ClassVar[int]
    BOXES_FIELD_NUMBER: _ClassVar[int]
    id: int
    object_class: ObjectClass
    track_id: int
    confidence: float
    position: Position
    wgs84: Wgs84
    velocity: Velocity
    covariance: Covariance2
    area_m2: float
    temperature: TemperatureStats
    boxes: _containers.RepeatedCompositeFieldContainer[CameraBox]
    def __init__(self, id: _Optional[int] = ..., object_class: _Optional[_Union[ObjectClass, str]] = ..., track_id: _Optional[int] = ..., confidence: _Optional[float] = ..., position: _Optional[_Union[Position, _Mapping]] = ..., wgs84: _Optional[_Union[Wgs84, _Mapping]] = ..., velocity: _Optional[_Union[Velocity, _Mapping]] = ..., covariance: _Optional[_Union[Covariance2, _Mapping]] = ..., area_m2: _Optional[float] = ..., temperature: _Optional[_Union[TemperatureStats, _Mapping]] = ..., boxes: _Optional[_Iterable[_Union[CameraBox, _Mapping]]] = ...) -> None: ...

class TemperatureStats(_message.Message):
    __slots__ = ("mean_c", "min_c", "max_c")
    MEAN_C_FIELD_NUMBER: _ClassVar[int]
    MIN_C_FIELD_NUMBER: _ClassVar[int]
    MAX_C_FIELD_NUMBER: _ClassVar[int]
    mean_c: float
    min_c: float
    max_c: float
    def __init__(self, mean_c: _Optional[float] = ..., min_c: _Optional[float] = ..., max_c: _Optional[float] = ...) -> None: ...

class CameraBox(_message.Message):
    __slots__ = ("camera_id", "x1_px", "y1_px", "x2_px", "y2_px", "estimated")
    CAMERA_ID_FIELD_NUMBER: _ClassVar[int]
    X1_PX_FIELD_NUMBER: _ClassVar[int]
    Y1_PX_FIELD_NUMBER: _ClassVar[int]
    X2_PX_FIELD_NUMBER: _ClassVar[int]
    Y2_PX_FIELD_NUMBER: _ClassVar[int]
    ESTIMATED_FIELD_NUMBER: _ClassVar[int]
    camera_id: str
    x1_px: float
    y1_px: float
    x2_px: float
    y2_px: float
    estimated: bool
    def __init__(self, camera_id: _Optional[str] = ..., x1_px: _Optional[float] = ..., y1_px: _Optional[float] = ..., x2_px: _Optional[float] = ..., y2_px: _Optional[float] = ..., estimated: _Optional[bool] = ...) -> None: ...

class EventBatch(_message.Message):
    __slots__ = ("events",)
    EVENTS_FIELD_NUMBER: _ClassVar[int]
    events: _containers.RepeatedCompositeFieldContainer[Event]
    def __init__(self, events: _Optional[_Iterable[_Union[Event, _Mapping]]] = ...) -> None: ...

class Event(_message.Message):
    __slots__ = ("kind", "time_s", "track_id", "rule", "frame", "object_class", "position", "wgs84", "attributes", "thumbnail")
    class AttributesEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: AttributeValue
        def __init__(self, key: _Optional[str] = ..., value: _Optional[_Union[AttributeValue, _Mapping]] = ...) -> None: ...
    KIND_FIELD_NUMBER: _ClassVar[int]
    TIME_S_FIELD_NUMBER: _ClassVar[int]
    TRACK_ID_FIELD_NUMBER: _ClassVar[int]
    RULE_FIELD_NUMBER: _ClassVar[int]
    FRAME_FIELD_NUMBER: _ClassVar[int]
    OBJECT_CLASS_FIELD_NUMBER: _ClassVar[int]
    POSITION_FIELD_NUMBER: _ClassVar[int]
    WGS84_FIELD_NUMBER: _ClassVar[int]
    ATTRIBUTES_FIELD_NUMBER: _ClassVar[int]
    THUMBNAIL_FIELD_NUMBER: _ClassVar[int]
    kind: EventKind
    time_s: float
    track_id: int
    rule: str
    frame: str
    object_class: ObjectClass
    position: Position
    wgs84: Wgs84
    attributes: _containers.MessageMap[str, AttributeValue]
    thumbnail: Thumbnail
    def __init__(self, kind: _Optional[_Union[EventKind, str]] = ..., time_s: _Optional[float] = ..., track_id: _Optional[int] = ..., rule: _Optional[str] = ..., frame: _Optional[str] = ..., object_class: _Optional[_Union[ObjectClass, str]] = ..., position: _Optional[_Union[Position, _Mapping]] = ..., wgs84: _Optional[_Union[Wgs84, _Mapping]] = ..., attributes: _Optional[_Mapping[str, AttributeValue]] = ..., thumbnail: _Optional[_Union[Thumbnail, _Mapping]] = ...) -> None: ...

class AttributeValue(_message.Message):
    __slots__ = ("double_value", "int_value", "string_value", "bool_value", "int_list")
    DOUBLE_VALUE_FIELD_NUMBER: _ClassVar[int]
    INT_VALUE_FIELD_NUMBER: _ClassVar[int]
    STRING_VALUE_FIELD_NUMBER: _ClassVar[int]
    BOOL_VALUE_FIELD_NUMBER: _ClassVar[int]
    INT_LIST_FIELD_NUMBER: _ClassVar[int]
    double_value: float
    int_value: int
    string_value: str
    bool_value: bool
    int_list: IntList
    def __init__(self, double_value: _Optional[float] = ..., int_value: _Optional[int] = ..., string_value: _Optional[str] = ..., bool_value: _Optional[bool] = ..., int_list: _Optional[_Union[IntList, _Mapping]] = ...) -> None: ...

class IntList(_message.Message):
    __slots__ = ("values",)
    VALUES_FIELD_NUMBER: _ClassVar[int]
    values: _containers.RepeatedScalarFieldContainer[int]
    def __init__(self, values: _Optional[_Iterable[int]] = ...) -> None: ...

class Thumbnail(_message.Message):
    __slots__ = ("media_type", "data", "camera_id", "ooi_id")
    MEDIA_TYPE_FIELD_NUMBER: _ClassVar[int]
    DATA_FIELD_NUMBER: _ClassVar[int]
    CAMERA_ID_FIELD_NUMBER: _ClassVar[int]
    OOI_ID_FIELD_NUMBER: _ClassVar[int]
    media_type: str
    data: bytes
    camera_id: str
    ooi_id: int
    def __init__(self, media_type: _Optional[str] = ..., data: _Optional[bytes] = ..., camera_id: _Optional[str] = ..., ooi_id: _Optional[int] = ...) -> None: ...

class Health(_message.Message):
    __slots__ = ("period_s", "uptime_s", "cpu_percent", "outbox_messages", "outbox_bytes", "outbox_capacity_bytes", "disk_free_bytes", "clock_offset_s", "queue_depth", "cameras", "temperatures")
    PERIOD_S_FIELD_NUMBER: _ClassVar[int]
    UPTIME_S_FIELD_NUMBER: _ClassVar[int]
    CPU_PERCENT_FIELD_NUMBER: _ClassVar[int]
    OUTBOX_MESSAGES_FIELD_NUMBER: _ClassVar[int]
    OUTBOX_BYTES_FIELD_NUMBER: _ClassVar[int]
    OUTBOX_CAPACITY_BYTES_FIELD_NUMBER: _ClassVar[int]
    DISK_FREE_BYTES_FIELD_NUMBER: _ClassVar[int]
    CLOCK_OFFSET_S_FIELD_NUMBER: _ClassVar[int]
    QUEUE_DEPTH_FIELD_NUMBER: _ClassVar[int]
    CAMERAS_FIELD_NUMBER: _ClassVar[int]
    TEMPERATURES_FIELD_NUMBER: _ClassVar[int]
    period_s: float
    uptime_s: float
    cpu_percent: float
    outbox_messages: int
    outbox_bytes: int
    outbox_capacity_bytes: int
    disk_free_bytes: int
    clock_offset_s: float
    queue_depth: int
    cameras: _containers.RepeatedCompositeFieldContainer[CameraHealth]
    temperatures: _containers.RepeatedCompositeFieldContainer[SensorTemperature]
    def __init__(self, period_s: _Optional[float] = ..., uptime_s: _Optional[float] = ..., cpu_percent: _Optional[float] = ..., outbox_messages: _Optional[int] = ..., outbox_bytes: _Optional[int] = ..., outbox_capacity_bytes: _Optional[int] = ..., disk_free_bytes: _Optional[int] = ..., clock_offset_s: _Optional[float] = ..., queue_depth: _Optional[int] = ..., cameras: _Optional[_Iterable[_Union[CameraHealth, _Mapping]]] = ..., temperatures: _Optional[_Iterable[_Union[SensorTemperature, _Mapping]]] = ...) -> None: ...

class CameraHealth(_message.Message):
    __slots__ = ("camera_id", "frames", "dropped_frames", "queue_depth", "restarts", "running")
    CAMERA_ID_FIELD_NUMBER: _ClassVar[int]
    FRAMES_FIELD_NUMBER: _ClassVar[int]
    DROPPED_FRAMES_FIELD_NUMBER: _ClassVar[int]
    QUEUE_DEPTH_FIELD_NUMBER: _ClassVar[int]
    RESTARTS_FIELD_NUMBER: _ClassVar[int]
    RUNNING_FIELD_NUMBER: _ClassVar[int]
    camera_id: str
    frames: int
    dropped_frames: int
    queue_depth: int
    restarts: int
    running: bool
    def __init__(self, camera_id: _Optional[str] = ..., frames: _Optional[int] = ..., dropped_frames: _Optional[int] = ..., queue_depth: _Optional[int] = ..., restarts: _Optional[int] = ..., running: _Optional[bool] = ...) -> None: ...

class SensorTemperature(_message.Message):
    __slots__ = ("sensor", "temperature_c")
    SENSOR_FIELD_NUMBER: _ClassVar[int]
    TEMPERATURE_C_FIELD_NUMBER: _ClassVar[int]
    sensor: str
    temperature_c: float
    def __init__(self, sensor: _Optional[str] = ..., temperature_c: _Optional[float] = ...) -> None: ...

class DataLost(_message.Message):
    __slots__ = ("boot_epoch", "reason", "ooi_batches", "oois", "events", "other_messages", "bytes", "first_sensor_time_s", "last_sensor_time_s", "seq_ranges")
    BOOT_EPOCH_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    OOI_BATCHES_FIELD_NUMBER: _ClassVar[int]
    OOIS_FIELD_NUMBER: _ClassVar[int]
    EVENTS_FIELD_NUMBER: _ClassVar[int]
    OTHER_MESSAGES_FIELD_NUMBER: _ClassVar[int]
    BYTES_FIELD_NUMBER: _ClassVar[int]
    FIRST_SENSOR_TIME_S_FIELD_NUMBER: _ClassVar[int]
    LAST_SENSOR_TIME_S_FIELD_NUMBER: _ClassVar[int]
    SEQ_RANGES_FIELD_NUMBER: _ClassVar[int]
    boot_epoch: int
    reason: LossReason
    ooi_batches: int
    oois: int
    events: int
    other_messages: int
    bytes: int
    first_sensor_time_s: float
    last_sensor_time_s: float
    seq_ranges: _containers.RepeatedCompositeFieldContainer[SeqRange]
    def __init__(self, boot_epoch: _Optional[int] = ..., reason: _Optional[_Union[LossReason, str]] = ..., ooi_batches: _Optional[int] = ..., oois: _Optional[int] = ..., events: _Optional[int] = ..., other_messages: _Optional[int] = ..., bytes: _Optional[int] = ..., first_sensor_time_s: _Optional[float] = ..., last_sensor_time_s: _Optional[float] = ..., seq_ranges: _Optional[_Iterable[_Union[SeqRange, _Mapping]]] = ...) -> None: ...

class SeqRange(_message.Message):
    __slots__ = ("first", "last")
    FIRST_FIELD_NUMBER: _ClassVar[int]
    LAST_FIELD_NUMBER: _ClassVar[int]
    first: int
    last: int
    def __init__(self, first: _Optional[int] = ..., last: _Optional[int] = ...) -> None: ...

class LivePositions(_message.Message):
    __slots__ = ("time_s", "frame", "positions")
    TIME_S_FIELD_NUMBER: _ClassVar[int]
    FRAME_FIELD_NUMBER: _ClassVar[int]
    POSITIONS_FIELD_NUMBER: _ClassVar[int]
    time_s: float
    frame: str
    positions: _containers.RepeatedCompositeFieldContainer[LivePosition]
    def __init__(self, time_s: _Optional[float] = ..., frame: _Optional[str] = ..., positions: _Optional[_Iterable[_Union[LivePosition, _Mapping]]] = ...) -> None: ...

class LivePosition(_message.Message):
    __slots__ = ("track_id", "object_class", "position", "wgs84", "velocity")
    TRACK_ID_FIELD_NUMBER: _ClassVar[int]
    OBJECT_CLASS_FIELD_NUMBER: _ClassVar[int]
    POSITION_FIELD_NUMBER: _ClassVar[int]
    WGS84_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_FIELD_NUMBER: _ClassVar[int]
    track_id: int
    object_class: ObjectClass
    position: Position
    wgs84: Wgs84
    velocity: Velocity
    def __init__(self, track_id: _Optional[int] = ..., object_class: _Optional[_Union[ObjectClass, str]] = ..., position: _Optional[_Union[Position, _Mapping]] = ..., wgs84: _Optional[_Union[Wgs84, _Mapping]] = ..., velocity: _Optional[_Union[Velocity, _Mapping]] = ...) -> None: ...
