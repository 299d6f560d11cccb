from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class CameraObservations(_message.Message):
    __slots__ = ("schema_version", "camera_id", "frame_index", "time_s", "capture_monotonic_s", "process_s", "incarnation", "observations")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    CAMERA_ID_FIELD_NUMBER: _ClassVar[int]
    FRAME_INDEX_FIELD_NUMBER: _ClassVar[int]
    TIME_S_FIELD_NUMBER: _ClassVar[int]
    CAPTURE_MONOTONIC_S_FIELD_NUMBER: _ClassVar[int]
    PROCESS_S_FIELD_NUMBER: _ClassVar[int]
    INCARNATION_FIELD_NUMBER: _ClassVar[int]
    OBSERVATIONS_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    camera_id: str
    frame_index: int
    time_s: float
    capture_monotonic_s: float
    process_s: float
    incarnation: int
    observations: _containers.RepeatedCompositeFieldContainer[ObservationMsg]
    def __init__(self, schema_version: _Optional[int] = ..., camera_id: _Optional[str] = ..., frame_index: _Optional[int] = ..., time_s: _Optional[float] = ..., capture_monotonic_s: _Optional[float] = ..., process_s: _Optional[float] = ..., incarnation: _Optional[int] = ..., observations: _Optional[_Iterable[_Union[ObservationMsg, _Mapping]]] = ...) -> None: ...

class ObservationMsg(_message.Message):
    __slots__ = ("x0_px", "y0_px", "x1_px", "y1_px", "ref_u_px", "ref_v_px", "position", "plane", "sigma_m", "area_m2", "height_m", "temp_mean_c", "temp_max_c", "temp_min_c", "lat_deg", "lon_deg", "alt_m", "view", "thumbnail")
    X0_PX_FIELD_NUMBER: _ClassVar[int]
    Y0_PX_FIELD_NUMBER: _ClassVar[int]
    X1_PX_FIELD_NUMBER: _ClassVar[int]
    Y1_PX_FIELD_NUMBER: _ClassVar[int]
    REF_U_PX_FIELD_NUMBER: _ClassVar[int]
    REF_V_PX_FIELD_NUMBER: _ClassVar[int]
    POSITION_FIELD_NUMBER: _ClassVar[int]
    PLANE_FIELD_NUMBER: _ClassVar[int]
    SIGMA_M_FIELD_NUMBER: _ClassVar[int]
    AREA_M2_FIELD_NUMBER: _ClassVar[int]
    HEIGHT_M_FIELD_NUMBER: _ClassVar[int]
    TEMP_MEAN_C_FIELD_NUMBER: _ClassVar[int]
    TEMP_MAX_C_FIELD_NUMBER: _ClassVar[int]
    TEMP_MIN_C_FIELD_NUMBER: _ClassVar[int]
    LAT_DEG_FIELD_NUMBER: _ClassVar[int]
    LON_DEG_FIELD_NUMBER: _ClassVar[int]
    ALT_M_FIELD_NUMBER: _ClassVar[int]
    VIEW_FIELD_NUMBER: _ClassVar[int]
    THUMBNAIL_FIELD_NUMBER: _ClassVar[int]
    x0_px: float
    y0_px: float
    x1_px: float
    y1_px: float
    ref_u_px: float
    ref_v_px: float
    position: SitePoint
    plane: str
    sigma_m: float
    area_m2: float
    height_m: float
    temp_mean_c: float
    temp_max_c: float
    temp_min_c: float
    lat_deg: float
    lon_deg: float
    alt_m: float
    view: GroundDirection
    thumbnail: Patch
    def __init__(self, x0_px: _Optional[float] = ..., y0_px: _Optional[float] = ..., x1_px: _Optional[float] = ..., y1_px: _Optional[float] = ..., ref_u_px: _Optional[float] = ..., ref_v_px: _Optional[float] = ..., position: _Optional[_Union[SitePoint, _Mapping]] = ..., plane: _Optional[str] = ..., sigma_m: _Optional[float] = ..., area_m2: _Optional[float] = ..., height_m: _Optional[float] = ..., temp_mean_c: _Optional[float] = ..., temp_max_c: _Optional[float] = ..., temp_min_c: _Optional[float] = ..., lat_deg: _Optional[float] = ..., lon_deg: _Optional[float] = ..., alt_m: _Optional[float] = ..., view: _Optional[_Union[GroundDirection, _Mapping]] = ..., thumbnail: _Optional[_Union[Patch, _Mapping]] = ...) -> None: ...

