"""The SAR run configuration: one YAML file, checked completely before any work starts.

Every key is checked (a typo is an error naming the closest valid key), every referenced file
must exist, and relative paths are resolved against the folder of the YAML file. See
``docs/sar.md`` (a complete, commented example).
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from thermokit._errors import ThermokitError, ThermokitIOError
from thermokit.sar import BACKENDS, SPLAT_MODES, SYNC_MODES

SCHEMA_VERSION = 1


class ConfigError(ThermokitError):
    """The configuration file is malformed: unknown key, wrong type or value."""


@dataclass(frozen=True)
class CalibrationConfig:
    """Where the set-up's calibration comes from (see :func:`thermokit.sar.load_setup`)."""

    rig: Path | None = None
    depth: Path | None = None
    thermal: Path | None = None
    projector: Path | None = None
    thermal_from_depth: Path | None = None
    projector_from_depth: Path | None = None
    depth_id: str = "depth"
    thermal_id: str = "thermal"
    projector_id: str = "projector"


@dataclass(frozen=True)
class ProjectionConfig:
    """:class:`thermokit.sar.SarProjection` parameters."""

    min_depth_m: float = 0.1
    max_depth_m: float = 10.0
    occlusion_abs_m: float = 0.02
    occlusion_rel: float = 0.02
    discontinuity_rel: float = 0.03
    max_triangle_px: int = 4096
    backend: str = "numba"
    projector_resolution_wh: tuple[int, int] | None = None
    splat: str = "mesh"


@dataclass(frozen=True)
class SyncConfig:
    """Latency compensation (:class:`thermokit.sar.ThermalSync`)."""

    latency_s: float = 0.0
    mode: str = "nearest"
    max_gap_s: float = 0.1


@dataclass(frozen=True)
class OutputConfig:
    """Where the frames go: a folder with PNGs and/or an MP4 (OpenCV VideoWriter)."""

    folder: Path | None = None
    png: bool = False
    mp4: Path | None = None
    fps: float = 30.0


@dataclass(frozen=True)
class DisplayConfig:
    """A borderless full-screen window on display ``display`` (needs the ``sar`` extra)."""

    enabled: bool = False
    display: int = 0


@dataclass(frozen=True)
class ProbeConfig:
    """The probe: poses from a CSV and/or a ZeroMQ SUB endpoint."""

    csv: Path | None = None
    zmq: str | None = None
    topic: str = ""
    tolerance_m: float = 0.02
    radius_m: float = 0.01
    max_age_s: float = 0.2
    depth_from_tracker: Path | None = None


@dataclass(frozen=True)
class SarConfig:
    """The whole run (see the module docstring)."""

    recording: Path
    calibration: CalibrationConfig
    thermal_camera: str = "thermal"
    depth_camera: str = "depth"
    colour_low_c: float = 10.0
    colour_high_c: float = 40.0
    projection: ProjectionConfig = field(default_factory=ProjectionConfig)
    sync: SyncConfig = field(default_factory=SyncConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    display: DisplayConfig = field(default_factory=DisplayConfig)
    probe: ProbeConfig | None = None
    source: Path | None = None  # the YAML file


def _keys(section: Mapping[str, Any], allowed: tuple[str, ...], where: str) -> None:
    for key in section:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), allowed, n=1, cutoff=0.5)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(
                f"{where}: unknown key {key!r}{hint}; valid keys: {', '.join(allowed)}"
            )


