"""The PanoTherm run configuration: one YAML file, checked completely before any work starts.

Every key is checked (a typo is an error naming the closest valid key), every referenced file
must exist, and relative paths are resolved against the folder of the YAML file. See
``examples/panotherm.yaml`` for a complete, commented example.
"""

from __future__ import annotations

import difflib
import importlib.util
import inspect
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from thermokit._errors import InvalidInputError, ThermokitError, ThermokitIOError
from thermokit.apps.panotherm._alerts import default_zones
from thermokit.detect import BlobConfig, HotSpotDetector, OnnxDetector
from thermokit.pano import DEFAULT_PROJECTION_RADIUS_M
from thermokit.rules import Zone
from thermokit.sources import SIMULATOR_SCENARIOS
from thermokit.thermal import LeptonRadiometry, LinearRadiometry
from thermokit.track import ByteTrack, GroundTracker
from thermokit.vehicle import DEFAULT_VEHICLE

SCHEMA_VERSION = 1
SOURCE_KINDS = ("recording", "uvc", "flirpy", "simulator")
#: ``radiometry`` of a UVC / flirpy source: how raw counts become °C.
RADIOMETRY_KINDS = ("lepton_tlinear", "linear", "none")
_DETECTORS = {"hotspot": HotSpotDetector, "onnx": OnnxDetector}
_TRACKERS = {"bytetrack": ByteTrack, "ground": GroundTracker}
#: Constructor arguments the app sets itself (from the panorama), refused in ``params``.
_APP_SET = {"wrap", "valid_mask", "size_filter", "wrap_width"}
_OUTPUT_DEFAULTS = {
    "tracks_csv": "tracks.csv",
    "tracks_jsonl": "tracks.jsonl",
    "mot": "tracks_mot.txt",
    "panorama_mp4": "panorama.mp4",
    "radar_mp4": "radar.mp4",
    "rerun": "panotherm.rrd",
}


class ConfigError(ThermokitError):
    """The configuration file is malformed: unknown key, wrong type or value."""


@dataclass(frozen=True)
class RecordingSourceConfig:
    """Replay a recording folder.

    ``folder`` (exists), ``realtime`` pacing at ``speed``×, optionally only ``cameras``.
    """

    folder: Path
    realtime: bool = False
    speed: float = 1.0
    cameras: tuple[str, ...] | None = None
    kind: str = field(default="recording", init=False)


@dataclass(frozen=True)
class UvcSourceConfig:
    """UVC (V4L2) cameras.

    ``devices`` maps camera id → device index or path (``/dev/video0``); ``resolution_wh``
    pixels; ``fps`` requested rate (None = the camera's default); ``radiometry`` turns the
    16-bit counts into °C (YAML ``radiometry:``, see :data:`RADIOMETRY_KINDS`): default FLIR
    Lepton TLinear (0.01 K per count, PureThermal boards), a linear gain / offset, or None (raw
    counts, no temperatures).
    """

    devices: dict[str, int | str]
    resolution_wh: tuple[int, int] = (320, 240)
    fps: float | None = None
    radiometry: LeptonRadiometry | LinearRadiometry | None = field(default_factory=LeptonRadiometry)
    kind: str = field(default="uvc", init=False)


@dataclass(frozen=True)
class FlirpySourceConfig:
    """FLIR cameras through flirpy.

    ``model`` (``lepton`` | ``boson``), ``devices`` maps camera id → device index / port (None
    = the first found); ``radiometry`` as for :class:`UvcSourceConfig` (default Lepton
    TLinear).
    """

    devices: dict[str, int | str | None]
    model: str = "lepton"
    radiometry: LeptonRadiometry | LinearRadiometry | None = field(default_factory=LeptonRadiometry)
    kind: str = field(default="flirpy", init=False)


