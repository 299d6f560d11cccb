"""The runtime's part of a node config: ``node.id``, ``sources:``, ``runtime:``, ``central:``.

The processing (chains, fusion, zones) is configured by :class:`thermokit.node.NodeConfig`;
this module reads only the sections the runtime adds to the same YAML file
(``docs/node-runtime.md``)::

    node: {id: parking-01}         # the node's name (= its key's name with a central)
    sources:                       # what `thermokit node run` reads (live)
      kind: recording              # recording | simulator | uvc
      recording: path/to/R         # kind recording: replayed at its own pace
      speed: 1.0
      cameras: [thermal, hdr, color]   # default: every camera of the recording
    runtime:
      queue_frames: 2              # bounded input queue per chain (the oldest frame drops)
      fusion_wait_s: 0.25          # longest wait for a frame set's missing cameras
      fusion_queue_sets: 8         # frame sets waiting / ready at once in the fusion (bounded)
      heartbeat_s: 0.5
      hang_timeout_s: 10.0         # a chain silent for this long is killed and restarted
      restart_backoff_s: 0.5       # first restart delay, doubled per crash in a row
      restart_backoff_max_s: 10.0
      max_startup_failures: 3      # give a chain up after crashing this often before it ran
      opencv_threads: 1            # cv2.setNumThreads per process (the processes share the cores)
      publish: tcp://127.0.0.1:5560   # the node's PUB socket ("none" = off)
      health_period_s: 5.0
    central:                       # optional: hand OOIs and events to thermokit.transport
      endpoint: tcp://central:5555
      key: keys/parking-01.key_secret
      server_key: keys/central.key
      outbox: outbox.sqlite        # relative to --out
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml

from thermokit._errors import InvalidInputError, ThermokitIOError

SOURCE_KINDS = ("recording", "simulator", "uvc")


@dataclass(frozen=True)
class RuntimeOptions:
    """The ``runtime:`` section (all optional; see the module docstring for each)."""

    queue_frames: int = 2
    fusion_wait_s: float = 0.25
    fusion_queue_sets: int = 8
    heartbeat_s: float = 0.5
    hang_timeout_s: float = 10.0
    startup_timeout_s: float = 60.0
    restart_backoff_s: float = 0.5
    restart_backoff_max_s: float = 10.0
    stop_timeout_s: float = 5.0
    publish: str = "tcp://127.0.0.1:5560"
    health_period_s: float = 5.0
    stale_camera_s: float = 1.0
    max_startup_failures: int = 3
    opencv_threads: int = 1

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "publish":
                if not isinstance(value, str) or not (
                    value == "none" or value.startswith(("tcp://", "ipc://"))
                ):
                    raise InvalidInputError(
                        f"runtime.publish must be a tcp:// or ipc:// address or 'none', "
                        f"got {value!r}"
                    )
                continue
            if f.type == "int" or isinstance(f.default, int):
                if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                    raise InvalidInputError(
                        f"runtime.{f.name} must be an integer >= 1, got {value!r}"
                    )
            elif (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not math.isfinite(value)
                or value <= 0
            ):
                raise InvalidInputError(f"runtime.{f.name} must be a number > 0, got {value!r}")


@dataclass(frozen=True)
class SourceOptions:
    """The ``sources:`` section: where ``node run`` takes its frames from.

    Attributes
    ----------
    kind : {"recording", "simulator", "uvc"}
    cameras : tuple of str
        The cameras to run (one chain each).
    recording : Path or None
        kind ``recording``: the recording folder (replayed at its recorded pace × ``speed``).
    speed : float
    scenario, seed, duration_s : kind ``simulator`` (``thermokit.sim`` scenario name).
    devices : camera id → {device, resolution_wh, fps} for kind ``uvc``.
    """

    kind: str
    cameras: tuple[str, ...]
    recording: Path | None = None
    speed: float = 1.0
    scenario: str = "blindspot"
    seed: int = 0
    duration_s: float | None = None
    devices: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)


@dataclass(frozen=True)
class CentralOptions:
    """The ``central:`` section (paths resolved against the config's folder / ``--out``)."""

    endpoint: str
    key: Path
    server_key: Path
    outbox: Path


@dataclass(frozen=True)
class RuntimeConfig:
    """The runtime sections of one node config file."""

    path: Path
    node_id: str
    runtime: RuntimeOptions
    sources: SourceOptions | None
    central: CentralOptions | None


def _section(raw: Mapping[str, Any], name: str, path: Path) -> dict[str, Any]:
    value = raw.get(name) or {}
    if not isinstance(value, Mapping):
        raise InvalidInputError(f"{path}: `{name}:` must be a mapping, got {type(value).__name__}")
    return dict(value)


def _sources(raw: dict[str, Any], path: Path) -> SourceOptions | None:
    if not raw:
        return None
    kind = raw.pop("kind", None)
    if kind not in SOURCE_KINDS:
        raise InvalidInputError(
            f"{path}: sources.kind must be one of {', '.join(SOURCE_KINDS)}, got {kind!r}"
        )
    base = path.parent
    recording = raw.pop("recording", None)
    devices = raw.pop("devices", None) or {}
    cameras = raw.pop("cameras", None)
    opts: dict[str, Any] = {}
    for key in ("speed", "scenario", "seed", "duration_s"):
        if key in raw:
            opts[key] = raw.pop(key)
    if raw:
        raise InvalidInputError(
            f"{path}: unknown keys in sources: {', '.join(sorted(raw))} (known: kind, "
            "recording, speed, cameras, scenario, seed, duration_s, devices)"
        )
    rec_path = None
    if kind == "recording":
        if recording is None:
            raise InvalidInputError(
                f"{path}: sources.kind recording needs sources.recording (a recording folder)"
            )
        rec_path = (base / str(recording)).resolve()
    if kind == "uvc" and not devices:
        raise InvalidInputError(
            f"{path}: sources.kind uvc needs sources.devices: {{camera_id: {{device: 0}}}}"
        )
    if cameras is None:
        cameras = list(devices) if kind == "uvc" else []
    if isinstance(cameras, str) or not all(isinstance(c, str) and c for c in cameras):
        raise InvalidInputError(f"{path}: sources.cameras must be a list of camera ids")
    return SourceOptions(
        kind=kind, cameras=tuple(cameras), recording=rec_path, devices=devices, **opts
    )


def load_runtime_config(
    path: str | Path, *, out: str | Path | None = None, recording: str | Path | None = None
) -> RuntimeConfig:
    """Read the runtime sections of a node config.

    Parameters
    ----------
    path : path
        The node's YAML config.
    out : path, optional
        The run's output folder (the default outbox lives there).
    recording : path, optional
        Override ``sources:`` with a recording replayed at its own pace.

    Raises
    ------
    ThermokitIOError
        The file cannot be read.
    InvalidInputError
        A section or value is wrong (the message names it).
    """
    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ThermokitIOError(f"cannot read the node config {path}: {exc}") from exc
    if not isinstance(raw, Mapping):
        raise InvalidInputError(f"{path}: a node config is a YAML mapping")
    runtime_raw = _section(raw, "runtime", path)
    known = {f.name for f in fields(RuntimeOptions)}
    unknown = sorted(set(runtime_raw) - known)
    if unknown:
        raise InvalidInputError(
            f"{path}: unknown keys in runtime: {', '.join(unknown)} "
            f"(known: {', '.join(sorted(known))})"
        )
    runtime = RuntimeOptions(**runtime_raw)
    sources_raw = _section(raw, "sources", path)
    if recording is not None:
        sources_raw = {"kind": "recording", "recording": str(Path(recording).resolve())}
    sources = _sources(sources_raw, path)
    central_raw = _section(raw, "central", path)
    node = raw.get("node") or {}
    node_id = str(node.get("id") or "node") if isinstance(node, Mapping) else "node"
    central = None
    if central_raw:
        missing = [k for k in ("endpoint", "key", "server_key") if k not in central_raw]
        if missing:
            raise InvalidInputError(
                f"{path}: central needs {', '.join(missing)} (endpoint: tcp://HOST:PORT, key: "
                "the node's NAME.key_secret, server_key: the central's central.key)"
            )
        out_dir = Path(out) if out is not None else path.parent
        central = CentralOptions(
            endpoint=str(central_raw["endpoint"]),
            key=(path.parent / str(central_raw["key"])).resolve(),
            server_key=(path.parent / str(central_raw["server_key"])).resolve(),
            outbox=out_dir / str(central_raw.get("outbox", "outbox.sqlite")),
        )
        key_name = Path(central.key).name.removesuffix(".key_secret").removesuffix(".key")
        if isinstance(node, Mapping) and node.get("id") and node_id != key_name:
            raise InvalidInputError(
                f"{path}: node.id is {node_id!r} but central.key is the key of {key_name!r}: "
                "the central knows a node by its key's name; make them equal"
            )
        node_id = key_name
    return RuntimeConfig(path, node_id, runtime, sources, central)
