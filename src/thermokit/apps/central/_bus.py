"""Past one machine: node gateways → NATS JetStream → N stateless ingest workers → the store.

One central (``central serve``) receives, stores and acknowledges in one process. When that
is not enough, the same work is split (``docs/central-scaleout.md``):

- a **gateway** (``thermokit central gateway``) holds the node link — the same CurveZMQ
  ROUTER, allow-list and node protocol as ``central serve``, so nodes do not change — and
  publishes every checked envelope to the JetStream stream :data:`STREAM` (subject
  ``thermokit.node.<node_id>``, or ``thermokit.live.<node_id>`` for live positions) with the
  message id ``node_id:boot_epoch:seq`` (JetStream drops a republished id within its
  duplicate window). Only after the stream's acknowledgement — the message is on a quorum
  of the servers' disks — does the gateway acknowledge the node, cumulatively; its ack
  bookkeeping is kept in the JetStream key-value bucket :data:`ACK_BUCKET`, so a restarted
  (or another) gateway acknowledges where the last one stopped.
- N **ingest workers** (``thermokit central worker``) share one durable pull consumer
  (:data:`CONSUMER`, a work queue: each message goes to one worker), write batches to the
  store (PostgreSQL for several workers) in one transaction and acknowledge the messages
  to JetStream only after the commit. A worker that dies leaves its messages unacknowledged;
  JetStream delivers them again (to another worker) after ``ack_wait``. The store's
  identity constraints (``ON CONFLICT DO NOTHING`` on ``(node_id, boot_epoch, seq)``) keep
  each message once however often it is delivered.

A malformed or foreign message on the stream (not an envelope, or its ``node_id`` differs
from the gateway's header) is terminated (never redelivered) and counted.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import signal
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from thermokit._errors import InvalidInputError, ThermokitError
from thermokit.apps.central._service import prepare_keys
from thermokit.store import Store, StoreUnavailableError
from thermokit.transport import (
    AckBook,
    CentralLink,
    Incoming,
    MessageError,
    decode_envelope,
    load_keypair,
)

log = logging.getLogger("thermokit.central.bus")

#: The JetStream stream between gateways and workers.
STREAM = "THERMOKIT"
#: Subjects: reliable messages per node, live positions per node.
NODE_SUBJECT = "thermokit.node"
LIVE_SUBJECT = "thermokit.live"
#: The ingest workers' shared durable pull consumer.
CONSUMER = "ingest"
#: Key-value bucket of the gateways' cumulative acks (key ``NODE.EPOCH``).
ACK_BUCKET = "thermokit_acks"
#: Headers the gateway sets.
NODE_HEADER = "Thermokit-Node"
RECEIVED_HEADER = "Thermokit-Received-Ns"


class BusError(ThermokitError):
    """The JetStream bus cannot be used (no server answers, the stream cannot be made)."""


def parse_servers(servers: str | list[str]) -> list[str]:
    """``nats://h1:4222,nats://h2:4222`` (or a list) → a checked list of server URLs."""
    items = servers.split(",") if isinstance(servers, str) else list(servers)
    urls = [s.strip() for s in items if s.strip()]
    if not urls:
        raise InvalidInputError("--nats needs at least one server URL, e.g. nats://127.0.0.1:4222")
    for u in urls:
        if not (u.startswith("nats://") or u.startswith("tls://")):
            raise InvalidInputError(
                f"NATS server URL {u!r} must start with nats:// or tls:// "
                "(e.g. nats://127.0.0.1:4222; several comma-separated)"
            )
    return urls


def _check_replicas(replicas: int) -> int:
    if isinstance(replicas, bool) or not isinstance(replicas, int) or not 1 <= replicas <= 5:
        raise InvalidInputError(
            f"--replicas must be 1 … 5 (JetStream's limit; 3 for a 3-server cluster), got "
            f"{replicas!r}"
        )
    return replicas