@dataclass(frozen=True)
class SimulatorSourceConfig:
    """The simulated rig rendered live.

    ``scenario`` (a name of ``thermokit.sources.SIMULATOR_SCENARIOS``), ``seed``,
    ``duration_s`` (None = the scenario's default), ``realtime`` pacing at ``speed``×.
    """

    scenario: str = "blindspot"
    seed: int = 0
    duration_s: float | None = None
    realtime: bool = False
    speed: float = 1.0
    kind: str = field(default="simulator", init=False)


SourceConfig = RecordingSourceConfig | UvcSourceConfig | FlirpySourceConfig | SimulatorSourceConfig


@dataclass(frozen=True)
class SyncConfig:
    """Frame-set assembly.

    ``rate_hz`` poll rate, ``tolerance_s`` max |Δt| to the set's time for recordings and the
    simulator (None = 0.6 of a period, ``DEFAULT_TOLERANCE_PERIODS``: half a period drops
    cameras at the phase boundary), ``stale_periods`` periods without a frame before a camera
    is stale.
    """

    rate_hz: float = 27.0
    tolerance_s: float | None = None
    stale_periods: int = 5


@dataclass(frozen=True)
class PanoramaConfig:
    """Panorama size and projection radius.

    ``width`` × ``rows`` pixels; ``projection_radius_m``: radius of the cylinder the camera
    images are projected on (where parallax between cameras vanishes), metres.

    ``width`` None = the rig's own resolution (:func:`thermokit.pano.panorama_camera_for_rig`:
    776 px for four 320 px, 105° cameras — what ``thermokit demo`` uses; 1440 px costs about
    twice as much per frame set); ``rows`` None = the rows the cameras see at that width. The
    default radius is :data:`thermokit.pano.DEFAULT_PROJECTION_RADIUS_M` (5 m).
    ``seam_profile`` (default false): in the overlap columns where a tracked person stands,
    stitch at that person's distance (:class:`thermokit.pano.SeamRadiusProfile`), so people
    crossing a seam near the car are not doubled or cut; it costs about twice the stitch
    time while someone stands near a seam (see ``PanoThermPipeline``).
    """

    width: int | None = None
    rows: int | None = None
    projection_radius_m: float = DEFAULT_PROJECTION_RADIUS_M
    seam_profile: bool = False


@dataclass(frozen=True)
class StageConfig:
    """A detector or tracker: ``kind`` and constructor keyword ``params`` (names checked)."""

    kind: str
    params: dict[str, Any] = field(default_factory=dict)
    factory: type | None = field(default=None, repr=False, compare=False)

    def build(self, **app_kwargs: Any) -> Any:
        """Construct the stage from ``params`` plus what the app sets (``wrap_width``, …).

        A ``blob`` mapping becomes a :class:`~thermokit.detect.BlobConfig`.
        """
        if self.factory is None:
            raise ConfigError(f"stage {self.kind!r} has no constructor: build it from a config")
        kwargs = dict(self.params)
        if isinstance(kwargs.get("blob"), Mapping):
            kwargs["blob"] = BlobConfig(**kwargs["blob"])
        return self.factory(**kwargs, **app_kwargs)


@dataclass(frozen=True)
class OutputsConfig:
    """Output ``folder`` and one file per enabled output (None = off), all absolute paths."""

    folder: Path
    tracks_csv: Path | None = None
    tracks_jsonl: Path | None = None
    mot: Path | None = None
    panorama_mp4: Path | None = None
    radar_mp4: Path | None = None
    rerun: Path | None = None


@dataclass(frozen=True)
class PanoThermConfig:
    """A checked PanoTherm configuration (paths absolute; see :func:`load_config`)."""

    path: Path | None
    sources: SourceConfig
    rig: Path | None
    registration: Path | None
    sync: SyncConfig
    panorama: PanoramaConfig
    detector: StageConfig
    tracker: StageConfig
    zones: tuple[Zone, ...]
    outputs: OutputsConfig
    ego_motion: str = "auto"


