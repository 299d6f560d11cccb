"""``thermokit central serve``: the link's ROUTER → the store, plus the HTTP API.

One ingest loop (the main thread): receive checked envelopes for up to ``batch_wait_s``
(or ``batch_max`` of them), store them in one transaction, and only after the commit send
each node its cumulative Ack. When the database is unavailable the loop retries the same
batch (backing off up to 2 s) and sends no Ack; the nodes keep their messages and resend.
The HTTP API and the dashboard (uvicorn) run in a second thread; after each commit the
ingest loop publishes the batch's new events (and live positions at most every
``live_interval_s``, the node registry and health at most every second) to the open
dashboards (:class:`LiveHub`, Server-Sent Events). SIGTERM / SIGINT stop both cleanly.
"""

from __future__ import annotations

import logging
import secrets
import signal
import socket
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from thermokit._errors import InvalidInputError
from thermokit.apps.central._auth import Sessions, add_user, read_users
from thermokit.apps.central._dashboard_live import LiveHub
from thermokit.store import Store, StoreUnavailableError
from thermokit.transport import CentralLink, Incoming, LinkError, load_keypair, new_keypair

log = logging.getLogger("thermokit.central")


@dataclass
class CentralConfig:
    """What ``thermokit central serve`` runs.

    Attributes
    ----------
    db : str
        Store URL (``sqlite:///PATH`` or ``postgresql+psycopg://…``).
    bind : str
        The link's ZeroMQ address, ``tcp://HOST:PORT``.
    http : str or None
        ``HOST:PORT`` of the HTTP API; None = no HTTP.
    keys : path
        The central's folder: ``central.key`` / ``central.key_secret`` (created when
        missing), ``nodes/`` (the allow-list: one ``NODE_ID.key`` per node) and
        ``operators`` (the users file; when missing an ``operator`` with a random
        password is created and the password written to ``operator.password``).
    rate_limit_per_s : float or None
        Most envelopes per second per node.
    batch_max : int
        Most envelopes per transaction.
    batch_wait_s : float
        Longest wait to fill a transaction, seconds.
    ready_file : path or None
        Written once the service is serving (for supervisors and the load test).
    site : path or None
        The dashboard's site plan, a GeoJSON file (``docs/central.md``, "Dashboard").
    live_interval_s : float
        Shortest interval between two live-position / node-health pushes to dashboards.
    """

    db: str
    bind: str
    http: str | None = None
    keys: Path = Path("central-keys")
    rate_limit_per_s: float | None = 5000.0
    batch_max: int = 5000
    batch_wait_s: float = 0.005
    ready_file: Path | None = None
    site: Path | None = None
    live_interval_s: float = 0.1


def _http_socket(http: str) -> socket.socket:
    host, sep, port = http.rpartition(":")
    if not sep or not port.isdigit():
        raise InvalidInputError(f"--http must be HOST:PORT, e.g. 127.0.0.1:8080; got {http!r}")
    sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET)
    try:
        sock.bind((host.strip("[]") or "0.0.0.0", int(port)))
    except OSError as exc:
        sock.close()
        raise LinkError(
            f"cannot listen on {http}: {exc.strerror}; another central or program uses it: "
            "stop it or pass another --http address"
        ) from exc
    sock.listen(128)
    return sock


def prepare_keys(folder: Path) -> dict[str, Path]:
    """Create the central's key pair, allow-list folder and operators file when missing."""
    folder = Path(folder)
    made = {}
    if not (folder / "central.key_secret").exists():
        new_keypair("central", folder)
        made["keys"] = folder / "central.key"
    (folder / "nodes").mkdir(parents=True, exist_ok=True)
    users = folder / "operators"
    if not users.exists():
        password = secrets.token_urlsafe(12)
        add_user(users, "operator", password)
        pw_file = folder / "operator.password"
        pw_file.write_text(password + "\n", encoding="utf-8")
        pw_file.chmod(0o600)
        made["operator_password"] = pw_file
    return made


