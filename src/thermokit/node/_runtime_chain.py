"""One camera chain process: source → bounded drop-oldest queue → ``chain.process`` → PUSH.

A reader thread takes frames from the source into a :class:`DropOldestQueue` (when the
chain falls behind, the oldest waiting frame goes and is counted: the chain always works on
recent frames instead of building up latency); the main thread processes them and pushes
one ``CameraObservations`` per frame to the fusion (``NOBLOCK``: a full fusion queue drops
the message and counts it). Heartbeats (``Report``) go to the supervisor from the main
thread, so a chain stuck in ``chain.process`` falls silent and is restarted.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Generic, TypeVar

from thermokit.node._runtime_config import RuntimeOptions

if TYPE_CHECKING:
    from thermokit.node._runtime_sources import FrameStream

T = TypeVar("T")


class DropOldestQueue(Generic[T]):
    """A bounded FIFO between two threads that drops its oldest item when full.

    Parameters
    ----------
    maxlen : int
        Most items kept (>= 1).

    Attributes
    ----------
    dropped : int
        Items dropped (pushed out by newer ones) so far.
    """

    def __init__(self, maxlen: int) -> None:
        self._items: deque[T] = deque()
        self._maxlen = maxlen
        self._cond = threading.Condition()
        self.dropped = 0
        self.closed = False

    def put(self, item: T) -> None:
        """Append ``item``; drops (and counts) the oldest when the queue is full."""
        with self._cond:
            if len(self._items) >= self._maxlen:
                self._items.popleft()
                self.dropped += 1
            self._items.append(item)
            self._cond.notify()

    def get(self, timeout: float) -> T | None:
        """The oldest item, waiting at most ``timeout`` s; None when there is none."""
        with self._cond:
            if not self._items and not self.closed:
                self._cond.wait(timeout)
            return self._items.popleft() if self._items else None

    def close(self) -> None:
        """No more items will come (wakes a waiting :meth:`get`)."""
        with self._cond:
            self.closed = True
            self._cond.notify_all()

    def __len__(self) -> int:
        with self._cond:
            return len(self._items)


@dataclass(frozen=True)
class Endpoints:
    """The node's internal ZeroMQ addresses (``ipc://`` in a private temp folder)."""

    observations: str  # fusion binds PULL, chains PUSH
    reports: str  # supervisor binds PULL, every process PUSHes
    control: str  # supervisor binds PUB, every process SUBs (topic = its name or b"all")


@dataclass(frozen=True)
class ChainSpec:
    """Everything a chain process needs (pickled into the ``spawn``-ed child).

    ``chain()`` and ``source(start_monotonic_s)`` are called in the child: the chain
    returns an object with ``process(ImageFrame) -> list[Observation]``; the source, once
    every chain is ready, the frame stream (a paced replay plays its first frame at
    ``start_monotonic_s``; a live source ignores it).
    """

    camera_id: str
    source: Callable[[float], FrameStream]
    chain: Callable[[], Any]
    endpoints: Endpoints
    options: RuntimeOptions
    incarnation: int = 0


def topic(name: str) -> bytes:
    """The control topic of a process (``chain/<camera>`` or ``fusion``)."""
    return name.encode()


def install_child_signals(stop: threading.Event, options: RuntimeOptions) -> None:
    """Set up a child process: its signals and OpenCV's threads.

    SIGINT is the supervisor's (ignored here), SIGTERM asks for a clean finish; OpenCV gets
    ``options.opencv_threads`` threads (the node's processes share the cores).
    """
    import cv2

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    cv2.setNumThreads(options.opencv_threads)


def report_and_control(ctx: Any, endpoints: Endpoints, name: str) -> tuple[Any, Any]:
    """A child's two supervisor sockets: PUSH for its reports, SUB for its control topic."""
    import zmq

    rep = ctx.socket(zmq.PUSH)
    rep.setsockopt(zmq.SNDHWM, 64)
    rep.setsockopt(zmq.LINGER, 1000)
    rep.connect(endpoints.reports)
    ctl = ctx.socket(zmq.SUB)
    ctl.setsockopt(zmq.LINGER, 0)
    for t in (topic(name), b"all"):
        ctl.setsockopt(zmq.SUBSCRIBE, t)
    ctl.connect(endpoints.control)
    return rep, ctl