async def connect(servers: list[str], name: str, timeout_s: float = 10.0) -> Any:
    """A NATS connection that reconnects forever (to any of ``servers``)."""
    import nats

    async def _error(exc: Exception) -> None:
        log.warning("%s: NATS: %s", name, exc)

    try:
        return await nats.connect(
            servers=servers,
            name=name,
            connect_timeout=2,
            allow_reconnect=True,
            max_reconnect_attempts=-1,
            reconnect_time_wait=0.25,
            error_cb=_error,
        )
    except Exception as exc:  # nats raises its own errors and OSError
        raise BusError(
            f"no NATS server answers at {', '.join(servers)} ({exc}): start nats-server with "
            "JetStream (nats-server -js, or the cluster in docs/central-scaleout.md)"
        ) from exc


async def ensure_bus(js: Any, replicas: int, timeout_s: float = 30.0) -> Any:
    """Create (or update) the stream and the ack bucket; returns the bucket.

    Retries until ``timeout_s``: a cluster that has just started needs a few seconds to
    elect its JetStream meta leader.
    """
    from nats.js import api
    from nats.js.errors import BadRequestError

    config = api.StreamConfig(
        name=STREAM,
        subjects=[f"{NODE_SUBJECT}.>", f"{LIVE_SUBJECT}.>"],
        retention=api.RetentionPolicy.WORK_QUEUE,
        storage=api.StorageType.FILE,
        num_replicas=replicas,
        duplicate_window=120.0,
        max_msg_size=1 << 22,
    )
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            try:
                await js.add_stream(config)
            except BadRequestError:  # exists with another configuration
                await js.update_stream(config)
            try:
                return await js.key_value(ACK_BUCKET)
            except Exception:
                return await js.create_key_value(
                    bucket=ACK_BUCKET, history=1, replicas=replicas,
                    storage=api.StorageType.FILE,
                )  # fmt: skip
        except Exception as exc:
            if time.monotonic() > deadline:
                raise BusError(
                    f"cannot create the JetStream stream {STREAM} ({replicas} replicas): "
                    f"{exc}; is JetStream on (nats-server -js) and are there at least "
                    f"{replicas} servers in the cluster?"
                ) from exc
            await asyncio.sleep(0.5)


def _stop_on_signals(loop: asyncio.AbstractEventLoop, stop: asyncio.Event) -> None:
    for sig in (signal.SIGTERM, signal.SIGINT):
        with contextlib.suppress(RuntimeError, ValueError, NotImplementedError):
            loop.add_signal_handler(sig, stop.set)  # refused outside the main thread


class _AsyncService:
    """An asyncio main loop run by :meth:`run`, stopped by SIGTERM / SIGINT or :meth:`stop`."""

    _stop: asyncio.Event | None = None
    _loop: asyncio.AbstractEventLoop | None = None

    def stop(self) -> None:
        """Ask the running service to stop (thread-safe)."""
        if self._stop is not None and self._loop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)

    def run(self) -> None:
        """Serve until stopped; closes everything on the way out."""
        asyncio.run(self._main())

    def _begin(self) -> asyncio.AbstractEventLoop:
        """In :meth:`_main`: the loop, the stop event and the signal handlers."""
        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        _stop_on_signals(self._loop, self._stop)
        return self._loop

    async def _main(self) -> None:  # pragma: no cover - overridden
        raise NotImplementedError


@dataclass
class GatewayConfig:
    """What ``thermokit central gateway`` runs.

    Attributes
    ----------
    bind : the node link's ZeroMQ address ``tcp://HOST:PORT``
    nats : NATS server URLs (any of the cluster's)
    keys : the central key folder (as for ``central serve``: ``central.key_secret``,
        ``nodes/`` allow-list)
    replicas : JetStream replicas of the stream and the ack bucket (3 in a 3-server cluster)
    rate_limit_per_s : most envelopes per second per node (None = no limit)
    publish_timeout_s : how long one publish waits for the stream's acknowledgement
    ready_file : written once the gateway is serving
    """

    bind: str
    nats: list[str]
    keys: Path = Path("central-keys")
    replicas: int = 1
    rate_limit_per_s: float | None = None
    publish_timeout_s: float = 2.0
    ready_file: Path | None = None


