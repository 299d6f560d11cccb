"""``run_node``: a node config → supervised chain and fusion processes on live sources.

The processing comes from the config through :class:`thermokit.node.NodeConfig`
(``build_chain`` per camera, ``build_fusion``), built inside each child process; the
frames from the config's ``sources:`` section (or a recording replayed at its own pace);
the runtime behaviour from its ``runtime:`` and ``central:`` sections
(:mod:`thermokit.node._runtime_config`, ``docs/node-runtime.md``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from thermokit._errors import InvalidInputError, ThermokitError
from thermokit.node._runtime_config import RuntimeConfig, load_runtime_config
from thermokit.node._runtime_sources import (
    FrameStream,
    Pacing,
    RecordingFrames,
    SimulatorFrames,
    UvcFrames,
    recording_start_s,
)
from thermokit.node._supervisor import RunSummary, Supervisor


class NodeRunError(ThermokitError):
    """The node could not run: every camera chain (or the fusion) failed to start."""


def _last_line(text: str) -> str:
    lines = [line.strip() for line in text.strip().splitlines() if line.strip()]
    return lines[-1] if lines else "no error message"


@dataclass(frozen=True)
class NodeChainFactory:
    """Builds one camera's chain from the node config, in the chain process."""

    config: Path
    camera_id: str
    recording: Path | None = None
    ground: Any = None  # the ground calibration, made once by run_node (None: the chain's own)

    def __call__(self) -> Any:
        from thermokit.node._chain import build_chain
        from thermokit.node._config import NodeConfig

        cfg = NodeConfig.load(self.config)
        return build_chain(cfg, self.camera_id, self.recording, ground=self.ground)


@dataclass(frozen=True)
class NodeFusionFactory:
    """Builds the fusion stage from the node config, in the fusion process."""

    config: Path
    recording: Path | None = None
    ground: Any = None

    def __call__(self) -> Any:
        from thermokit.node._build import build_fusion
        from thermokit.node._config import NodeConfig

        return build_fusion(NodeConfig.load(self.config), self.recording, ground=self.ground)


def _ground_once(config: Path, recording: Path | None, cameras: list[str]) -> Any:
    """The ground calibration of every camera, made once here instead of in each process.

    (Calibrating from a survey takes seconds; the chains and the fusion get the result.)
    None when no chain maps to the ground.
    """
    from thermokit.node._config import NodeConfig
    from thermokit.node._resources import load_ground

    cfg = NodeConfig.load(config)
    unknown = [c for c in cameras if c not in cfg.cameras]
    if unknown:
        raise InvalidInputError(
            f"{config}: the sources have cameras {unknown} that the config's cameras: section "
            f"does not ({', '.join(cfg.cameras)}): add a chain for them or list only "
            "configured cameras in sources.cameras"
        )
    if not any(name == "ground" for c in cameras for name, _ in cfg.cameras[c]["chain"]):
        return None
    return load_ground(cfg, recording, cameras)


def source_factories(cfg: RuntimeConfig) -> dict[str, Callable[[float], FrameStream]]:
    """One frame-source factory per camera from the config's ``sources:`` section.

    Raises
    ------
    InvalidInputError
        No ``sources:`` section, or no cameras.
    """
    src = cfg.sources
    if src is None:
        raise InvalidInputError(
            f"{cfg.path} has no `sources:` section: add one (kind: recording | simulator | "
            "uvc) or pass --recording R to replay a recording at its own pace"
        )
    if src.kind == "recording":
        assert src.recording is not None
        from thermokit.io import Recording

        have = Recording.open(src.recording).camera_ids
        cameras = src.cameras or tuple(have)
        missing = [c for c in cameras if c not in have]
        if missing:
            raise InvalidInputError(
                f"{cfg.path}: recording {src.recording} has no camera {missing} (it has "
                f"{', '.join(have)}): fix sources.cameras"
            )
        pacing = Pacing(recording_start_s(src.recording, cameras), src.speed)
        return {c: RecordingFrames(src.recording, c, pacing) for c in cameras}
    if src.kind == "simulator":
        from thermokit.sim import build_scenario

        cameras = src.cameras or tuple(
            build_scenario(src.scenario, seed=src.seed, duration_s=src.duration_s).rig.names
        )
        pacing = Pacing(0.0, src.speed)
        return {
            c: SimulatorFrames(src.scenario, c, src.seed, src.duration_s, pacing) for c in cameras
        }
    out: dict[str, Callable[[float], FrameStream]] = {}
    for cam in src.cameras:
        dev = dict(src.devices.get(cam) or {})
        if "device" not in dev:
            raise InvalidInputError(f"{cfg.path}: sources.devices.{cam} needs `device:`")
        device = dev.pop("device")
        out[cam] = UvcFrames(cam, device, tuple(sorted(dev.items())))
    return out