class CentralService:
    """The central unit: link, store and HTTP API (see the module docstring)."""

    def __init__(self, config: CentralConfig) -> None:
        self.config = config
        self.stop_event = threading.Event()
        self.counters = {"batches": 0, "stored": 0, "duplicates": 0, "db_retries": 0}
        self.store: Store | None = None
        self.link: CentralLink | None = None
        self._http_server: Any = None
        self._http_thread: threading.Thread | None = None
        self.hub = LiveHub()
        self._site: dict[str, Any] | None = None
        self._pushed_event_id = 0  # the newest event id the dashboards have been sent
        self._live_due = False  # live positions changed since the last push
        self._live_pushed = 0.0
        self._nodes_due = False  # the node registry / health changed since the last push
        self._nodes_pushed = 0.0

    def status(self) -> dict[str, Any]:
        """Counters of the ingest loop and the link (for ``GET /api/status``)."""
        out: dict[str, Any] = dict(self.counters)
        out.update(dashboards=self.hub.subscribers, live_messages=self.hub.published)
        if self.link is not None:
            st = self.link.stats
            out.update(
                frames=st.frames, envelopes=st.envelopes, acks_sent=st.acks_sent,
                rejected=dict(st.rejected), rejected_by_node=dict(st.rejected_by_node),
            )  # fmt: skip
        return out

    def _open_store(self) -> Store:
        delay = 0.2
        while True:
            try:
                return Store(self.config.db)
            except StoreUnavailableError as exc:
                if self.stop_event.is_set():
                    raise
                log.warning("%s (retrying)", exc)
                self.stop_event.wait(delay)
                delay = min(2.0, delay * 2)

    def start(self) -> None:
        """Open the store, bind the link and the HTTP port (errors raise here, before serving)."""
        cfg = self.config
        prepare_keys(cfg.keys)
        if cfg.site is not None:
            from thermokit.apps.central._dashboard import load_site_plan

            self._site = load_site_plan(cfg.site)
        http_sock = _http_socket(cfg.http) if cfg.http else None
        try:
            self.store = self._open_store()
            self.link = CentralLink(
                cfg.bind, load_keypair(cfg.keys / "central.key_secret"), cfg.keys / "nodes",
                rate_limit_per_s=cfg.rate_limit_per_s,
            )  # fmt: skip
        except BaseException:
            if http_sock is not None:
                http_sock.close()
            raise
        self._pushed_event_id = self.store.max_event_id()
        if http_sock is not None:
            self._start_http(http_sock)

    def _start_http(self, sock: socket.socket) -> None:
        import uvicorn

        from thermokit.apps.central._http import make_app

        assert self.store is not None
        sessions = Sessions(read_users(self.config.keys / "operators"))
        app = make_app(self.store, sessions, self.status, hub=self.hub, site=self._site)
        # Open SSE streams end when the hub closes; the grace period bounds the rest.
        config = uvicorn.Config(
            app, log_level="warning", lifespan="off", timeout_graceful_shutdown=3
        )
        server = uvicorn.Server(config)
        self._http_server = server
        self._http_thread = threading.Thread(
            target=server.run, kwargs={"sockets": [sock]}, name="central-http", daemon=True
        )
        self._http_thread.start()

    def _store_batch(self, batch: list[Incoming]) -> None:
        assert self.store is not None and self.link is not None
        delay = 0.05
        while True:
            try:
                t0 = time.perf_counter()
                result = self.store.ingest(batch)
                took = time.perf_counter() - t0
                if took > 0.5:
                    log.warning(
                        "storing %d envelopes took %.1f s (%d new)", len(batch), took, result.stored
                    )
                break
            except StoreUnavailableError as exc:
                self.counters["db_retries"] += 1
                log.warning("%s", exc)
                if self.stop_event.wait(delay):
                    return  # stopping: nothing of this batch was acknowledged
                delay = min(2.0, delay * 2)
        for node, acks in result.acks.items():
            self.link.send_ack(node, acks)
        self.counters["batches"] += 1
        self.counters["stored"] += result.stored
        self.counters["duplicates"] += result.duplicates
        if result.events:
            self._push_events()
        if self.hub.active:
            self._live_due = self._live_due or result.live > 0
            self._nodes_due = True  # last seen, at least
        self._push_live()

    def _push_events(self) -> None:
        """Send the events this commit stored to the open dashboards (one query)."""
        assert self.store is not None
        try:
            if not self.hub.active:  # nobody listens: only move the cursor (an index lookup)
                self._pushed_event_id = self.store.max_event_id()
                return
            rows = self.store.event_page(after_id=self._pushed_event_id, limit=500)
        except StoreUnavailableError as exc:  # stored and acknowledged; dashboards reload
            log.warning("cannot read the new events for the dashboards: %s", exc)
            self.hub.publish("resync", {"reason": "store unavailable"})
            return
        if len(rows) == 500:  # a backlog: the dashboards reload their list instead
            self.hub.publish("resync", {"reason": "backlog"})
        else:
            for row in reversed(rows):  # oldest first
                self.hub.publish("event", row)
        if rows:
            self._pushed_event_id = rows[0]["id"]

    def _push_live(self) -> None:
        """Live positions (at most every ``live_interval_s``) and node health (every 1 s)."""
        assert self.store is not None
        now = time.monotonic()
        live = self._live_due and now - self._live_pushed >= self.config.live_interval_s
        nodes = self._nodes_due and now - self._nodes_pushed >= 1.0
        if not (live or nodes):
            return
        try:
            if live:
                self._live_due, self._live_pushed = False, now
                self.hub.publish("live", self.store.live_positions())
            if nodes:
                self._nodes_due, self._nodes_pushed = False, now
                self.hub.publish("nodes", self.store.nodes())
        except StoreUnavailableError as exc:
            log.warning("cannot read live positions / nodes for the dashboards: %s", exc)

    def serve(self) -> None:
        """Run the ingest loop until :attr:`stop_event` is set."""
        assert self.link is not None
        cfg = self.config
        while not self.stop_event.is_set():
            # Frames hold up to ~64 envelopes: take a few frames per call, so that a backlog
            # (resends after an outage) becomes several bounded transactions, not one huge one.
            batch = self.link.receive(50, max_frames=16)
            if not batch:
                self._push_live()  # a throttled push still due
                continue
            deadline = time.monotonic() + cfg.batch_wait_s
            while len(batch) < cfg.batch_max:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                more = self.link.receive(max(0, int(left * 1000)), max_frames=16)
                if not more:
                    break
                batch.extend(more)
            self._store_batch(batch)

    def close(self) -> None:
        """Stop the HTTP server, close the link and the store."""
        self.hub.close()
        if self._http_server is not None:
            self._http_server.should_exit = True
            if self._http_thread is not None:
                self._http_thread.join(timeout=5)
        if self.link is not None:
            self.link.close()
        if self.store is not None:
            self.store.close()

    def run(self, *, handle_signals: bool = True, ready: Any = None) -> None:
        """Start, serve until SIGTERM / SIGINT (or :attr:`stop_event`), close."""
        if handle_signals and threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                signal.signal(sig, lambda *_: self.stop_event.set())
        try:
            self.start()
            if ready is not None:
                ready(self)
            if self.config.ready_file is not None:
                Path(self.config.ready_file).write_text("ready\n", encoding="utf-8")
            self.serve()
        finally:
            self.close()


def serve_json(config_json: str) -> None:
    """Run a service from a JSON :class:`CentralConfig` (the load test's child process).

    The child imports only the service, not the whole command line, so that a restart
    after a SIGKILL takes as little time as the service needs.
    """
    import json

    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(levelname)s %(message)s")
    raw = json.loads(config_json)
    raw["keys"] = Path(raw["keys"])
    for key in ("ready_file", "site"):
        if raw.get(key):
            raw[key] = Path(raw[key])
    service = CentralService(CentralConfig(**raw))
    service.run()
    log.warning("central stopped: %s", json.dumps(service.counters))
