"""The node's end of the link: a CurveZMQ DEALER that drains the outbox to the central.

:class:`NodeLink` owns one background thread and the only socket it uses (ZeroMQ sockets
are not thread-safe). The pipeline calls :meth:`NodeLink.send` (reliable stream: stored in
the :class:`~thermokit.transport.Outbox` first, sent when the link can) and
:meth:`NodeLink.send_live` (latest-only: one slot, overwritten by the next call, never
stored). The thread sends the outbox in order, several envelopes per frame (compressed), at
most ``window`` messages ahead of the central's cumulative Ack; when no Ack arrives for
``resend_after_s`` it goes back to the oldest unacknowledged message and resends
(go-back-N). The DEALER reconnects by itself after the central restarts; with
``ZMQ_IMMEDIATE`` nothing is queued while no connection is up.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections import deque
from dataclasses import dataclass

from thermokit._errors import InvalidInputError
from thermokit.transport._codec import Payload, decode_ack, encode_envelope
from thermokit.transport._errors import MessageError
from thermokit.transport._keys import KeyPair
from thermokit.transport._link_wire import check_codec, pack_frame
from thermokit.transport._outbox import Outbox, OutboxMessage
from thermokit.transport._pb import node_pb2 as pb


@dataclass(frozen=True)
class NodeLinkStats:
    """Counters of a :class:`NodeLink` since it started.

    Attributes
    ----------
    frames_sent, messages_sent, bytes_sent : int
        Wire frames, envelopes in them (first sends and resends) and frame bytes.
    resends : int
        Times the link went back to the oldest unacknowledged message (no Ack in time).
    acks : int
        Acks received; ``bad_acks`` were refused by ``decode_ack``.
    live_sent, live_replaced : int
        Live-position messages sent, and overwritten in the slot before they could go.
    outbox_messages, outbox_bytes : int
        What waits in the outbox now.
    clock_offset_s : float or None
        This node's wall clock minus the central's (from the Acks; includes the one-way
        delay of the Ack), None before the first Ack.
    """

    frames_sent: int
    messages_sent: int
    bytes_sent: int
    resends: int
    acks: int
    bad_acks: int
    live_sent: int
    live_replaced: int
    outbox_messages: int
    outbox_bytes: int
    clock_offset_s: float | None


class _Wake:
    """A self-pipe: other threads wake the link's ``zmq.Poller`` (which polls its read end)."""

    def __init__(self) -> None:
        self.r, self.w = os.pipe()
        os.set_blocking(self.r, False)
        os.set_blocking(self.w, False)
        self._flag = threading.Event()

    def set(self) -> None:
        if not self._flag.is_set():
            self._flag.set()
            # OSError: the pipe is full (already woken) or closed (the link stopped).
            with contextlib.suppress(OSError):
                os.write(self.w, b"x")

    def is_set(self) -> bool:
        return self._flag.is_set()

    def clear(self) -> None:
        self._flag.clear()
        with contextlib.suppress(BlockingIOError):
            while os.read(self.r, 4096):
                pass

    def wait(self, timeout: float) -> None:
        self._flag.wait(timeout)

    def close(self) -> None:
        for fd in (self.r, self.w):
            with contextlib.suppress(OSError):
                os.close(fd)


