"""The sensor node: per-camera chains → fused, tracked objects of interest → rule events.

- :class:`NodeConfig` — the node YAML (``NodeConfig.load(path)``; unknown keys are errors).
- :func:`build_chain` → :class:`CameraChain` — one camera's steps (undistort → stabilise →
  foreground → blobs → reference point → ground → temperature → WGS84), ``process(frame)
  -> list[Observation]``, bad frames skipped and counted in ``stats``; the steps are in
  :data:`STEPS` (a registry by name, :func:`register_step`).
- :func:`build_fusion` → :class:`Fusion` — ``update(t, observations) -> (oois, events)``
  (:mod:`thermokit.fusion`).
- :func:`replay` — a recording through the whole node, in process, deterministic, writing
  ``oois.jsonl``, ``events.jsonl`` and ``summary.json`` (``thermokit node replay``).
- :func:`run_node` / :class:`Supervisor` — the live node (``thermokit node run``): a process
  per camera chain plus a fusion process, protobuf over ZeroMQ, drop-oldest queues, restarts
  (``docs/node-runtime.md``).
- Currencies: :class:`Observation` (one object in one camera's frame, site metres) and
  :class:`Ooi` (a fused, tracked object). See ``docs/node.md``.
"""

from thermokit.fusion import Fusion
from thermokit.node._build import build_fusion
from thermokit.node._chain import SKIP_REASONS, CameraChain, build_chain
from thermokit.node._config import ConfigError, NodeConfig
from thermokit.node._replay import ReplaySummary, ooi_record, replay
from thermokit.node._runtime import NodeRunError, run_node
from thermokit.node._runtime_config import RuntimeOptions, load_runtime_config
from thermokit.node._steps import STEPS, ChainContext, register_step
from thermokit.node._supervisor import ProcessSummary, RunSummary, Supervisor
from thermokit.node._types import OOI_CLASSES, Observation, Ooi

__all__ = [
    "OOI_CLASSES",
    "SKIP_REASONS",
    "STEPS",
    "CameraChain",
    "ChainContext",
    "ConfigError",
    "Fusion",
    "NodeConfig",
    "NodeRunError",
    "Observation",
    "Ooi",
    "ProcessSummary",
    "ReplaySummary",
    "RunSummary",
    "RuntimeOptions",
    "Supervisor",
    "build_chain",
    "build_fusion",
    "load_runtime_config",
    "ooi_record",
    "register_step",
    "replay",
    "run_node",
]