class GroundDirection(_message.Message):
    __slots__ = ("east_m", "north_m")
    EAST_M_FIELD_NUMBER: _ClassVar[int]
    NORTH_M_FIELD_NUMBER: _ClassVar[int]
    east_m: float
    north_m: float
    def __init__(self, east_m: _Optional[float] = ..., north_m: _Optional[float] = ...) -> None: ...

class Patch(_message.Message):
    __slots__ = ("width_px", "height_px", "channels", "pixels")
    WIDTH_PX_FIELD_NUMBER: _ClassVar[int]
    HEIGHT_PX_FIELD_NUMBER: _ClassVar[int]
    CHANNELS_FIELD_NUMBER: _ClassVar[int]
    PIXELS_FIELD_NUMBER: _ClassVar[int]
    width_px: int
    height_px: int
    channels: int
    pixels: bytes
    def __init__(self, width_px: _Optional[int] = ..., height_px: _Optional[int] = ..., channels: _Optional[int] = ..., pixels: _Optional[bytes] = ...) -> None: ...

class SitePoint(_message.Message):
    __slots__ = ("x_m", "y_m", "z_m")
    X_M_FIELD_NUMBER: _ClassVar[int]
    Y_M_FIELD_NUMBER: _ClassVar[int]
    Z_M_FIELD_NUMBER: _ClassVar[int]
    x_m: float
    y_m: float
    z_m: float
    def __init__(self, x_m: _Optional[float] = ..., y_m: _Optional[float] = ..., z_m: _Optional[float] = ...) -> None: ...

class Report(_message.Message):
    __slots__ = ("schema_version", "pid", "incarnation", "cpu_s", "uptime_s", "finished", "last_error", "failed", "chain", "fusion")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    PID_FIELD_NUMBER: _ClassVar[int]
    INCARNATION_FIELD_NUMBER: _ClassVar[int]
    CPU_S_FIELD_NUMBER: _ClassVar[int]
    UPTIME_S_FIELD_NUMBER: _ClassVar[int]
    FINISHED_FIELD_NUMBER: _ClassVar[int]
    LAST_ERROR_FIELD_NUMBER: _ClassVar[int]
    FAILED_FIELD_NUMBER: _ClassVar[int]
    CHAIN_FIELD_NUMBER: _ClassVar[int]
    FUSION_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    pid: int
    incarnation: int
    cpu_s: float
    uptime_s: float
    finished: bool
    last_error: str
    failed: bool
    chain: ChainStats
    fusion: FusionStats
    def __init__(self, schema_version: _Optional[int] = ..., pid: _Optional[int] = ..., incarnation: _Optional[int] = ..., cpu_s: _Optional[float] = ..., uptime_s: _Optional[float] = ..., finished: _Optional[bool] = ..., last_error: _Optional[str] = ..., failed: _Optional[bool] = ..., chain: _Optional[_Union[ChainStats, _Mapping]] = ..., fusion: _Optional[_Union[FusionStats, _Mapping]] = ...) -> None: ...

class ChainStats(_message.Message):
    __slots__ = ("camera_id", "frames_read", "frames_processed", "frames_dropped", "frames_bad", "send_dropped", "queue_depth", "mean_process_s")
    CAMERA_ID_FIELD_NUMBER: _ClassVar[int]
    FRAMES_READ_FIELD_NUMBER: _ClassVar[int]
    FRAMES_PROCESSED_FIELD_NUMBER: _ClassVar[int]
    FRAMES_DROPPED_FIELD_NUMBER: _ClassVar[int]
    FRAMES_BAD_FIELD_NUMBER: _ClassVar[int]
    SEND_DROPPED_FIELD_NUMBER: _ClassVar[int]
    QUEUE_DEPTH_FIELD_NUMBER: _ClassVar[int]
    MEAN_PROCESS_S_FIELD_NUMBER: _ClassVar[int]
    camera_id: str
    frames_read: int
    frames_processed: int
    frames_dropped: int
    frames_bad: int
    send_dropped: int
    queue_depth: int
    mean_process_s: float
    def __init__(self, camera_id: _Optional[str] = ..., frames_read: _Optional[int] = ..., frames_processed: _Optional[int] = ..., frames_dropped: _Optional[int] = ..., frames_bad: _Optional[int] = ..., send_dropped: _Optional[int] = ..., queue_depth: _Optional[int] = ..., mean_process_s: _Optional[float] = ...) -> None: ...