_TOP_KEYS = (
    "schema_version",
    "sources",
    "rig",
    "registration",
    "sync",
    "panorama",
    "detector",
    "tracker",
    "zones",
    "outputs",
    "ego_motion",
)
#: ``ego_motion:`` values (:data:`thermokit.apps.panotherm.EGO_MOTION_MODES`).
_EGO_MOTION = ("auto", "vehicle", "panorama", "off")


def load_config(path: str | Path) -> PanoThermConfig:
    """Read and check a PanoTherm YAML configuration.

    Parameters
    ----------
    path : str or Path
        The YAML file. Relative paths inside it are resolved against its folder.

    Returns
    -------
    PanoThermConfig

    Raises
    ------
    ThermokitIOError
        The file, or a file / folder it references (rig, registration, recording folder,
        ONNX model), does not exist.
    ConfigError
        Not YAML, an unknown key at any level (the message names the closest valid key and
        all valid ones), a wrong type or value, or an output whose optional extra is missing.
    """
    path = Path(path)
    if not path.is_file():
        raise ThermokitIOError(f"configuration {path} does not exist: check the path")
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path} is not valid YAML: {exc}") from exc
    return config_from_dict(raw, base_dir=path.parent, source=path)


def config_from_dict(
    raw: object, *, base_dir: str | Path = ".", source: Path | None = None
) -> PanoThermConfig:
    """Check an already parsed configuration (see :func:`load_config`)."""
    ctx = _Ctx(Path(base_dir).resolve(), str(source) if source else "configuration")
    top = ctx.mapping(raw, "top level")
    ctx.keys(top, _TOP_KEYS, "top level")
    version = top.get("schema_version", SCHEMA_VERSION)
    if version != SCHEMA_VERSION:
        raise ConfigError(
            f"{ctx.name}: schema_version {version!r} is not supported (this thermokit reads "
            f"{SCHEMA_VERSION}): update thermokit or convert the file"
        )
    if "sources" not in top:
        raise ConfigError(f"{ctx.name}: the 'sources' section is required ({_kinds_hint()})")
    return PanoThermConfig(
        path=None if source is None else Path(source).resolve(),
        sources=_sources(ctx, top["sources"]),
        rig=ctx.path(top.get("rig"), "rig", kind="file"),
        registration=ctx.path(top.get("registration"), "registration", kind="file"),
        sync=_sync(ctx, top.get("sync")),
        panorama=_panorama(ctx, top.get("panorama")),
        detector=_stage(ctx, top.get("detector"), "detector", _DETECTORS, "hotspot"),
        tracker=_stage(ctx, top.get("tracker"), "tracker", _TRACKERS, "bytetrack"),
        zones=_zones(ctx, top.get("zones", "default")),
        outputs=_outputs(ctx, top.get("outputs")),
        ego_motion=_ego_motion(ctx, top.get("ego_motion", "auto")),
    )


def _ego_motion(ctx: _Ctx, raw: object) -> str:
    if raw not in _EGO_MOTION:
        raise ctx.fail(
            "ego_motion",
            f"expected one of {', '.join(_EGO_MOTION)} (auto: the recording's vehicle.csv yaw "
            f"rate when it has one, else the panorama's own shift), got {raw!r}",
        )
    return str(raw)


def _kinds_hint() -> str:
    return "one of: " + ", ".join(SOURCE_KINDS)


