"""The fusion process: collect each frame set's observations, ``fusion.update``, write, publish.

Observations arrive per camera and frame (``CameraObservations`` on a PULL socket). They
are grouped by frame index (cameras triggered by one frame clock share it) into a bounded
set of pending frame sets. A set is fused, in frame order, as soon as every awaited camera
has delivered it *or moved past it* (a camera's frames come in order: one that sent a later
frame dropped this one), or when it has waited ``fusion_wait_s`` — a camera that stops does
not stop the node. Cameras the supervisor reports down, and cameras silent for
``stale_camera_s``, are not awaited. When more than ``fusion_queue_sets`` sets wait, the
oldest are fused with what they have; when more than that many are ready at once (the
fusion fell behind), the oldest are dropped unfused and counted. Messages for a set already
fused count as late.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from thermokit.node._runtime_chain import (
    Endpoints,
    install_child_signals,
    report_and_control,
)
from thermokit.node._runtime_config import CentralOptions, RuntimeOptions

if TYPE_CHECKING:
    from thermokit.node._ipc import CameraObservations


@dataclass(frozen=True)
class FusionSpec:
    """Everything the fusion process needs (pickled into the ``spawn``-ed child)."""

    fusion: Callable[[], Any]
    cameras: tuple[str, ...]
    endpoints: Endpoints
    options: RuntimeOptions
    out: Path
    node_id: str
    boot_epoch: int
    central: CentralOptions | None = None
    incarnation: int = 0
    frame: str = "site"


@dataclass
class _Set:
    first_arrival: float
    parts: dict[str, CameraObservations] = field(default_factory=dict)
    partial: bool = False


def _quantiles(values: deque[float]) -> tuple[float, float]:
    if not values:
        return 0.0, 0.0
    a = np.fromiter(values, float)
    return float(np.percentile(a, 50)), float(np.percentile(a, 99))


class FrameSetCollector:
    """Groups per-camera observations into frame sets and says which are ready (in order).

    Parameters
    ----------
    cameras : tuple of str
        The node's cameras.
    wait_s : float
        Longest wait for a set's missing cameras, seconds (from its first arrival).
    max_sets : int
        Most sets waiting: beyond, the oldest are fused at once with what they have (a
        camera that lags this far is not waited for); and when more than this many sets
        are ready at once (the fusion fell behind), the oldest are dropped unfused
        (counted in ``dropped``).
    stale_s : float
        A camera that delivered nothing for this long (since ``t0`` if never) is not awaited.
    t0 : float, optional
        Start time (``time.monotonic()`` by default).
    """

    def __init__(
        self,
        cameras: tuple[str, ...],
        wait_s: float,
        max_sets: int,
        stale_s: float,
        t0: float | None = None,
    ) -> None:
        self.t0 = time.monotonic() if t0 is None else t0
        self.cameras = cameras
        self.wait_s, self.max_sets, self.stale_s = wait_s, max_sets, stale_s
        self.pending: dict[int, _Set] = {}
        self.last_index: dict[str, int] = {}
        self.last_seen: dict[str, float] = {}
        self.down: set[str] = set()
        self.done_until = -1  # every set with index <= it is fused or dropped
        self.forced_until = -1  # every pending set with index <= it is fused without waiting
        self.dropped = self.late = self.partial = 0

    def add(self, msg: CameraObservations, now: float) -> None:
        """File one camera's frame (late ones, for sets already out, are counted and dropped)."""
        self.last_seen[msg.camera_id] = now
        prev = self.last_index.get(msg.camera_id, -1)
        self.last_index[msg.camera_id] = max(prev, msg.frame_index)
        if msg.frame_index <= self.done_until:
            self.late += 1
            return
        s = self.pending.setdefault(msg.frame_index, _Set(now))
        s.parts[msg.camera_id] = msg
        if len(self.pending) > self.max_sets:  # too many waiting: the oldest wait no more
            keys = sorted(self.pending)
            self.forced_until = max(self.forced_until, keys[len(keys) - self.max_sets - 1])

    def _awaited(self, now: float) -> list[str]:
        return [
            c
            for c in self.cameras
            if c not in self.down and now - self.last_seen.get(c, self.t0) < self.stale_s
        ]

    def ready(self, now: float, *, flush: bool = False) -> list[tuple[int, _Set]]:
        """The sets to fuse now, in frame order (all of them with ``flush``)."""
        out = []
        awaited = self._awaited(now)
        while self.pending:
            k = min(self.pending)
            s = self.pending[k]
            complete = all(c in s.parts or self.last_index.get(c, -1) > k for c in awaited)
            waited = now - s.first_arrival >= self.wait_s
            if not (flush or complete or waited or k <= self.forced_until):
                break
            s.partial = any(c not in s.parts for c in self.cameras if c not in self.down)
            del self.pending[k]
            self.done_until = k
            out.append((k, s))
        if len(out) > self.max_sets and not flush:  # the fusion fell behind: keep the newest
            self.dropped += len(out) - self.max_sets
            out = out[-self.max_sets :]
        self.partial += sum(s.partial for _, s in out)
        return out


