"""The node's supervisor: starts the chain and fusion processes, watches them, stops them.

One process per camera chain plus one fusion process, started with the ``spawn`` context
(a fresh interpreter each: no fork of a process with threads, one ZeroMQ context each).
The supervisor (the process that called :meth:`Supervisor.run`) binds two internal
sockets in a private temp folder — a PULL for every process's heartbeats (``Report``) and a
PUB for commands (``Control``) — and then:

- restarts a process that exits with an error (a crash, SIGKILL) after a back-off that
  doubles per crash in a row (``restart_backoff_s`` … ``restart_backoff_max_s``; reset once
  it ran for ten back-offs), counting it; the other processes go on;
- kills (SIGKILL) and restarts a process whose heartbeats stop for ``hang_timeout_s``
  (``startup_timeout_s`` before its first), counting it as a hang;
- gives a process up after ``max_startup_failures`` crashes in a row before its first
  heartbeat (a config or device error: restarting cannot help), and stops the node when
  every chain (or the fusion) is given up;
- starts the sources (``Start``, with the monotonic origin of paced replays) once every
  chain has built its processing and sent its first heartbeat, so that no frame is lost
  to a slow start-up; repeated every heartbeat period for restarted chains;
- tells the fusion which chains run (``NodeStatus``), for the node's Health;
- stops on SIGTERM / SIGINT, at ``duration_s``, or when every chain's source has ended:
  the chains first (so that the fusion receives their last observations), then the fusion
  (it fuses what it holds, flushes and closes its outputs), each with a ``Stop`` repeated
  until it exits, then SIGTERM, then SIGKILL after ``stop_timeout_s``.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import tempfile
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from thermokit.node._runtime_chain import ChainSpec, Endpoints, chain_main, topic
from thermokit.node._runtime_config import CentralOptions, RuntimeOptions
from thermokit.node._runtime_fusion import FusionSpec, fusion_main

#: Modules the fork server imports before it forks the node's processes.
_PRELOAD = {
    "thermokit.node._ipc",
    "thermokit.node._runtime_chain",
    "thermokit.node._runtime_fusion",
    "thermokit.node._runtime_output",
    "thermokit.node._runtime_sources",
    "zmq",
}
_CHAIN_COUNTERS = (
    "frames_read",
    "frames_processed",
    "frames_dropped",
    "frames_bad",
    "send_dropped",
)


@dataclass
class ProcessSummary:
    """What one of the node's processes did over the run (all its incarnations).

    Attributes
    ----------
    name : ``chain/<camera>`` or ``fusion``
    starts, restarts, hangs : int
        Processes started; restarts after a crash or hang; of those, hangs (killed).
    cpu_s : float
        CPU time, seconds (from the heartbeats; a killed incarnation's last interval is
        missing).
    counters : dict
        Chains: ``frames_read``, ``frames_processed``, ``frames_dropped`` (input queue),
        ``frames_bad``, ``send_dropped``; fusion: the ``FusionStats`` fields.
    exit_codes : list of int
        Exit code of every incarnation that ended (negative: killed by that signal).
    last_error : str
    failed : bool
        Given up: it crashed ``max_startup_failures`` times in a row before its first
        heartbeat (a config or device error, not a passing fault); not restarted again.
    """

    name: str
    starts: int = 0
    restarts: int = 0
    hangs: int = 0
    cpu_s: float = 0.0
    counters: dict[str, float] = field(default_factory=dict)
    exit_codes: list[int] = field(default_factory=list)
    last_error: str = ""
    failed: bool = False


@dataclass
class RunSummary:
    """The health summary of one node run (``thermokit node run`` prints it at exit).

    Attributes
    ----------
    wall_s : float
        Duration of the run, seconds.
    cpu_s : float
        CPU time of the supervisor and of the node's processes (from their heartbeats;
        with ``forkserver`` the one-off imports of the fork server are not included),
        seconds.
    cores : float
        ``cpu_s / wall_s``: cores used on average.
    processes : dict
        Name → :class:`ProcessSummary`.
    stop_reason : str
        ``"signal SIGTERM"``, ``"duration"``, ``"sources ended"``, ``"stop requested"``.
    """

    wall_s: float
    cpu_s: float
    cores: float
    processes: dict[str, ProcessSummary]
    stop_reason: str

    @property
    def fusion(self) -> dict[str, float]:
        """The fusion's counters (``frame_sets``, ``latency_p99_s``, …)."""
        return self.processes["fusion"].counters

    def chain(self, camera_id: str) -> ProcessSummary:
        """The summary of one camera's chain."""
        return self.processes[f"chain/{camera_id}"]

    def as_dict(self) -> dict[str, Any]:
        """A JSON-serialisable view."""
        return {
            "wall_s": self.wall_s,
            "cpu_s": self.cpu_s,
            "cores": self.cores,
            "stop_reason": self.stop_reason,
            "processes": {
                n: {
                    "starts": p.starts,
                    "restarts": p.restarts,
                    "hangs": p.hangs,
                    "cpu_s": p.cpu_s,
                    "cores": p.cpu_s / self.wall_s if self.wall_s else 0.0,
                    "exit_codes": p.exit_codes,
                    "last_error": p.last_error,
                    **p.counters,
                }
                for n, p in self.processes.items()
            },
        }