@dataclass
class _Ctx:
    base: Path
    name: str

    def fail(self, where: str, message: str) -> ConfigError:
        return ConfigError(f"{self.name}: {where}: {message}")

    def mapping(self, value: object, where: str, *, allow_none: bool = False) -> dict:
        if value is None and allow_none:
            return {}
        if not isinstance(value, Mapping):
            raise self.fail(where, f"expected a mapping (key: value), got {_kind(value)}")
        for key in value:
            if not isinstance(key, str):
                raise self.fail(where, f"keys must be strings, got {key!r}")
        return dict(value)

    def keys(self, section: Mapping, valid: Sequence[str], where: str) -> None:
        for key in section:
            if key not in valid:
                close = difflib.get_close_matches(key, valid, n=1, cutoff=0.5)
                hint = f"did you mean '{close[0]}'? " if close else ""
                raise self.fail(
                    where, f"unknown key '{key}'; {hint}valid keys: {', '.join(sorted(valid))}"
                )

    def number(
        self, value: object, where: str, *, integer: bool = False, positive: bool = True
    ) -> float:
        num = value if isinstance(value, int | float) and not isinstance(value, bool) else None
        if (
            num is None
            or (integer and not float(num).is_integer())
            or not np.isfinite(float(num))
            or (positive and float(num) <= 0)
        ):
            what = "an integer" if integer else "a number"
            raise self.fail(where, f"expected {what}{' > 0' if positive else ''}, got {value!r}")
        return int(num) if integer else float(num)

    def boolean(self, value: object, where: str) -> bool:
        if not isinstance(value, bool):
            raise self.fail(where, f"expected true or false, got {value!r}")
        return value

    def path(self, value: object, where: str, *, kind: str | None) -> Path | None:
        """Resolve against the config's folder; ``kind`` "file" / "dir" must exist."""
        if value is None:
            return None
        if not isinstance(value, str | Path) or not str(value):
            raise self.fail(where, f"expected a path, got {value!r}")
        p = Path(value).expanduser()
        p = (p if p.is_absolute() else self.base / p).resolve()
        if kind == "file" and not p.is_file():
            raise ThermokitIOError(
                f"{self.name}: {where}: file {p} does not exist (relative paths are resolved "
                f"against {self.base})"
            )
        if kind == "dir" and not p.is_dir():
            raise ThermokitIOError(
                f"{self.name}: {where}: folder {p} does not exist (relative paths are resolved "
                f"against {self.base})"
            )
        return p


def _kind(value: object) -> str:
    return "nothing" if value is None else f"{type(value).__name__} {value!r}"


def _sources(ctx: _Ctx, raw: object) -> SourceConfig:
    section = ctx.mapping(raw, "sources")
    ctx.keys(section, SOURCE_KINDS, "sources")
    if len(section) != 1:
        raise ctx.fail(
            "sources", f"give exactly one source kind ({_kinds_hint()}), got {sorted(section)}"
        )
    (kind, body), = section.items()  # fmt: skip
    where = f"sources.{kind}"
    if kind == "recording":
        d = ctx.mapping(body, where)
        ctx.keys(d, ("folder", "realtime", "speed", "cameras"), where)
        if "folder" not in d:
            raise ctx.fail(where, "'folder' (the recording folder) is required")
        cameras = d.get("cameras")
        if cameras is not None and (
            not isinstance(cameras, list) or not all(isinstance(c, str) and c for c in cameras)
        ):
            raise ctx.fail(f"{where}.cameras", f"expected a list of camera ids, got {cameras!r}")
        folder = ctx.path(d["folder"], f"{where}.folder", kind="dir")
        if folder is None:  # `folder:` present but empty
            raise ctx.fail(where, "'folder' (the recording folder) is required")
        return RecordingSourceConfig(
            folder=folder,
            realtime=ctx.boolean(d.get("realtime", False), f"{where}.realtime"),
            speed=ctx.number(d.get("speed", 1.0), f"{where}.speed"),
            cameras=None if cameras is None else tuple(cameras),
        )
    if kind == "uvc":
        d = ctx.mapping(body, where)
        ctx.keys(d, ("devices", "resolution_wh", "fps", "radiometry"), where)
        res = d.get("resolution_wh", [320, 240])
        if not isinstance(res, list | tuple) or len(res) != 2:
            raise ctx.fail(f"{where}.resolution_wh", f"expected [width, height], got {res!r}")
        fps = d.get("fps")
        devices = _devices(ctx, d.get("devices"), f"{where}.devices", allow_none=False)
        w, h = (int(ctx.number(v, f"{where}.resolution_wh", integer=True)) for v in res)
        return UvcSourceConfig(
            devices=devices,
            resolution_wh=(w, h),
            fps=None if fps is None else ctx.number(fps, f"{where}.fps"),
            radiometry=_radiometry(ctx, d, f"{where}.radiometry"),
        )
    if kind == "flirpy":
        d = ctx.mapping(body, where)
        ctx.keys(d, ("model", "devices", "radiometry"), where)
        model = d.get("model", "lepton")
        if model not in ("lepton", "boson"):
            raise ctx.fail(f"{where}.model", f"expected 'lepton' or 'boson', got {model!r}")
        return FlirpySourceConfig(
            devices=_devices(ctx, d.get("devices"), f"{where}.devices", allow_none=True),
            model=model,
            radiometry=_radiometry(ctx, d, f"{where}.radiometry"),
        )
    d = ctx.mapping(body, where, allow_none=True)
    ctx.keys(d, ("scenario", "seed", "duration_s", "realtime", "speed"), where)
    scenario = d.get("scenario", "blindspot")
    if scenario not in SIMULATOR_SCENARIOS:
        close = difflib.get_close_matches(str(scenario), SIMULATOR_SCENARIOS, n=1, cutoff=0.5)
        hint = f"did you mean '{close[0]}'? " if close else ""
        raise ctx.fail(
            f"{where}.scenario",
            f"unknown scenario {scenario!r}; {hint}valid: {', '.join(SIMULATOR_SCENARIOS)}",
        )
    duration = d.get("duration_s")
    return SimulatorSourceConfig(
        scenario=scenario,
        seed=int(ctx.number(d.get("seed", 0), f"{where}.seed", integer=True, positive=False)),
        duration_s=None if duration is None else ctx.number(duration, f"{where}.duration_s"),
        realtime=ctx.boolean(d.get("realtime", False), f"{where}.realtime"),
        speed=ctx.number(d.get("speed", 1.0), f"{where}.speed"),
    )