def next_boot_epoch(out: Path) -> int:
    """Increment and persist the boot epoch in ``out/boot_epoch`` (a node without a central).

    Every start of the fusion process numbers its published envelopes in a new epoch (its
    ``seq`` restarts at 1), as the outbox does for a node with a central.
    """
    path = out / "boot_epoch"
    try:
        epoch = int(path.read_text().strip()) + 1
    except (OSError, ValueError):
        epoch = 1
    out.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(f"{epoch}\n")
    os.replace(tmp, path)
    return epoch


def fusion_main(spec: FusionSpec) -> None:
    """Run the fusion until told to stop (child entry point)."""
    import zmq

    from thermokit.node._ipc import decode_control, decode_observations, encode_report
    from thermokit.node._runtime_output import NodeOutputs
    from thermokit.transport import MessageError, pb
    from thermokit.transport._pb import internal_pb2 as ipb

    stop = threading.Event()
    install_child_signals(stop, spec.options)
    started = time.monotonic()
    opts = spec.options
    ctx = zmq.Context()
    pull = ctx.socket(zmq.PULL)
    pull.setsockopt(zmq.RCVHWM, 64)
    pull.setsockopt(zmq.LINGER, 0)
    pull.bind(spec.endpoints.observations)
    rep, ctl = report_and_control(ctx, spec.endpoints, "fusion")
    pub = None
    if opts.publish != "none":
        pub = ctx.socket(zmq.PUB)
        pub.setsockopt(zmq.LINGER, 500)
        pub.setsockopt(zmq.SNDHWM, 1000)
        pub.bind(opts.publish)
    link = outbox = None
    boot_epoch = spec.boot_epoch or next_boot_epoch(spec.out)
    if spec.central is not None:
        from thermokit.transport import NodeLink, Outbox, load_keypair

        outbox = Outbox(spec.central.outbox, spec.node_id)
        boot_epoch = outbox.boot_epoch
        link = NodeLink(
            spec.central.endpoint, outbox, load_keypair(spec.central.key),
            load_keypair(spec.central.server_key).public,
        ).start()  # fmt: skip
    outputs = NodeOutputs(
        spec.out, spec.node_id, boot_epoch, publish=pub, link=link, frame=spec.frame
    )
    collector = FrameSetCollector(
        spec.cameras, opts.fusion_wait_s, opts.fusion_queue_sets, opts.stale_camera_s
    )
    latency: deque[float] = deque(maxlen=100_000)
    event_latency: deque[float] = deque(maxlen=100_000)
    counts = dict.fromkeys(("sets", "event_sets", "rejected"), 0)
    status: dict[str, Any] = {}
    last_error = ""

    def report(finished: bool = False, failed: bool = False) -> None:
        r = ipb.Report(
            pid=os.getpid(), incarnation=spec.incarnation,
            cpu_s=time.process_time(), uptime_s=time.monotonic() - started,
            finished=finished, failed=failed,
            last_error=(last_error or outputs.last_error)[-512:],
        )  # fmt: skip
        f = r.fusion
        f.frame_sets, f.partial_sets, f.dropped_sets = (
            counts["sets"],
            collector.partial,
            collector.dropped,
        )
        f.late_messages, f.rejected_messages = collector.late, counts["rejected"]
        f.oois, f.events = outputs.counts["oois"], outputs.counts["events"]
        f.published, f.queue_depth = outputs.counts["published"], len(collector.pending)
        f.latency_p50_s, f.latency_p99_s = _quantiles(latency)
        f.event_latency_p50_s, f.event_latency_p99_s = _quantiles(event_latency)
        f.event_sets = counts["event_sets"]
        with contextlib.suppress(zmq.Again):
            rep.send(encode_report(r), zmq.NOBLOCK)

    def health(now: float, t: float) -> None:
        h = pb.Health(period_s=opts.health_period_s, uptime_s=now - started)
        load = os.getloadavg()[0] / max(1, os.cpu_count() or 1) * 100
        h.cpu_percent = min(100.0, max(0.0, load))
        h.queue_depth = len(collector.pending)
        if outbox is not None:
            st = outbox.stats()
            h.outbox_messages, h.outbox_bytes = st.messages, st.bytes
            h.outbox_capacity_bytes = st.capacity_bytes
            h.disk_free_bytes = shutil.disk_usage(spec.central.outbox.parent).free  # type: ignore[union-attr]
        for cam in spec.cameras:
            c = status.get(cam)
            h.cameras.add(
                camera_id=cam,
                frames=c.frames if c else 0,
                dropped_frames=c.dropped_frames if c else 0,
                queue_depth=c.queue_depth if c else 0,
                restarts=c.restarts if c else 0,
                running=c.running if c else False,
            )
        outputs.health(h, t)

    try:
        fusion = spec.fusion()
    except BaseException:
        last_error = traceback.format_exc(limit=3)
        report(failed=True)
        outputs.close()
        raise
    report()
    poller = zmq.Poller()
    poller.register(pull, zmq.POLLIN)
    poller.register(ctl, zmq.POLLIN)
    next_beat = time.monotonic() + opts.heartbeat_s
    next_health = time.monotonic() + opts.health_period_s
    last_t = 0.0
    stopping_since: float | None = None

    def fuse(ready: list[tuple[int, _Set]]) -> None:
        nonlocal last_t
        for k, s in ready:
            parts = s.parts
            t = min(p.time_s for p in parts.values())
            obs = {cam: list(p.observations) for cam, p in parts.items()}
            oois, events = fusion.update(t, obs)
            outputs.write(t, k, list(oois), list(events))
            done = time.monotonic()
            lat = done - min(p.capture_monotonic_s for p in parts.values())
            latency.append(lat)
            if events:
                event_latency.append(lat)
                counts["event_sets"] += 1
            counts["sets"] += 1
            last_t = t

    try:
        while True:
            timeout_ms = 20 if collector.pending else int(opts.heartbeat_s * 500)
            events_ready = dict(poller.poll(timeout_ms))
            now = time.monotonic()
            if pull in events_ready:
                for _ in range(1000):
                    try:
                        data = pull.recv(zmq.NOBLOCK)
                    except zmq.Again:
                        break
                    try:
                        msg = decode_observations(data)
                    except MessageError as exc:
                        counts["rejected"] += 1
                        last_error = f"observations refused ({exc.reason}): {exc}"
                        continue
                    if msg.camera_id not in spec.cameras:
                        counts["rejected"] += 1
                        last_error = f"observations of unknown camera {msg.camera_id!r}"
                        continue
                    collector.add(msg, now)
            if ctl in events_ready:
                while ctl.poll(0):
                    parts = ctl.recv_multipart(zmq.NOBLOCK)
                    try:
                        cmsg = decode_control(parts[-1])
                    except MessageError as exc:
                        counts["rejected"] += 1
                        last_error = f"control message refused: {exc}"
                        continue
                    which = cmsg.WhichOneof("command")
                    if which == "stop":
                        stop.set()
                    elif which == "status":
                        status = {c.camera_id: c for c in cmsg.status.chains}
                        collector.down = {c.camera_id for c in cmsg.status.chains if not c.running}
            if stop.is_set() and stopping_since is None:
                stopping_since = now
            # stopping: take in what is still queued (the chains stopped first), then flush
            if stopping_since is not None and (
                pull not in events_ready or now - stopping_since > opts.stop_timeout_s / 2
            ):
                fuse(collector.ready(now, flush=True))
                break
            fuse(collector.ready(time.monotonic()))
            if time.monotonic() >= next_beat:
                report()
                next_beat = time.monotonic() + opts.heartbeat_s
            if time.monotonic() >= next_health:
                health(time.monotonic(), last_t)
                next_health = time.monotonic() + opts.health_period_s
        health(time.monotonic(), last_t)
        if link is not None:
            link.wait_drained(opts.stop_timeout_s / 2)
        report(finished=True)
    finally:
        outputs.close()
        if link is not None:
            link.close()
        if outbox is not None:
            outbox.close()
        for sock in (pull, rep, ctl, pub):
            if sock is not None:
                sock.close()
        ctx.term()