class Gateway(_AsyncService):
    """Node link → JetStream (module docstring). :meth:`run` blocks until SIGTERM / SIGINT."""

    def __init__(self, config: GatewayConfig) -> None:
        _check_replicas(config.replicas)
        config.nats = parse_servers(config.nats)
        self.config = config
        self.counters: dict[str, int] = dict.fromkeys(
            ("received", "published", "duplicates", "publish_retries", "live", "live_failed",
             "acks_sent", "kv_failures"), 0,
        )  # fmt: skip
        self.book = AckBook()

    async def _main(self) -> None:
        cfg = self.config
        loop = self._begin()
        assert self._stop is not None
        prepare_keys(cfg.keys)
        link_thread = ThreadPoolExecutor(1, thread_name_prefix="gateway-link")  # owns the socket
        link = await loop.run_in_executor(
            link_thread,
            lambda: CentralLink(
                cfg.bind, load_keypair(cfg.keys / "central.key_secret"), cfg.keys / "nodes",
                rate_limit_per_s=cfg.rate_limit_per_s,
            ),
        )  # fmt: skip
        nc = None
        try:
            nc = await connect(cfg.nats, "thermokit-gateway")
            js = nc.jetstream()
            kv = await ensure_bus(js, cfg.replicas)
            await self._load_acks(kv)
            if cfg.ready_file is not None:
                Path(cfg.ready_file).write_text("ready\n", encoding="utf-8")
            log.warning("gateway on %s → JetStream %s", cfg.bind, ", ".join(cfg.nats))
            while not self._stop.is_set():
                batch = await loop.run_in_executor(link_thread, lambda: link.receive(50, 16))
                if batch:
                    await self._forward(batch, js, kv, link, link_thread)
        finally:
            await loop.run_in_executor(link_thread, link.close)
            link_thread.shutdown(wait=True)
            if nc is not None:
                await nc.close()
            log.warning("gateway stopped: %s", self.counters)

    async def _load_acks(self, kv: Any) -> None:
        from nats.js.errors import NoKeysError

        try:
            keys = await kv.keys()
        except NoKeysError:
            return
        for key in keys:
            node, _, epoch = key.rpartition(".")
            entry = await kv.get(key)
            self.book.set_contiguous(node, int(epoch), int(entry.value or b"0"))

    async def _publish(self, js: Any, inc: Incoming) -> Any:
        env = inc.envelope
        live = env.WhichOneof("payload") == "live_positions"
        subject = f"{LIVE_SUBJECT if live else NODE_SUBJECT}.{inc.node_id}"
        headers = {NODE_HEADER: inc.node_id, RECEIVED_HEADER: str(inc.received_unix_ns)}
        if not live:  # live positions are numbered by a counter of their own: no dedup
            headers["Nats-Msg-Id"] = f"{inc.node_id}:{env.boot_epoch}:{env.seq}"
        return await js.publish(
            subject, env.SerializeToString(), timeout=self.config.publish_timeout_s,
            stream=STREAM, headers=headers,
        )  # fmt: skip

    async def _forward(
        self, batch: list[Incoming], js: Any, kv: Any, link: CentralLink, link_thread: Any
    ) -> None:
        assert self._stop is not None
        self.counters["received"] += len(batch)
        touched: dict[str, set[int]] = {}
        pending: list[Incoming] = []
        live: list[Incoming] = []
        for inc in batch:
            env = inc.envelope
            if env.WhichOneof("payload") == "live_positions":
                live.append(inc)
                continue
            touched.setdefault(inc.node_id, set()).add(env.boot_epoch)
            if self.book.is_new(inc.node_id, env.boot_epoch, env.seq):
                pending.append(inc)
            else:
                self.counters["duplicates"] += 1
        if live:  # latest-only: one try each, a failure is only counted
            done = await asyncio.gather(
                *(self._publish(js, i) for i in live), return_exceptions=True
            )
            self.counters["live"] += len(live)
            self.counters["live_failed"] += sum(isinstance(r, BaseException) for r in done)
        delay = 0.1
        while pending:
            results = await asyncio.gather(
                *(self._publish(js, i) for i in pending), return_exceptions=True
            )
            failed = []
            for inc, res in zip(pending, results, strict=True):
                if isinstance(res, BaseException):
                    failed.append(inc)
                    continue
                env = inc.envelope
                self.book.mark_stored(inc.node_id, env.boot_epoch, [env.seq])
                if env.WhichOneof("payload") == "data_lost":
                    dl = env.data_lost
                    self.book.mark_lost(
                        inc.node_id, dl.boot_epoch, [(r.first, r.last) for r in dl.seq_ranges]
                    )
                    touched.setdefault(inc.node_id, set()).add(dl.boot_epoch)
                self.counters["published"] += 1
            if failed:
                self.counters["publish_retries"] += len(failed)
                log.warning("%d publishes not acknowledged by JetStream: retrying", len(failed))
                if self._stop.is_set():
                    break  # unacknowledged to the node: it resends to the next gateway
                await asyncio.sleep(delay)
                delay = min(2.0, delay * 2)
            pending = failed
        for node, epochs in touched.items():
            acks = self.book.acks(node, epochs)
            for epoch, seq in acks.items():
                try:
                    await kv.put(f"{node}.{epoch}", str(seq).encode())
                except Exception as exc:  # the acks still hold: the store deduplicates
                    self.counters["kv_failures"] += 1
                    log.warning("ack bucket: %s", exc)
            if acks:
                sent = await asyncio.get_running_loop().run_in_executor(
                    link_thread, link.send_ack, node, acks
                )
                self.counters["acks_sent"] += int(bool(sent))