_RADIOMETRY_PARAMS = {
    "lepton_tlinear": ("resolution_k",),
    "linear": ("gain_c_per_count", "offset_c"),
}
_RADIOMETRY_HINT = (
    "use lepton_tlinear (FLIR Lepton TLinear, 0.01 K per count), "
    "{linear: {gain_c_per_count: G, offset_c: O}} (°C = G · counts + O) or none (raw counts)"
)


def _radiometry(
    ctx: _Ctx, section: Mapping, where: str
) -> LeptonRadiometry | LinearRadiometry | None:
    """``radiometry:`` of a live source: a kind name, or ``{kind: {parameters}}``."""
    if "radiometry" not in section:
        return LeptonRadiometry()
    raw = section["radiometry"]
    if isinstance(raw, str):
        kind, params = raw, {}
    elif isinstance(raw, Mapping) and len(raw) == 1:
        ((kind, body),) = raw.items()
        params = ctx.mapping(body, f"{where}.{kind}", allow_none=True)
    else:
        raise ctx.fail(where, f"expected a kind or {{kind: {{parameters}}}}, got {_kind(raw)}: "
                       + _RADIOMETRY_HINT)  # fmt: skip
    if kind not in RADIOMETRY_KINDS:
        close = difflib.get_close_matches(str(kind), RADIOMETRY_KINDS, n=1, cutoff=0.5)
        hint = f"did you mean '{close[0]}'? " if close else ""
        raise ctx.fail(where, f"unknown radiometry {kind!r}; {hint}{_RADIOMETRY_HINT}")
    if kind == "none":
        if params:
            raise ctx.fail(where, "'none' takes no parameters")
        return None
    ctx.keys(params, _RADIOMETRY_PARAMS[kind], f"{where}.{kind}")
    if kind == "linear":
        missing = [k for k in _RADIOMETRY_PARAMS["linear"] if k not in params]
        if missing:
            raise ctx.fail(
                f"{where}.linear", f"needs {' and '.join(missing)}: °C = gain · counts + offset"
            )
        gain = ctx.number(params["gain_c_per_count"], f"{where}.linear.gain_c_per_count")
        offset = ctx.number(params["offset_c"], f"{where}.linear.offset_c", positive=False)
        return LinearRadiometry(gain, offset)
    resolution = ctx.number(
        params.get("resolution_k", 0.01), f"{where}.lepton_tlinear.resolution_k"
    )
    try:
        return LeptonRadiometry(resolution)
    except InvalidInputError as exc:
        raise ctx.fail(f"{where}.lepton_tlinear.resolution_k", str(exc)) from None