def chain_main(spec: ChainSpec) -> None:
    """Run one camera chain until its source ends or it is told to stop (child entry point)."""
    import zmq

    from thermokit.node._ipc import decode_control, encode_observations, encode_report
    from thermokit.transport import MessageError
    from thermokit.transport._pb import internal_pb2 as ipb

    stop = threading.Event()
    install_child_signals(stop, spec.options)
    started = time.monotonic()
    ctx = zmq.Context()
    push = ctx.socket(zmq.PUSH)
    push.setsockopt(zmq.SNDHWM, 16)
    push.setsockopt(zmq.LINGER, 2000)
    push.connect(spec.endpoints.observations)
    rep, ctl = report_and_control(ctx, spec.endpoints, f"chain/{spec.camera_id}")
    counts = dict.fromkeys(("read", "processed", "bad", "send_dropped"), 0)
    process_total = 0.0
    last_error = ""
    queue: DropOldestQueue[tuple[Any, float]] = DropOldestQueue(spec.options.queue_frames)
    reader_error: list[BaseException] = []

    def report(finished: bool = False, failed: bool = False) -> None:
        r = ipb.Report(
            pid=os.getpid(),
            incarnation=spec.incarnation,
            cpu_s=time.process_time(),
            uptime_s=time.monotonic() - started,
            finished=finished,
            failed=failed,
            last_error=last_error[-512:],
        )
        c = r.chain
        c.camera_id = spec.camera_id
        c.frames_read = counts["read"]
        c.frames_processed = counts["processed"]
        c.frames_dropped = queue.dropped
        c.frames_bad = counts["bad"]
        c.send_dropped = counts["send_dropped"]
        c.queue_depth = len(queue)
        c.mean_process_s = process_total / max(1, counts["processed"] + counts["bad"])
        # zmq.Again: the supervisor is busy; the next heartbeat carries the same counters
        with contextlib.suppress(zmq.Again):
            rep.send(encode_report(r), zmq.NOBLOCK)

    start_at: list[float] = []

    def control() -> None:
        nonlocal last_error
        while ctl.poll(0):
            parts = ctl.recv_multipart(zmq.NOBLOCK)
            try:
                msg = decode_control(parts[-1])
            except MessageError as exc:
                last_error = f"control message refused: {exc}"
                continue
            which = msg.WhichOneof("command")
            if which == "stop":
                stop.set()
            elif which == "start" and not start_at:
                start_at.append(msg.start.start_monotonic_s)

    try:
        chain = spec.chain()
        report()
        # wait until every chain is ready (the supervisor's Start), heartbeating meanwhile
        while not start_at and not stop.is_set():
            if ctl.poll(int(spec.options.heartbeat_s * 1000)):
                control()
            report()

        def read() -> None:
            try:
                for item in spec.source(start_at[0] if start_at else time.monotonic()):
                    if stop.is_set():
                        break
                    counts["read"] += 1
                    queue.put(item)
            except BaseException as exc:  # surfaced by the main thread: the process fails
                reader_error.append(exc)
            finally:
                queue.close()

        reader = threading.Thread(target=read, name=f"source-{spec.camera_id}", daemon=True)
        reader.start()
        next_beat = time.monotonic() + spec.options.heartbeat_s
        while not stop.is_set():
            item = queue.get(timeout=spec.options.heartbeat_s / 2)
            if item is not None:
                frame, captured = item
                t0 = time.perf_counter()
                try:
                    observations = chain.process(frame)
                    data = encode_observations(
                        spec.camera_id, int(frame.frame_index), float(frame.timestamp_s),
                        list(observations), capture_monotonic_s=captured,
                        process_s=time.perf_counter() - t0, incarnation=spec.incarnation,
                    )  # fmt: skip
                except Exception as exc:  # a bad frame (garbage, wrong size): skip, count
                    counts["bad"] += 1
                    last_error = f"frame {getattr(frame, 'frame_index', '?')}: {exc!r}"
                    process_total += time.perf_counter() - t0
                else:
                    process_total += time.perf_counter() - t0
                    counts["processed"] += 1
                    try:
                        push.send(data, zmq.NOBLOCK)
                    except zmq.Again:
                        counts["send_dropped"] += 1
            control()
            if time.monotonic() >= next_beat:
                report()
                next_beat = time.monotonic() + spec.options.heartbeat_s
            if item is None and queue.closed and len(queue) == 0:
                break
        if reader_error:
            failure = reader_error[0]
            raise RuntimeError(
                f"the source of camera {spec.camera_id!r} failed: {failure!r}"
            ) from failure
        report(finished=True)
    except BaseException:
        last_error = traceback.format_exc(limit=3)
        report(failed=True)
        raise
    finally:
        for sock in (push, rep, ctl):
            sock.close()
        ctx.term()
