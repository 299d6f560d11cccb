"""The central's end of the link: a CurveZMQ ROUTER behind a ZAP allow-list.

:class:`CentralLink` binds one ROUTER socket as a CURVE server. A
``zmq.auth.thread.ThreadAuthenticator`` on the same context, started before the bind,
accepts only the public keys in the allow-list folder and hands each connection the node
id of its key (the file name) as the ZAP ``User-Id``. Every envelope is then checked
against that identity: a message whose ``node_id`` differs is rejected and counted, as is
every frame the decoder refuses, and every frame beyond the node's rate limit (the node
resends it later: it was not acknowledged). The link does not store anything; the caller
stores what :meth:`CentralLink.receive` returns, and only after its transaction committed
calls :meth:`CentralLink.send_ack`.
"""

from __future__ import annotations

import os
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from thermokit._errors import ThermokitError
from thermokit.transport._codec import MAX_MESSAGE_BYTES, decode_envelope, encode_ack
from thermokit.transport._errors import MessageError
from thermokit.transport._keys import KeyPair, load_allow_list
from thermokit.transport._link_wire import MAX_FRAME_BYTES, unpack_frame
from thermokit.transport._pb import node_pb2 as pb


class LinkError(ThermokitError):
    """The link cannot be set up (address in use, bad address, missing keys)."""


@dataclass(frozen=True)
class Incoming:
    """One checked envelope from an authenticated node.

    Attributes
    ----------
    node_id : str
        The identity the handshake proved (equal to ``envelope.node_id``).
    envelope : Envelope
        The decoded, checked message.
    nbytes : int
        Its encoded size, bytes.
    received_unix_ns : int
        The central's wall clock when its frame arrived.
    """

    node_id: str
    envelope: pb.Envelope
    nbytes: int
    received_unix_ns: int


@dataclass
class CentralLinkStats:
    """Counters since the link was bound.

    ``rejected`` counts refused frames or envelopes by reason: the decoder's reasons
    (``too_large``, ``malformed``, ``schema_version``, ``no_payload``, ``invalid``),
    ``identity`` (``node_id`` differs from the handshake's), ``no_identity`` (no
    ``User-Id``: cannot happen behind the authenticator) and ``rate_limited``.
    """

    frames: int = 0
    envelopes: int = 0
    bytes: int = 0
    rejected: Counter[str] = field(default_factory=Counter)
    rejected_by_node: Counter[str] = field(default_factory=Counter)
    acks_sent: int = 0


class _RateLimit:
    """Token bucket of envelopes per second for one node."""

    def __init__(self, rate: float, burst: float) -> None:
        self.rate, self.burst = rate, burst
        self.tokens, self.t = burst, time.monotonic()

    def take(self, n: int) -> bool:
        now = time.monotonic()
        self.tokens = min(self.burst, self.tokens + (now - self.t) * self.rate)
        self.t = now
        if self.tokens >= n:
            self.tokens -= n
            return True
        return False


def _authenticator_class() -> type:
    from zmq.auth.thread import ThreadAuthenticator

    class NodeAuthenticator(ThreadAuthenticator):
        """ZAP handler whose User-Id is the node id of the client's key."""

        key_to_node: dict[bytes, str] = {}  # noqa: RUF012 - replaced per instance

        def curve_user_id(self, client_public_key: bytes) -> str:
            from zmq.utils import z85

            return self.key_to_node.get(z85.encode(client_public_key), "")

    return NodeAuthenticator