def _devices(ctx: _Ctx, raw: object, where: str, *, allow_none: bool) -> dict:
    d = ctx.mapping(raw, where)
    if not d:
        raise ctx.fail(where, "map at least one camera id to a device, e.g. {cam0: /dev/video0}")
    for cam, dev in d.items():
        ok = (isinstance(dev, int) and not isinstance(dev, bool) and dev >= 0) or (
            isinstance(dev, str) and dev
        )
        if not ok and not (allow_none and dev is None):
            raise ctx.fail(
                f"{where}.{cam}", f"expected a device index (0, 1, …) or path, got {dev!r}"
            )
    return d


def _sync(ctx: _Ctx, raw: object) -> SyncConfig:
    d = ctx.mapping(raw, "sync", allow_none=True)
    ctx.keys(d, ("rate_hz", "tolerance_s", "stale_periods"), "sync")
    tol = d.get("tolerance_s")
    return SyncConfig(
        rate_hz=ctx.number(d.get("rate_hz", 27.0), "sync.rate_hz"),
        tolerance_s=None if tol is None else ctx.number(tol, "sync.tolerance_s"),
        stale_periods=int(
            ctx.number(d.get("stale_periods", 5), "sync.stale_periods", integer=True)
        ),
    )


def _panorama(ctx: _Ctx, raw: object) -> PanoramaConfig:
    d = ctx.mapping(raw, "panorama", allow_none=True)
    ctx.keys(d, ("width", "rows", "projection_radius_m", "seam_profile"), "panorama")
    width, rows = d.get("width"), d.get("rows")
    return PanoramaConfig(
        width=None if width is None else int(ctx.number(width, "panorama.width", integer=True)),
        rows=None if rows is None else int(ctx.number(rows, "panorama.rows", integer=True)),
        projection_radius_m=ctx.number(
            d.get("projection_radius_m", DEFAULT_PROJECTION_RADIUS_M),
            "panorama.projection_radius_m",
        ),
        seam_profile=ctx.boolean(d.get("seam_profile", False), "panorama.seam_profile"),
    )


def _stage(
    ctx: _Ctx, raw: object, name: str, kinds: Mapping[str, type[Any]], default: str
) -> StageConfig:
    d = ctx.mapping(raw, name, allow_none=True)
    ctx.keys(d, ("kind", "params"), name)
    kind = d.get("kind", default)
    if kind not in kinds:
        close = difflib.get_close_matches(str(kind), list(kinds), n=1, cutoff=0.5)
        hint = f"did you mean '{close[0]}'? " if close else ""
        raise ctx.fail(f"{name}.kind", f"unknown kind {kind!r}; {hint}valid: {', '.join(kinds)}")
    params = ctx.mapping(d.get("params"), f"{name}.params", allow_none=True)
    signature = inspect.signature(kinds[kind].__init__)
    accepted = [
        p.name
        for p in signature.parameters.values()
        if p.name != "self" and p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)
    ]
    for key in params:
        if key in _APP_SET and key in accepted:
            raise ctx.fail(f"{name}.params.{key}", "is set by the app from the panorama: remove it")
    ctx.keys(params, [k for k in accepted if k not in _APP_SET], f"{name}.params")
    if "blob" in params:
        blob = ctx.mapping(params["blob"], f"{name}.params.blob")
        ctx.keys(blob, [f.name for f in fields(BlobConfig)], f"{name}.params.blob")
    if "model_path" in params:
        params["model_path"] = ctx.path(
            params["model_path"], f"{name}.params.model_path", kind="file"
        )
    required = [
        p.name
        for p in signature.parameters.values()
        if p.name != "self"
        and p.default is p.empty
        and p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL)
    ]
    missing = [k for k in required if k not in params]
    if missing:
        raise ctx.fail(f"{name}.params", f"kind {kind!r} needs {', '.join(missing)}")
    return StageConfig(kind=kind, params=params, factory=kinds[kind])