@dataclass
class _Child:
    name: str
    target: Callable[[Any], None]
    make_spec: Callable[[int], Any]
    summary: ProcessSummary
    proc: Any = None
    incarnation: int = -1
    started_at: float = 0.0
    last_beat: float | None = None
    restart_at: float | None = None
    consecutive: int = 0
    finished: bool = False
    last: Any = None  # the current incarnation's last Report
    prev_cpu: float = 0.0
    prev_counts: dict[str, float] = field(default_factory=dict)
    killed_for_hang: bool = False
    startup_failures: int = 0


class Supervisor:
    """Run a node: one chain process per camera plus a fusion process, supervised.

    Parameters
    ----------
    chains : mapping of str to (source factory, chain factory)
        Camera id → ``(source, chain)``: picklable callables, called in the chain process
        (``source()`` → iterator of ``(ImageFrame, capture_monotonic_s)``, ``chain()`` →
        an object with ``process(ImageFrame) -> list[Observation]``).
    fusion : callable
        Picklable; called in the fusion process, returns an object with
        ``update(t, {camera: [Observation]}) -> (list[Ooi], list[Event])``.
    out : Path
        Output folder (``oois.jsonl``, ``events.jsonl``).
    options : RuntimeOptions
    node_id : str
    central : CentralOptions, optional
    start_method : {"forkserver", "spawn"}
        How children start: ``forkserver`` (default: forked from a single-threaded server
        that pre-imported the runtime, fast restarts) or ``spawn`` (a fresh interpreter).
    """

    def __init__(
        self,
        chains: Mapping[str, tuple[Callable[[float], Any], Callable[[], Any]]],
        fusion: Callable[[], Any],
        *,
        out: Path,
        options: RuntimeOptions | None = None,
        node_id: str = "node",
        central: CentralOptions | None = None,
        start_method: str = "forkserver",
    ) -> None:
        if not chains:
            from thermokit._errors import InvalidInputError

            raise InvalidInputError(
                "a node needs at least one camera chain: list the cameras in sources.cameras"
            )
        self.options = options or RuntimeOptions()
        self.out = Path(out)
        self.node_id = node_id
        self.central = central
        if start_method not in ("forkserver", "spawn"):
            from thermokit._errors import InvalidInputError

            raise InvalidInputError(
                f"start_method must be 'forkserver' or 'spawn' (never fork: the supervisor "
                f"runs threads), got {start_method!r}"
            )
        self._ctx = mp.get_context(start_method)
        if start_method == "forkserver":
            # The fork server (single-threaded) imports the runtime and the factories'
            # modules once; every chain start and restart forks from it, without the
            # seconds of imports a spawned interpreter needs.
            factories = [fusion, *(f for pair in chains.values() for f in pair)]
            modules = {type(f).__module__ for f in factories} - {"__main__", "builtins"}
            self._ctx.set_forkserver_preload(sorted(_PRELOAD | modules))
        self._chains = dict(chains)
        self._fusion = fusion
        self._stop = threading.Event()
        self._stop_reason = ""

    def request_stop(self, reason: str = "stop requested") -> None:
        """Ask :meth:`run` to shut the node down cleanly (thread- and signal-safe)."""
        if not self._stop.is_set():
            self._stop_reason = reason
            self._stop.set()

    # -- processes ------------------------------------------------------------------------

    def _start(self, child: _Child) -> None:
        child.incarnation += 1
        spec = child.make_spec(child.incarnation)
        child.proc = self._ctx.Process(  # type: ignore[attr-defined]
            target=child.target, args=(spec,), name=f"thermokit-{child.name}", daemon=False
        )
        child.proc.start()
        child.summary.starts += 1
        child.started_at = time.monotonic()
        child.last_beat = None
        child.last = None
        child.restart_at = None
        child.killed_for_hang = False

    def _retire(self, child: _Child) -> None:
        """Fold the ended incarnation's last counters into the totals."""
        if child.last is not None:
            child.prev_cpu += child.last.cpu_s
            body = getattr(child.last, child.last.WhichOneof("body"))
            for f in _CHAIN_COUNTERS if child.name != "fusion" else ():
                child.prev_counts[f] = child.prev_counts.get(f, 0) + getattr(body, f)
            if child.name == "fusion":
                for fd, value in body.ListFields():
                    child.prev_counts[fd.name] = value  # fusion counters: the last incarnation's
            if child.last.last_error:
                child.summary.last_error = child.last.last_error
        child.last = None

    def _totals(self, child: _Child) -> tuple[float, dict[str, float]]:
        cpu = child.prev_cpu
        counts = dict(child.prev_counts)
        if child.last is not None:
            cpu += child.last.cpu_s
            body = getattr(child.last, child.last.WhichOneof("body"))
            if child.name == "fusion":
                counts.update({fd.name: v for fd, v in body.ListFields()})
            else:
                for f in _CHAIN_COUNTERS:
                    counts[f] = counts.get(f, 0) + getattr(body, f)
                counts["queue_depth"] = body.queue_depth
        return cpu, counts

    def _status(self, chains: list[_Child]) -> bytes:
        from thermokit.node._ipc import encode_status
        from thermokit.transport._pb import internal_pb2 as ipb

        st = ipb.NodeStatus()
        for ch in chains:
            _, counts = self._totals(ch)
            st.chains.add(
                camera_id=ch.name.removeprefix("chain/"),
                restarts=ch.summary.restarts,
                running=ch.proc is not None and ch.proc.is_alive() and ch.last_beat is not None,
                frames=int(counts.get("frames_read", 0)),
                dropped_frames=int(
                    counts.get("frames_dropped", 0) + counts.get("frames_bad", 0)
                    + counts.get("send_dropped", 0)
                ),
                queue_depth=int(counts.get("queue_depth", 0)),
            )  # fmt: skip
        return encode_status(st)

    # -- the run --------------------------------------------------------------------------

    def run(self, duration_s: float | None = None) -> RunSummary:
        """Run until SIGTERM / SIGINT, ``duration_s``, :meth:`request_stop` or the sources end.

        Signal handlers are installed while it runs when called from the main thread.

        Returns
        -------
        RunSummary
        """
        import zmq

        from thermokit.node._ipc import decode_report, encode_start, encode_stop
        from thermokit.transport import MessageError

        opts = self.options
        self.out.mkdir(parents=True, exist_ok=True)
        old_handlers: dict[signal.Signals, Any] = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                old_handlers[sig] = signal.signal(
                    sig, lambda s, _f: self.request_stop(f"signal {signal.Signals(s).name}")
                )
        t_start = time.monotonic()
        cpu0 = time.process_time()
        tmp = tempfile.mkdtemp(prefix="tk-node-")
        endpoints = Endpoints(f"ipc://{tmp}/obs", f"ipc://{tmp}/rep", f"ipc://{tmp}/ctl")
        ctx = zmq.Context()
        rep = ctx.socket(zmq.PULL)
        rep.setsockopt(zmq.LINGER, 0)
        rep.bind(endpoints.reports)
        ctl = ctx.socket(zmq.PUB)
        ctl.setsockopt(zmq.LINGER, 0)
        ctl.bind(endpoints.control)
        cameras = tuple(self._chains)

        def chain_spec(cam: str) -> Callable[[int], ChainSpec]:
            source, chain = self._chains[cam]
            return lambda inc: ChainSpec(cam, source, chain, endpoints, opts, inc)

        fusion = _Child(
            "fusion", fusion_main,
            lambda inc: FusionSpec(
                self._fusion, cameras, endpoints, opts, self.out, self.node_id, 0,
                self.central, inc,
            ),
            ProcessSummary("fusion"),
        )  # fmt: skip
        chains = [
            _Child(f"chain/{c}", chain_main, chain_spec(c), ProcessSummary(f"chain/{c}"))
            for c in cameras
        ]
        by_name = {c.name: c for c in [fusion, *chains]}
        next_status = 0.0
        origin: float | None = None  # when the sources start (every chain ready)
        try:
            self._start(fusion)
            for ch in chains:
                self._start(ch)
            while True:
                now = time.monotonic()
                if duration_s is not None and now - t_start >= duration_s:
                    self.request_stop("duration")
                if self._stop.is_set():
                    break
                self._drain_reports(rep, by_name, decode_report, MessageError)
                for child in [fusion, *chains]:
                    self._watch(child, now)
                if fusion.finished:  # the fusion failed to start
                    self.request_stop("the fusion process failed")
                    break
                if all(ch.finished for ch in chains):
                    failed = all(ch.summary.failed for ch in chains)
                    self.request_stop("every chain failed" if failed else "sources ended")
                    break
                if origin is None and (
                    all(ch.finished or ch.last_beat is not None for ch in chains)
                    or now - t_start > opts.startup_timeout_s
                ):
                    origin = time.monotonic() + 2 * opts.heartbeat_s
                    next_status = 0.0
                if now >= next_status:
                    with contextlib.suppress(zmq.Again):
                        ctl.send_multipart([topic("fusion"), self._status(chains)], zmq.NOBLOCK)
                        if origin is not None:
                            for ch in chains:
                                ctl.send_multipart([topic(ch.name), encode_start(origin)])
                    next_status = now + opts.heartbeat_s
                self._stop.wait(0.05)
            # -- shutdown: chains, then the fusion -----------------------------------------
            reason = self._stop_reason or "stop requested"
            for group in (chains, [fusion]):
                self._shutdown(group, ctl, encode_stop(reason), rep, by_name, decode_report,
                               MessageError)  # fmt: skip
            self._drain_reports(rep, by_name, decode_report, MessageError)
        finally:
            for child in [fusion, *chains]:
                if child.proc is not None and child.proc.is_alive():
                    child.proc.kill()
                    child.proc.join(5)
            rep.close()
            ctl.close()
            ctx.term()
            for name in ("obs", "rep", "ctl"):
                with contextlib.suppress(OSError):
                    os.unlink(f"{tmp}/{name}")
            with contextlib.suppress(OSError):
                os.rmdir(tmp)
            for sig, handler in old_handlers.items():
                signal.signal(sig, handler)
        wall = time.monotonic() - t_start
        processes = {}
        cpu = time.process_time() - cpu0  # the supervisor's own
        for child in [fusion, *chains]:
            cpu_s, counts = self._totals(child)
            child.summary.cpu_s, child.summary.counters = cpu_s, counts
            if child.last is not None and child.last.last_error:
                child.summary.last_error = child.last.last_error
            processes[child.name] = child.summary
            cpu += cpu_s
        processes["supervisor"] = ProcessSummary("supervisor", 1, cpu_s=time.process_time() - cpu0)
        return RunSummary(wall, cpu, cpu / wall if wall > 0 else 0.0, processes,
                          self._stop_reason or "stop requested")  # fmt: skip

    def _drain_reports(self, rep: Any, by_name: dict[str, _Child], decode: Any, error: Any) -> None:
        import zmq

        while True:
            try:
                data = rep.recv(zmq.NOBLOCK)
            except zmq.Again:
                return
            try:
                r = decode(data)
            except error:
                continue  # counted nowhere else: internal senders only; ignore garbage
            body = r.WhichOneof("body")
            name = "fusion" if body == "fusion" else f"chain/{r.chain.camera_id}"
            child = by_name.get(name)
            if child is None or r.incarnation != child.incarnation:
                continue  # a report of an incarnation already retired
            child.last = r
            if not r.failed:  # a failure report is no heartbeat
                child.last_beat = time.monotonic()

    def _watch(self, child: _Child, now: float) -> None:
        opts = self.options
        if child.finished:
            return
        proc = child.proc
        if proc is None:
            if child.restart_at is not None and now >= child.restart_at:
                self._start(child)
            return
        if proc.is_alive():
            if child.last_beat is None:
                silent, limit = now - child.started_at, opts.startup_timeout_s
            else:
                silent, limit = now - child.last_beat, opts.hang_timeout_s
            if silent > limit:
                child.killed_for_hang = True
                proc.kill()
                proc.join(5)
            else:
                return
        code = proc.exitcode if proc.exitcode is not None else -9
        child.summary.exit_codes.append(code)
        ran = now - child.started_at
        hang = child.killed_for_hang
        never_started = child.last_beat is None
        self._retire(child)
        child.proc = None
        if code == 0 and not hang:
            child.finished = True
            return
        child.startup_failures = child.startup_failures + 1 if never_started else 0
        if child.startup_failures >= opts.max_startup_failures:
            child.finished = child.summary.failed = True
            if not child.summary.last_error:
                child.summary.last_error = f"exit code {code} before its first heartbeat"
            return
        child.summary.restarts += 1
        child.summary.hangs += int(hang)
        if ran > 10 * opts.restart_backoff_s:
            child.consecutive = 0
        child.consecutive += 1
        delay = min(
            opts.restart_backoff_max_s, opts.restart_backoff_s * 2 ** (child.consecutive - 1)
        )
        child.restart_at = now + delay

    def _shutdown(
        self, group: list[_Child], ctl: Any, stop: bytes, rep: Any, by_name: dict[str, _Child],
        decode: Any, error: Any,
    ) -> None:  # fmt: skip
        import zmq

        opts = self.options
        t0 = time.monotonic()
        termed = False
        while True:
            alive = [c for c in group if c.proc is not None and c.proc.is_alive()]
            self._drain_reports(rep, by_name, decode, error)
            if not alive:
                break
            elapsed = time.monotonic() - t0
            for c in alive:  # repeated: a SUB that joined late misses the first one
                with contextlib.suppress(zmq.Again):
                    ctl.send_multipart([topic(c.name), stop], zmq.NOBLOCK)
            if elapsed > opts.stop_timeout_s and not termed:
                for c in alive:
                    c.proc.terminate()
                termed = True
            if elapsed > 2 * opts.stop_timeout_s:
                for c in alive:
                    c.proc.kill()
                    c.proc.join(5)
                break
            time.sleep(0.05)
        end = time.monotonic() + 0.2  # the last reports are sent just before the exit
        while rep.poll(20) or time.monotonic() < end:
            self._drain_reports(rep, by_name, decode, error)
            if all(c.last is None or c.last.finished for c in group):
                break
        for c in group:
            if c.proc is not None:
                c.proc.join(1)
                c.summary.exit_codes.append(c.proc.exitcode if c.proc.exitcode is not None else -9)
                self._retire(c)
                c.proc = None
                c.finished = True