class CentralLink:
    """The central's ROUTER: authenticated, checked, rate-limited envelopes in; Acks out.

    Parameters
    ----------
    bind : str
        ZeroMQ address to bind, ``tcp://HOST:PORT``.
    server_keys : KeyPair
        The central's key pair, with its secret key.
    allow_list : path
        Folder of ``NODE_ID.key`` public keys of the nodes allowed to connect.
    rate_limit_per_s : float or None
        Most envelopes per second and node (token bucket, ``burst`` deep); None = no limit.
    burst : float
        Bucket depth, envelopes.
    max_frame_bytes : int
        Largest decompressed wire frame.

    Raises
    ------
    LinkError
        The address is in use (another central?) or cannot be bound.
    ThermokitIOError
        The allow-list folder is missing or a key file is unreadable (from
        :func:`load_allow_list`).
    """

    def __init__(
        self,
        bind: str,
        server_keys: KeyPair,
        allow_list: str | os.PathLike[str],
        *,
        rate_limit_per_s: float | None = None,
        burst: float = 2000.0,
        max_frame_bytes: int = MAX_FRAME_BYTES,
    ) -> None:
        import zmq

        if server_keys.secret is None:
            raise LinkError(
                f"the central's key pair {server_keys.name!r} has no secret key: pass its "
                "NAME.key_secret file"
            )
        self.allow_list = Path(allow_list)
        self._key_to_node = load_allow_list(self.allow_list)
        self.stats = CentralLinkStats()
        self._rate_limit_per_s = rate_limit_per_s
        self._burst = burst
        self._buckets: dict[str, _RateLimit] = {}
        self._max_frame_bytes = max_frame_bytes
        self._routes: dict[str, bytes] = {}
        self._ctx = zmq.Context()
        self._auth: Any = _authenticator_class()(self._ctx)
        self._auth.key_to_node = self._key_to_node
        self._auth.start()  # before bind: no connection is ever accepted unauthenticated
        self._auth.configure_curve(domain="*", location=str(self.allow_list))
        sock = self._ctx.socket(zmq.ROUTER)
        sock.setsockopt(zmq.LINGER, 0)
        sock.setsockopt(zmq.ROUTER_MANDATORY, 0)
        sock.setsockopt(zmq.RCVHWM, 10_000)
        sock.setsockopt(zmq.HEARTBEAT_IVL, 1000)
        sock.setsockopt(zmq.HEARTBEAT_TIMEOUT, 3000)
        sock.curve_server = True
        sock.curve_secretkey = server_keys.secret
        sock.curve_publickey = server_keys.public
        try:
            sock.bind(bind)
        except zmq.ZMQError as exc:
            sock.close(linger=0)
            self._auth.stop()
            self._ctx.term()
            if exc.errno == zmq.EADDRINUSE:
                raise LinkError(
                    f"{bind} is in use: another central (or another program) listens there; "
                    "stop it or pass another --bind address"
                ) from exc
            raise LinkError(f"cannot bind {bind}: {exc}; give --bind tcp://HOST:PORT") from exc
        self._sock = sock
        self.bind = bind
        self.endpoint = sock.getsockopt_string(zmq.LAST_ENDPOINT)

    def reload_allow_list(self) -> int:
        """Re-read the allow-list folder (keys added or removed); returns the number of nodes."""
        self._key_to_node = load_allow_list(self.allow_list)
        self._auth.key_to_node = self._key_to_node
        self._auth.configure_curve(domain="*", location=str(self.allow_list))
        return len(self._key_to_node)

    def _reject(self, node_id: str, reason: str) -> None:
        self.stats.rejected[reason] += 1
        self.stats.rejected_by_node[node_id or "?"] += 1

    def receive(self, timeout_ms: int, max_frames: int = 1000) -> list[Incoming]:
        """Wait up to ``timeout_ms``; the checked envelopes of up to ``max_frames`` frames."""
        import zmq

        out: list[Incoming] = []
        if not self._sock.poll(timeout_ms, zmq.POLLIN):
            return out
        for _ in range(max_frames):
            try:
                parts = self._sock.recv_multipart(zmq.NOBLOCK, copy=False)
            except zmq.Again:
                break
            now = time.time_ns()
            self.stats.frames += 1
            if len(parts) != 2:
                self._reject("", "malformed")
                continue
            route, frame = parts
            node_id = str(frame.get("User-Id") or "")
            if not node_id:
                self._reject("", "no_identity")
                continue
            data = frame.bytes
            self.stats.bytes += len(data)
            try:
                records = unpack_frame(data, max_frame_bytes=self._max_frame_bytes)
            except MessageError as exc:
                self._reject(node_id, exc.reason)
                continue
            if self._rate_limit_per_s is not None:
                bucket = self._buckets.get(node_id)
                if bucket is None:
                    bucket = self._buckets[node_id] = _RateLimit(
                        self._rate_limit_per_s, self._burst
                    )
                if not bucket.take(len(records)):
                    self._reject(node_id, "rate_limited")
                    continue
            self._routes[node_id] = route.bytes
            for rec in records:
                try:
                    env = decode_envelope(rec, max_bytes=MAX_MESSAGE_BYTES)
                except MessageError as exc:
                    self._reject(node_id, exc.reason)
                    continue
                if env.node_id != node_id:
                    self._reject(node_id, "identity")
                    continue
                self.stats.envelopes += 1
                out.append(Incoming(node_id, env, len(rec), now))
        return out

    def send_ack(self, node_id: str, acked: dict[int, int]) -> bool:
        """Send a cumulative Ack to a node's newest connection; False if it has none."""
        import zmq

        route = self._routes.get(node_id)
        if route is None or not acked:
            return False
        try:
            self._sock.send_multipart([route, encode_ack(node_id, acked)], zmq.NOBLOCK)
        except zmq.ZMQError:
            return False
        self.stats.acks_sent += 1
        return True

    def close(self) -> None:
        """Close the socket, stop the authenticator, terminate the context."""
        if getattr(self, "_sock", None) is not None:
            self._sock.close(linger=0)
            self._sock = None  # type: ignore[assignment]
            self._auth.stop()
            self._ctx.term()

    def __enter__(self) -> CentralLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