def _zones(ctx: _Ctx, raw: object) -> tuple[Zone, ...]:
    if raw == "default":
        return tuple(default_zones(DEFAULT_VEHICLE.length_m, DEFAULT_VEHICLE.width_m))
    if raw is None or raw == []:
        return ()
    if isinstance(raw, Mapping):
        d = ctx.mapping(raw, "zones")
        ctx.keys(d, ("default",), "zones")
        if "default" not in d:
            raise ctx.fail("zones", "expected {default: {car_length_m: ..., ...}}")
        kwargs = ctx.mapping(d["default"], "zones.default", allow_none=True)
        valid = [p for p in inspect.signature(default_zones).parameters]
        ctx.keys(kwargs, valid, "zones.default")
        kwargs.setdefault("car_length_m", DEFAULT_VEHICLE.length_m)
        kwargs.setdefault("car_width_m", DEFAULT_VEHICLE.width_m)
        try:
            return tuple(default_zones(**kwargs))
        except InvalidInputError as exc:
            raise ctx.fail("zones.default", str(exc)) from exc
    if not isinstance(raw, list):
        raise ctx.fail(
            "zones",
            f"expected 'default', {{default: {{...}}}} or a list of zones, got {_kind(raw)}",
        )
    zones = []
    for i, item in enumerate(raw):
        where = f"zones[{i}]"
        z = ctx.mapping(item, where)
        ctx.keys(z, ("name", "polygon_xy_m"), where)
        if "name" not in z or "polygon_xy_m" not in z:
            raise ctx.fail(where, "each zone needs 'name' and 'polygon_xy_m' [[x, y], ...] metres")
        try:
            zones.append(Zone(z["name"], np.asarray(z["polygon_xy_m"], dtype=np.float64)))
        except (InvalidInputError, ValueError, TypeError) as exc:
            raise ctx.fail(where, str(exc)) from exc
    names = [z.name for z in zones]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise ctx.fail("zones", f"zone names must be unique, repeated: {dupes}")
    return tuple(zones)


def _outputs(ctx: _Ctx, raw: object) -> OutputsConfig:
    d = ctx.mapping(raw, "outputs", allow_none=True)
    ctx.keys(d, ("folder", *_OUTPUT_DEFAULTS), "outputs")
    folder = ctx.path(d.get("folder") or "panotherm_out", "outputs.folder", kind=None)
    folder = folder if folder is not None else ctx.base / "panotherm_out"
    if folder.exists() and not folder.is_dir():
        raise ThermokitIOError(f"{ctx.name}: outputs.folder {folder} exists and is not a folder")
    files: dict[str, Path | None] = {}
    for key, default_name in _OUTPUT_DEFAULTS.items():
        value = d.get(key)
        if value is None or value is False:
            files[key] = None
        elif value is True:
            files[key] = folder / default_name
        elif isinstance(value, str) and value:
            p = Path(value).expanduser()
            files[key] = p if p.is_absolute() else folder / p
        else:
            raise ctx.fail(f"outputs.{key}", f"expected a file name, true or false, got {value!r}")
    if files["rerun"] is not None and importlib.util.find_spec("rerun") is None:
        raise ConfigError(
            f"{ctx.name}: outputs.rerun needs the optional extra 'viz' (rerun-sdk), which is not "
            'installed: pip install "thermokit[viz]", or set rerun: false'
        )
    return OutputsConfig(folder=folder, **files)