@dataclass
class WorkerConfig:
    """What ``thermokit central worker`` runs.

    Attributes
    ----------
    nats : NATS server URLs
    db : the store URL (PostgreSQL when several workers share it)
    replicas : the stream's replicas (the worker creates the stream when it is first)
    batch : most messages per fetch (and per transaction)
    ack_wait_s : JetStream redelivers a message not acknowledged within this time
    name : a label for logs
    ready_file : written once the worker is consuming
    """

    nats: list[str]
    db: str
    replicas: int = 1
    batch: int = 256
    ack_wait_s: float = 10.0
    name: str = "ingest"
    ready_file: Path | None = None


class IngestWorker(_AsyncService):
    """JetStream → the store (module docstring). :meth:`run` blocks until SIGTERM / SIGINT."""

    def __init__(self, config: WorkerConfig) -> None:
        _check_replicas(config.replicas)
        config.nats = parse_servers(config.nats)
        if isinstance(config.batch, bool) or not isinstance(config.batch, int) or config.batch < 1:
            raise InvalidInputError(f"--batch must be an int >= 1, got {config.batch!r}")
        if not config.ack_wait_s > 0:
            raise InvalidInputError(f"--ack-wait must be > 0 seconds, got {config.ack_wait_s!r}")
        self.config = config
        self.counters: dict[str, int] = dict.fromkeys(
            ("fetched", "stored", "rejected", "db_retries", "fetch_errors", "batches"), 0
        )

    async def _open_store(self) -> Store:
        assert self._stop is not None
        delay = 0.2
        while True:
            try:
                return Store(self.config.db, track_acks=False)
            except StoreUnavailableError as exc:  # down, or another worker is migrating
                if self._stop.is_set():
                    raise
                log.warning("%s: %s (retrying)", self.config.name, exc)
                await asyncio.sleep(delay)
                delay = min(2.0, delay * 2)

    def _decode(self, msg: Any) -> Incoming | None:
        headers = msg.headers or {}
        node = headers.get(NODE_HEADER)
        try:
            env = decode_envelope(msg.data)
        except MessageError as exc:
            log.warning("%s: rejected a message on %s: %s", self.config.name, msg.subject, exc)
            return None
        if node is None or env.node_id != node:
            log.warning(
                "%s: rejected a message on %s: node_id %r, gateway header %r",
                self.config.name, msg.subject, env.node_id, node,
            )  # fmt: skip
            return None
        try:
            received = int(headers.get(RECEIVED_HEADER, "0"))
        except ValueError:
            received = 0
        return Incoming(node, env, len(msg.data), received or time.time_ns())

    async def _main(self) -> None:
        from nats.errors import TimeoutError as NatsTimeout
        from nats.js import api

        cfg = self.config
        self._begin()
        assert self._stop is not None
        store = await self._open_store()
        nc = None
        try:
            nc = await connect(cfg.nats, f"thermokit-{cfg.name}")
            js = nc.jetstream()
            await ensure_bus(js, cfg.replicas)
            consumer = api.ConsumerConfig(
                durable_name=CONSUMER, ack_policy=api.AckPolicy.EXPLICIT,
                ack_wait=cfg.ack_wait_s, max_ack_pending=50_000, max_deliver=-1,
            )  # fmt: skip
            psub = await js.pull_subscribe("thermokit.>", durable=CONSUMER, stream=STREAM,
                                           config=consumer)  # fmt: skip
            if cfg.ready_file is not None:
                Path(cfg.ready_file).write_text("ready\n", encoding="utf-8")
            while not self._stop.is_set():
                try:
                    msgs = await psub.fetch(cfg.batch, timeout=0.5)
                except NatsTimeout:
                    continue
                except Exception as exc:  # a server went away: the client reconnects
                    self.counters["fetch_errors"] += 1
                    log.warning("%s: fetch: %s", cfg.name, exc)
                    await asyncio.sleep(0.2)
                    continue
                await self._store(store, msgs)
        finally:
            store.close()
            if nc is not None:
                await nc.close()
            log.warning("%s stopped: %s", cfg.name, self.counters)

    async def _store(self, store: Store, msgs: list[Any]) -> None:
        assert self._stop is not None
        self.counters["fetched"] += len(msgs)
        good: list[Any] = []
        batch: list[Incoming] = []
        for m in msgs:
            inc = self._decode(m)
            if inc is None:
                self.counters["rejected"] += 1
                try:
                    await m.term()  # never deliver it again
                except Exception as exc:
                    log.warning("%s: term: %s", self.config.name, exc)
                continue
            good.append(m)
            batch.append(inc)
        delay = 0.05
        while batch:
            try:
                result = store.ingest(batch)
                break
            except StoreUnavailableError as exc:
                self.counters["db_retries"] += 1
                log.warning("%s: %s", self.config.name, exc)
                if self._stop.is_set():
                    return  # not acknowledged: JetStream delivers them again
                for m in good:  # still working on them: do not redeliver yet
                    with contextlib.suppress(Exception):
                        await m.in_progress()
                await asyncio.sleep(delay)
                delay = min(2.0, delay * 2)
        else:
            return
        self.counters["stored"] += result.stored
        self.counters["batches"] += 1
        for m in good:
            try:
                await m.ack()
            except Exception as exc:  # redelivered later; the store keeps it once
                log.warning("%s: ack: %s", self.config.name, exc)


def run_json(kind: str, config_json: str) -> None:
    """Run a gateway or a worker from a JSON config (child processes of tests and benchmarks).

    Imports only the bus, not the whole command line, so that a child is up quickly.
    """
    import json

    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(levelname)s %(message)s")
    raw = json.loads(config_json)
    if raw.get("ready_file"):
        raw["ready_file"] = Path(raw["ready_file"])
    if kind == "gateway":
        raw["keys"] = Path(raw["keys"])
        Gateway(GatewayConfig(**raw)).run()
    elif kind == "worker":
        IngestWorker(WorkerConfig(**raw)).run()
    else:
        raise InvalidInputError(f"kind must be 'gateway' or 'worker', got {kind!r}")