class NodeLink:
    """A node's reliable, encrypted link to one central.

    Parameters
    ----------
    endpoint : str
        The central's ZeroMQ address, ``tcp://HOST:PORT``.
    outbox : Outbox
        The node's outbox; its ``node_id`` and ``boot_epoch`` number the messages.
    node_keys : KeyPair
        The node's key pair (with the secret key); its public key must be in the central's
        allow-list as ``NODE_ID.key``.
    server_public : bytes
        The central's Z85 public key (its ``central.key``).
    compression : {"zstd", "zlib", "none"}
        Codec of the wire frames.
    max_batch_messages, max_batch_bytes : int
        Most envelopes (and bytes before compression) per wire frame.
    window : int
        Most messages in flight beyond the central's cumulative Ack.
    resend_after_s : float
        Go back and resend when no Ack moved forward for this long while messages are in
        flight; doubled after each resend without progress (at most 8×), reset by an Ack.
    rate_limit_bytes_per_s : float or None
        Most wire bytes per second this link sends (a metered link); None = unlimited.
    """

    def __init__(
        self,
        endpoint: str,
        outbox: Outbox,
        node_keys: KeyPair,
        server_public: bytes,
        *,
        compression: str = "zlib",
        max_batch_messages: int = 64,
        max_batch_bytes: int = 1 << 20,
        window: int = 512,
        resend_after_s: float = 1.0,
        rate_limit_bytes_per_s: float | None = None,
    ) -> None:
        if node_keys.secret is None:
            raise InvalidInputError(
                f"the node's key pair {node_keys.name!r} has no secret key: load its "
                "NAME.key_secret file"
            )
        if node_keys.name != outbox.node_id:
            raise InvalidInputError(
                f"the key pair is named {node_keys.name!r} but the outbox is node "
                f"{outbox.node_id!r}: the central takes the node id from the key's name"
            )
        for name, value in (
            ("max_batch_messages", max_batch_messages),
            ("max_batch_bytes", max_batch_bytes),
            ("window", window),
        ):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InvalidInputError(f"{name} must be a positive int, got {value!r}")
        if not resend_after_s > 0:
            raise InvalidInputError(f"resend_after_s must be > 0, got {resend_after_s!r}")
        self.endpoint = endpoint
        self.outbox = outbox
        self.node_id = outbox.node_id
        self.compression = check_codec(compression)
        self._keys = node_keys
        self._server_public = server_public
        self._max_batch = max_batch_messages
        self._max_batch_bytes = max_batch_bytes
        self._window = window
        self._resend_after_s = resend_after_s
        self._rate = rate_limit_bytes_per_s
        self._live: bytes | None = None
        self._live_seq = 0
        self._lock = threading.Lock()
        self._wake = _Wake()
        self._stop = threading.Event()
        self._connected = threading.Event()
        self._connected.set()
        self._thread: threading.Thread | None = None
        self._counts = dict.fromkeys(
            ("frames", "messages", "bytes", "resends", "acks", "bad_acks", "live", "replaced"),
            0,
        )
        self._clock_offset_s: float | None = None
        self._error: BaseException | None = None

    # -- the pipeline's side ------------------------------------------------------------

    def start(self) -> NodeLink:
        """Start the link's thread (connects in the background); returns self."""
        if self._thread is None:
            self._thread = threading.Thread(
                target=self._run, name=f"NodeLink-{self.node_id}", daemon=True
            )
            self._thread.start()
        return self

    def send(
        self, payload: Payload, sensor_time_s: float, *, wall_time_unix_ns: int | None = None
    ) -> int:
        """Queue one reliable-stream payload (stored in the outbox first); returns its seq."""
        seq = self.outbox.append(payload, sensor_time_s, wall_time_unix_ns=wall_time_unix_ns)
        self._wake.set()
        return seq

    def send_live(self, positions: pb.LivePositions, sensor_time_s: float) -> None:
        """Offer the newest live positions; replaces any not yet sent (latest-only)."""
        if not isinstance(positions, pb.LivePositions):
            raise InvalidInputError(
                f"send_live takes a LivePositions, got {type(positions).__name__}"
            )
        with self._lock:
            self._live_seq += 1
            data = encode_envelope(
                positions,
                node_id=self.node_id,
                boot_epoch=self.outbox.boot_epoch,
                seq=self._live_seq,
                sensor_time_s=sensor_time_s,
            )
            if self._live is not None:
                self._counts["replaced"] += 1
            self._live = data
        self._wake.set()

    def disconnect(self) -> None:
        """Take the link down (close the socket) until :meth:`connect`; the outbox keeps filling."""
        self._connected.clear()
        self._wake.set()

    def connect(self) -> None:
        """Bring the link back up after :meth:`disconnect`."""
        self._connected.set()
        self._wake.set()

    def wait_drained(self, timeout_s: float) -> bool:
        """Wait until the outbox is empty (everything acknowledged); False on timeout."""
        deadline = time.monotonic() + timeout_s
        while len(self.outbox) > 0:
            if self._error is not None:
                raise self._error
            if time.monotonic() > deadline:
                return False
            time.sleep(0.01)
        return True

    def stats(self) -> NodeLinkStats:
        """Counters since :meth:`start` (see :class:`NodeLinkStats`)."""
        ob = self.outbox.stats()
        c = self._counts
        return NodeLinkStats(
            c["frames"], c["messages"], c["bytes"], c["resends"], c["acks"], c["bad_acks"],
            c["live"], c["replaced"], ob.messages, ob.bytes, self._clock_offset_s,
        )  # fmt: skip

    def close(self) -> None:
        """Stop the thread and close the socket (the outbox stays open: the caller's)."""
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None

    def __enter__(self) -> NodeLink:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the link's thread --------------------------------------------------------------

    def _socket(self, ctx: object) -> object:
        import zmq

        assert isinstance(ctx, zmq.Context)
        sock = ctx.socket(zmq.DEALER)
        sock.setsockopt(zmq.LINGER, 0)
        sock.setsockopt(zmq.IMMEDIATE, 1)
        sock.setsockopt(zmq.SNDHWM, 64)
        sock.setsockopt(zmq.RECONNECT_IVL, 100)
        sock.setsockopt(zmq.RECONNECT_IVL_MAX, 1000)
        sock.setsockopt(zmq.HEARTBEAT_IVL, 1000)
        sock.setsockopt(zmq.HEARTBEAT_TIMEOUT, 3000)
        sock.curve_secretkey = self._keys.secret
        sock.curve_publickey = self._keys.public
        sock.curve_serverkey = self._server_public
        sock.connect(self.endpoint)
        return sock

    def _run(self) -> None:
        import zmq

        ctx = zmq.Context()
        sock: zmq.Socket | None = None
        cursor: tuple[int, int] | None = None  # last (epoch, seq) sent
        acked: dict[int, int] = {}
        last_progress = time.monotonic()
        backoff = 1.0  # resend timeout factor: doubles per resend without progress, max 8
        in_flight: deque[tuple[int, int]] = deque()
        tokens, t_tokens = 0.0, time.monotonic()
        try:
            while not self._stop.is_set():
                if not self._connected.is_set():
                    if sock is not None:
                        sock.close(linger=0)
                        sock = None
                    self._wake.wait(0.05)
                    self._wake.clear()
                    continue
                if sock is None:
                    sock = self._socket(ctx)  # type: ignore[assignment]
                    cursor, in_flight = None, deque()
                    last_progress = time.monotonic()
                    poller = zmq.Poller()
                    poller.register(sock, zmq.POLLIN)
                    poller.register(self._wake.r, zmq.POLLIN)
                assert sock is not None
                # 1. Wait for an Ack, a new message, or the resend / retry timer.
                if not self._wake.is_set():
                    poller.poll(20 if in_flight or len(self.outbox) else 200)
                while sock.poll(0, zmq.POLLIN):
                    data = sock.recv(zmq.NOBLOCK)
                    try:
                        ack = decode_ack(data)
                    except MessageError:
                        self._counts["bad_acks"] += 1
                        continue
                    if ack.node_id != self.node_id:
                        self._counts["bad_acks"] += 1
                        continue
                    self._counts["acks"] += 1
                    now_ns = time.time_ns()
                    offset = (now_ns - ack.central_time_unix_ns) / 1e9
                    prev = self._clock_offset_s
                    self._clock_offset_s = offset if prev is None else 0.9 * prev + 0.1 * offset
                    for a in ack.acked:
                        if a.seq > acked.get(a.boot_epoch, 0):
                            acked[a.boot_epoch] = a.seq
                            self.outbox.ack(a.boot_epoch, a.seq)
                            last_progress = time.monotonic()
                            backoff = 1.0
                    while in_flight and in_flight[0][1] <= acked.get(in_flight[0][0], 0):
                        in_flight.popleft()
                self._wake.clear()
                # 2. Resend when the Acks stalled (backing off: a slow central must not be
                #    flooded with copies of what it is still storing).
                if in_flight and time.monotonic() - last_progress > self._resend_after_s * backoff:
                    cursor, in_flight = None, deque()
                    self._counts["resends"] += 1
                    last_progress = time.monotonic()
                    backoff = min(8.0, backoff * 2)
                # 3. Live positions (latest-only; dropped if the pipe is full).
                with self._lock:
                    live, self._live = self._live, None
                if live is not None:
                    try:
                        sock.send(pack_frame([live], "none"), zmq.NOBLOCK)
                        self._counts["live"] += 1
                    except zmq.Again:  # not connected: keep it unless a newer one came
                        with self._lock:
                            if self._live is None:
                                self._live = live
                            else:
                                self._counts["replaced"] += 1
                # 4. The outbox, in order, within the window.
                while len(in_flight) < self._window:
                    room = min(self._max_batch, self._window - len(in_flight))
                    batch = self.outbox.unsent(cursor, room)
                    # Skip what is already acknowledged (the Ack can run ahead of the cursor).
                    batch = [m for m in batch if m.seq > acked.get(m.boot_epoch, 0)]
                    if not batch:
                        break
                    size, take = 0, list[OutboxMessage]()
                    for m in batch:
                        if take and size + len(m.data) > self._max_batch_bytes:
                            break
                        take.append(m)
                        size += len(m.data)
                    frame = pack_frame([m.data for m in take], self.compression)
                    if self._rate is not None:
                        now = time.monotonic()
                        tokens = min(self._rate, tokens + (now - t_tokens) * self._rate)
                        t_tokens = now
                        if tokens < len(frame) and tokens < self._rate:
                            break
                        tokens -= len(frame)
                    try:
                        sock.send(frame, zmq.NOBLOCK)
                    except zmq.Again:
                        break  # no connection (IMMEDIATE) or the pipe is full
                    if not in_flight:
                        last_progress = time.monotonic()
                    cursor = (take[-1].boot_epoch, take[-1].seq)
                    in_flight.extend((m.boot_epoch, m.seq) for m in take)
                    self._counts["frames"] += 1
                    self._counts["messages"] += len(take)
                    self._counts["bytes"] += len(frame)
        except Exception as exc:  # surfaced by wait_drained; the thread must not die silently
            self._error = exc
            raise
        finally:
            if sock is not None:
                sock.close(linger=0)
            ctx.term()
            self._wake.close()