class FusionStats(_message.Message):
    __slots__ = ("frame_sets", "partial_sets", "dropped_sets", "late_messages", "rejected_messages", "oois", "events", "published", "queue_depth", "latency_p50_s", "latency_p99_s", "event_latency_p50_s", "event_latency_p99_s", "event_sets")
    FRAME_SETS_FIELD_NUMBER: _ClassVar[int]
    PARTIAL_SETS_FIELD_NUMBER: _ClassVar[int]
    DROPPED_SETS_FIELD_NUMBER: _ClassVar[int]
    LATE_MESSAGES_FIELD_NUMBER: _ClassVar[int]
    REJECTED_MESSAGES_FIELD_NUMBER: _ClassVar[int]
    OOIS_FIELD_NUMBER: _ClassVar[int]
    EVENTS_FIELD_NUMBER: _ClassVar[int]
    PUBLISHED_FIELD_NUMBER: _ClassVar[int]
    QUEUE_DEPTH_FIELD_NUMBER: _ClassVar[int]
    LATENCY_P50_S_FIELD_NUMBER: _ClassVar[int]
    LATENCY_P99_S_FIELD_NUMBER: _ClassVar[int]
    EVENT_LATENCY_P50_S_FIELD_NUMBER: _ClassVar[int]
    EVENT_LATENCY_P99_S_FIELD_NUMBER: _ClassVar[int]
    EVENT_SETS_FIELD_NUMBER: _ClassVar[int]
    frame_sets: int
    partial_sets: int
    dropped_sets: int
    late_messages: int
    rejected_messages: int
    oois: int
    events: int
    published: int
    queue_depth: int
    latency_p50_s: float
    latency_p99_s: float
    event_latency_p50_s: float
    event_latency_p99_s: float
    event_sets: int
    def __init__(self, frame_sets: _Optional[int] = ..., partial_sets: _Optional[int] = ..., dropped_sets: _Optional[int] = ..., late_messages: _Optional[int] = ..., rejected_messages: _Optional[int] = ..., oois: _Optional[int] = ..., events: _Optional[int] = ..., published: _Optional[int] = ..., queue_depth: _Optional[int] = ..., latency_p50_s: _Optional[float] = ..., latency_p99_s: _Optional[float] = ..., event_latency_p50_s: _Optional[float] = ..., event_latency_p99_s: _Optional[float] = ..., event_sets: _Optional[int] = ...) -> None: ...

class Control(_message.Message):
    __slots__ = ("schema_version", "stop", "status", "start")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    STOP_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    START_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    stop: Stop
    status: NodeStatus
    start: Start
    def __init__(self, schema_version: _Optional[int] = ..., stop: _Optional[_Union[Stop, _Mapping]] = ..., status: _Optional[_Union[NodeStatus, _Mapping]] = ..., start: _Optional[_Union[Start, _Mapping]] = ...) -> None: ...

class Start(_message.Message):
    __slots__ = ("start_monotonic_s",)
    START_MONOTONIC_S_FIELD_NUMBER: _ClassVar[int]
    start_monotonic_s: float
    def __init__(self, start_monotonic_s: _Optional[float] = ...) -> None: ...

class Stop(_message.Message):
    __slots__ = ("reason",)
    REASON_FIELD_NUMBER: _ClassVar[int]
    reason: str
    def __init__(self, reason: _Optional[str] = ...) -> None: ...

class NodeStatus(_message.Message):
    __slots__ = ("chains",)
    CHAINS_FIELD_NUMBER: _ClassVar[int]
    chains: _containers.RepeatedCompositeFieldContainer[ChainStatus]
    def __init__(self, chains: _Optional[_Iterable[_Union[ChainStatus, _Mapping]]] = ...) -> None: ...

class ChainStatus(_message.Message):
    __slots__ = ("camera_id", "restarts", "running", "frames", "dropped_frames", "queue_depth")
    CAMERA_ID_FIELD_NUMBER: _ClassVar[int]
    RESTARTS_FIELD_NUMBER: _ClassVar[int]
    RUNNING_FIELD_NUMBER: _ClassVar[int]
    FRAMES_FIELD_NUMBER: _ClassVar[int]
    DROPPED_FRAMES_FIELD_NUMBER: _ClassVar[int]
    QUEUE_DEPTH_FIELD_NUMBER: _ClassVar[int]
    camera_id: str
    restarts: int
    running: bool
    frames: int
    dropped_frames: int
    queue_depth: int
    def __init__(self, camera_id: _Optional[str] = ..., restarts: _Optional[int] = ..., running: _Optional[bool] = ..., frames: _Optional[int] = ..., dropped_frames: _Optional[int] = ..., queue_depth: _Optional[int] = ...) -> None: ...