def run_node(
    config: str | Path,
    *,
    out: str | Path,
    duration_s: float | None = None,
    recording: str | Path | None = None,
    chains: Mapping[str, Callable[[], Any]] | None = None,
    fusion: Callable[[], Any] | None = None,
    sources: Mapping[str, Callable[[float], FrameStream]] | None = None,
    supervisor_hook: Callable[[Supervisor], None] | None = None,
) -> RunSummary:
    """Run a sensor node: a supervised process per camera chain plus a fusion process.

    Parameters
    ----------
    config : path
        The node config (``NodeConfig`` sections plus ``sources:``, ``runtime:``,
        ``central:``).
    out : path
        Output folder: ``oois.jsonl``, ``events.jsonl`` (appended), the outbox.
    duration_s : float, optional
        Stop after this many seconds (default: at SIGTERM / SIGINT or when the sources end).
    recording : path, optional
        Replay this recording at its own pace instead of the config's ``sources:``.
    chains, fusion, sources : optional
        Picklable factories replacing the config's chains (camera → factory), fusion and
        sources (camera → factory); for tests and benchmarks.
    supervisor_hook : callable, optional
        Called with the :class:`Supervisor` before it runs (e.g. to keep a handle for
        :meth:`Supervisor.request_stop` from another thread).

    Returns
    -------
    RunSummary
        Frames, drops, restarts, CPU per process, latency quantiles.

    Raises
    ------
    NodeRunError
        Every chain, or the fusion, crashed ``runtime.max_startup_failures`` times before
        it ran (the message has each one's last error).
    InvalidInputError
        A bad runtime section, no sources.
    """
    cfg = load_runtime_config(config, out=out, recording=recording)
    config = Path(config).resolve()
    if sources is None:
        sources = source_factories(cfg)
    rec = cfg.sources.recording if cfg.sources is not None else None
    ground = None
    if chains is None or fusion is None:
        ground = _ground_once(config, rec, list(sources))
    chain_factories = {
        cam: (chains[cam] if chains is not None else NodeChainFactory(config, cam, rec, ground))
        for cam in sources
    }
    missing = sorted(set(sources) - set(chain_factories))
    if missing:  # pragma: no cover - built from the same keys
        raise InvalidInputError(f"no chain for cameras {missing}")
    sup = Supervisor(
        {cam: (sources[cam], chain_factories[cam]) for cam in sources},
        fusion if fusion is not None else NodeFusionFactory(config, rec, ground),
        out=Path(out),
        options=cfg.runtime,
        node_id=cfg.node_id,
        central=cfg.central,
    )
    if supervisor_hook is not None:
        supervisor_hook(sup)
    summary = sup.run(duration_s)
    if summary.stop_reason in ("every chain failed", "the fusion process failed"):
        failed = "; ".join(
            f"{name}: {_last_line(p.last_error)}" for name, p in summary.processes.items()
            if p.failed
        )  # fmt: skip
        raise NodeRunError(
            f"the node stopped: {summary.stop_reason} to start ({failed}); fix the config's "
            "cameras / sources (or the device), the outputs so far are in "
            f"{Path(out)}"
        )
    return summary