def _section(doc: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    value = doc.get(key) or {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"'{key}' must be a mapping of options, got {value!r}")
    return value


def _number(section: Mapping[str, Any], key: str, default: float, where: str) -> float:
    value = section.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{where}.{key} must be a number, got {value!r}")
    return float(value)


def _path(base: Path, value: Any, where: str, *, must_exist: bool = True) -> Path:
    if not isinstance(value, str | Path) or not str(value):
        raise ConfigError(f"{where} must be a path, got {value!r}")
    p = Path(value)
    p = p if p.is_absolute() else base / p
    if must_exist and not p.exists():
        raise ThermokitIOError(f"{where}: {p} does not exist")
    return p


def config_from_dict(doc: Mapping[str, Any], base: Path = Path(".")) -> SarConfig:
    """Build and check a :class:`SarConfig` from a parsed YAML mapping (paths relative to ``base``).

    Raises
    ------
    ConfigError
        Unknown keys, wrong types or values.
    ThermokitIOError
        A referenced file or folder does not exist.
    """
    if not isinstance(doc, Mapping):
        raise ConfigError("the SAR configuration must be a YAML mapping")
    _keys(doc, ("schema_version", "recording", "cameras", "calibration", "colour", "sync",
                "projection", "output", "display", "probe"), "configuration")  # fmt: skip
    version = doc.get("schema_version", SCHEMA_VERSION)
    if version != SCHEMA_VERSION:
        raise ConfigError(f"schema_version {version!r} is not supported (this thermokit reads 1)")
    if "recording" not in doc:
        raise ConfigError("the configuration needs 'recording:' (the recording folder to replay)")
    recording = _path(base, doc["recording"], "recording")
    cams = _section(doc, "cameras")
    _keys(cams, ("thermal", "depth"), "cameras")
    cal = _section(doc, "calibration")
    cal_keys = ("rig", "depth", "thermal", "projector", "thermal_from_depth",
                "projector_from_depth", "depth_id", "thermal_id", "projector_id")  # fmt: skip
    _keys(cal, cal_keys, "calibration")
    if not cal:
        raise ConfigError(
            "the configuration needs 'calibration:' with a rig file (rig: …/rig.yaml) or the "
            "depth, thermal and projector files plus thermal_from_depth / projector_from_depth"
        )
    paths = {k: _path(base, cal[k], f"calibration.{k}") for k in cal_keys[:6] if k in cal}
    ids = {k: str(cal.get(k, k.removesuffix("_id"))) for k in cal_keys[6:]}
    calibration = CalibrationConfig(**paths, **ids)  # type: ignore[arg-type]
    colour = _section(doc, "colour")
    _keys(colour, ("low_c", "high_c"), "colour")
    low = _number(colour, "low_c", 10.0, "colour")
    high = _number(colour, "high_c", 40.0, "colour")
    if not low < high:
        raise ConfigError(f"colour: low_c ({low}) must be below high_c ({high})")
    sync_d = _section(doc, "sync")
    _keys(sync_d, ("latency_s", "mode", "max_gap_s"), "sync")
    mode = str(sync_d.get("mode", "nearest"))
    if mode not in SYNC_MODES:
        raise ConfigError(f"sync.mode must be one of {', '.join(SYNC_MODES)}, got {mode!r}")
    sync = SyncConfig(_number(sync_d, "latency_s", 0.0, "sync"), mode,
                      _number(sync_d, "max_gap_s", 0.1, "sync"))  # fmt: skip
    proj = _section(doc, "projection")
    names = ("min_depth_m", "max_depth_m", "occlusion_abs_m", "occlusion_rel",
             "discontinuity_rel")  # fmt: skip
    _keys(proj, (*names, "max_triangle_px", "backend", "projector_resolution_wh", "splat"),
          "projection")  # fmt: skip
    splat = str(proj.get("splat", "mesh"))
    if splat not in SPLAT_MODES:
        raise ConfigError(
            f"projection.splat must be one of {', '.join(SPLAT_MODES)}, got {splat!r}"
        )
    backend = str(proj.get("backend", "numba"))
    if backend not in BACKENDS:
        raise ConfigError(
            f"projection.backend must be one of {', '.join(BACKENDS)}, got {backend!r}"
        )
    res = proj.get("projector_resolution_wh")
    if res is not None and (not isinstance(res, list | tuple) or len(res) != 2
                            or not all(isinstance(v, int) and v > 0 for v in res)):  # fmt: skip
        raise ConfigError(
            f"projection.projector_resolution_wh must be [width, height], got {res!r}"
        )
    tri = proj.get("max_triangle_px", 4096)
    if isinstance(tri, bool) or not isinstance(tri, int):
        raise ConfigError(f"projection.max_triangle_px must be an integer, got {tri!r}")
    defaults = ProjectionConfig()
    projection = ProjectionConfig(
        **{k: _number(proj, k, getattr(defaults, k), "projection") for k in names},
        max_triangle_px=tri, backend=backend,
        projector_resolution_wh=None if res is None else (int(res[0]), int(res[1])), splat=splat,
    )  # fmt: skip
    out = _section(doc, "output")
    _keys(out, ("folder", "png", "mp4", "fps"), "output")
    folder = (
        _path(base, out["folder"], "output.folder", must_exist=False) if "folder" in out else None
    )
    if not isinstance(out.get("png", False), bool):
        raise ConfigError(f"output.png must be true or false, got {out['png']!r}")
    if out.get("png") and folder is None:
        raise ConfigError("output.png needs output.folder (where the PNG frames go)")
    mp4 = out.get("mp4")
    mp4_path = None
    if mp4 is not None:
        mp4_path = Path(str(mp4))
        if not mp4_path.is_absolute():
            mp4_path = (folder or base) / mp4_path
    fps = _number(out, "fps", 30.0, "output")
    if not fps > 0:
        raise ConfigError(f"output.fps must be > 0, got {fps}")
    output = OutputConfig(folder, bool(out.get("png", False)), mp4_path, fps)
    disp = _section(doc, "display")
    _keys(disp, ("enabled", "display"), "display")
    index = disp.get("display", 0)
    if isinstance(index, bool) or not isinstance(index, int) or index < 0:
        raise ConfigError(f"display.display must be a display index >= 0, got {index!r}")
    display = DisplayConfig(bool(disp.get("enabled", False)), index)
    probe = None
    if "probe" in doc:
        pr = _section(doc, "probe")
        _keys(pr, ("csv", "zmq", "topic", "tolerance_m", "radius_m", "max_age_s",
                   "depth_from_tracker"), "probe")  # fmt: skip
        probe = ProbeConfig(
            _path(base, pr["csv"], "probe.csv") if "csv" in pr else None,
            str(pr["zmq"]) if "zmq" in pr else None,
            str(pr.get("topic", "")),
            _number(pr, "tolerance_m", 0.02, "probe"),
            _number(pr, "radius_m", 0.01, "probe"),
            _number(pr, "max_age_s", 0.2, "probe"),
            _path(base, pr["depth_from_tracker"], "probe.depth_from_tracker")
            if "depth_from_tracker" in pr else None,
        )  # fmt: skip
    return SarConfig(recording, calibration, str(cams.get("thermal", "thermal")),
                     str(cams.get("depth", "depth")), low, high, projection, sync, output,
                     display, probe)  # fmt: skip


def load_config(path: str | Path) -> SarConfig:
    """Read and check a SAR configuration file (see :func:`config_from_dict`)."""
    p = Path(path)
    try:
        doc = yaml.safe_load(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ThermokitIOError(f"configuration file {p} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ThermokitIOError(f"cannot read configuration file {p}: {exc}") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"configuration file {p} is not valid YAML: {exc}") from exc
    cfg = config_from_dict(doc, p.parent)
    return SarConfig(**{**cfg.__dict__, "source": p})
