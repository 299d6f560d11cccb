"""The central store: ingest in batched transactions, read back for the dashboard and export."""

from __future__ import annotations

import json
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event, func, select
from sqlalchemy.engine import make_url
from sqlalchemy.exc import ArgumentError, DBAPIError, NoSuchModuleError, SQLAlchemyError

from thermokit._errors import InvalidInputError, ThermokitError
from thermokit.store import _schema as s
from thermokit.store._migrations import migrate
from thermokit.transport import KIND_TO_PROTO, OBJECT_CLASS_TO_PROTO, AckBook, Incoming, pb

_KIND_NAME = {v: k for k, v in KIND_TO_PROTO.items()} | {pb.EVENT_KIND_DATA_LOST: "data_lost"}
_CLASS_NAME = {v: k for k, v in OBJECT_CLASS_TO_PROTO.items()} | {
    pb.OBJECT_CLASS_UNSPECIFIED: "none"
}
_REASON_NAME = {
    pb.LOSS_REASON_OUTBOX_FULL: "outbox_full",
    pb.LOSS_REASON_DISK_FULL: "disk_full",
    pb.LOSS_REASON_OUTBOX_CORRUPT: "outbox_corrupt",
}


#: Column order of the rows :meth:`Store.ingest` builds (tuples, inserted with the driver's
#: executemany: SQLAlchemy's per-row parameter processing was half the ingest time).
_COLS = {
    "messages": ("node_id", "boot_epoch", "seq", "kind", "sensor_time_s", "wall_time_unix_ns",
                 "received_unix_ns", "stored_unix_ns", "nbytes"),
    "events": ("node_id", "boot_epoch", "seq", "event_index", "kind", "time_s",
               "wall_time_unix_ns", "received_unix_ns", "track_id", "rule", "frame",
               "object_class", "x_m", "y_m", "z_m", "lat_deg", "lon_deg", "alt_m",
               "attributes_json", "has_thumbnail"),
    "oois": ("node_id", "boot_epoch", "seq", "ooi_index", "frame_index", "time_s",
             "wall_time_unix_ns", "frame", "ooi_id", "object_class", "track_id", "confidence",
             "x_m", "y_m", "z_m", "lat_deg", "lon_deg", "alt_m", "vx_m_per_s", "vy_m_per_s",
             "area_m2", "temperature_mean_c", "temperature_min_c", "temperature_max_c", "boxes"),
    "data_lost": ("node_id", "report_boot_epoch", "report_seq", "boot_epoch", "reason",
                  "ooi_batches", "oois", "events", "other_messages", "bytes",
                  "first_sensor_time_s", "last_sensor_time_s", "seq_ranges_json"),
}  # fmt: skip


#: Attribute dictionaries to JSON (one encoder: ``json.dumps`` re-creates one per call).
_JSON = json.JSONEncoder(separators=(",", ":"))


def _insert_sql(table: str, placeholder: str) -> str:
    cols = _COLS[table]
    return (
        f"INSERT INTO {table} ({', '.join(cols)}) VALUES "
        f"({', '.join([placeholder] * len(cols))}) ON CONFLICT DO NOTHING"
    )


class StoreUnavailableError(ThermokitError):
    """The database cannot be reached or refused a write; nothing of the batch was stored."""


class UnknownEventError(InvalidInputError):
    """An event id that is not in the store (acknowledging, looking up)."""


@dataclass
class IngestResult:
    """What one :meth:`Store.ingest` call did.

    Attributes
    ----------
    acks : dict
        node id → {boot epoch → cumulative ack} to send, for every node in the batch
        (duplicates are acknowledged again).
    stored : int
        New reliable-stream messages stored.
    duplicates : int
        Reliable-stream messages already stored (resends), not stored again.
    events, oois : int
        Rows added to ``events`` (rule events and DataLost records) and ``oois``.
    live : int
        Live-position messages applied (older ones than those stored are skipped).
    """

    acks: dict[str, dict[int, int]] = field(default_factory=dict)
    stored: int = 0
    duplicates: int = 0
    events: int = 0
    oois: int = 0
    live: int = 0


def _normalise_url(url: str) -> str:
    if not isinstance(url, str) or not url:
        raise InvalidInputError(
            "the store URL must be a non-empty string, e.g. sqlite:///central.sqlite or "
            "postgresql+psycopg://user:password@host/db"
        )
    if "://" not in url:  # a bare path: an SQLite file
        return f"sqlite:///{Path(url).resolve()}"
    if url.startswith("postgresql://") or url.startswith("postgres://"):
        return "postgresql+psycopg://" + url.split("://", 1)[1]
    return url


class Store:
    """The central's database: SQLite (WAL) by default, PostgreSQL by URL.

    Opening migrates the schema to the current version (``docs/central.md``) and loads the
    ack bookkeeping. Writes go through :meth:`ingest`, one transaction per batch, and the
    operator's :meth:`acknowledge`.

    Parameters
    ----------
    url : str
        ``sqlite:///PATH`` (or a bare path), ``postgresql+psycopg://USER:PW@HOST:PORT/DB``
        (``postgresql://`` is read as psycopg 3).
    durable : bool
        SQLite: ``synchronous=FULL`` (default), so that a commit — and the Ack after it —
        survives a power loss; False = ``NORMAL`` (survives a crash of the process only).
    track_acks : bool
        Keep the ack bookkeeping (default): duplicates are recognised before the insert and
        :meth:`ingest` returns the Acks to send. False for the JetStream ingest workers
        (``docs/central-scaleout.md``): the gateway acknowledges the nodes, several workers
        share the streams, so each only inserts and the tables' identity constraints (``ON
        CONFLICT DO NOTHING``) keep every message once; ``IngestResult.acks`` stays empty and
        ``stored`` counts the messages offered, not the ones the database kept.

    Raises
    ------
    InvalidInputError
        The URL is not understood.
    StoreUnavailableError
        The database cannot be reached.
    SchemaError
        The database holds a newer schema or is not a thermokit store.
    """

    def __init__(self, url: str, *, durable: bool = True, track_acks: bool = True) -> None:
        self.url = _normalise_url(url)
        self.track_acks = track_acks
        try:
            parsed = make_url(self.url)
        except ArgumentError as exc:
            raise InvalidInputError(f"cannot read the store URL {url!r}: {exc}") from exc
        self.dialect = parsed.get_backend_name()
        if self.dialect not in ("sqlite", "postgresql"):
            raise InvalidInputError(
                f"the store supports sqlite:/// and postgresql+psycopg:// URLs, got {url!r}"
            )
        if self.dialect == "sqlite" and parsed.database not in (None, "", ":memory:"):
            folder = Path(parsed.database).parent
            if not folder.is_dir():
                raise InvalidInputError(
                    f"the folder {folder} of the SQLite store does not exist: create it or "
                    "give another --db path"
                )
        try:
            kwargs: dict[str, Any] = {"pool_pre_ping": True}
            if self.dialect == "sqlite":  # the HTTP API reads from its worker threads
                kwargs["connect_args"] = {"check_same_thread": False}
            if self.dialect == "postgresql":
                kwargs["connect_args"] = {"connect_timeout": 5}
            self.engine: Engine = create_engine(self.url, **kwargs)
        except (NoSuchModuleError, ImportError) as exc:
            raise InvalidInputError(
                f"no database driver for {url!r}: pip install 'thermokit[central]' "
                "(psycopg 3 for PostgreSQL)"
            ) from exc
        if self.dialect == "sqlite":
            sync = "FULL" if durable else "NORMAL"

            @event.listens_for(self.engine, "connect")
            def _pragmas(dbapi_conn: Any, _record: Any) -> None:
                cur = dbapi_conn.cursor()
                cur.execute("PRAGMA journal_mode=WAL")
                cur.execute(f"PRAGMA synchronous={sync}")
                cur.execute("PRAGMA busy_timeout=10000")
                cur.close()

        try:
            migrate(self.engine)
        except DBAPIError as exc:
            raise StoreUnavailableError(
                f"cannot open the store {self.safe_url}: {exc.orig}; check --db and that "
                "the database server runs"
            ) from exc
        self.book = AckBook()
        self._book_stale = True
        self._live_seen: dict[str, tuple[int, int]] = {}
        self._insert = self._insert_fn()
        ph = "?" if self.dialect == "sqlite" else "%s"
        self._sql = {name: _insert_sql(name, ph) for name in _COLS}
        if track_acks:
            self._reload_book()

    @property
    def safe_url(self) -> str:
        """The URL with the password hidden (for messages and logs)."""
        return make_url(self.url).render_as_string(hide_password=True)

    def _insert_fn(self) -> Any:
        from sqlalchemy.dialects import postgresql, sqlite

        return postgresql.insert if self.dialect == "postgresql" else sqlite.insert

    @property
    def _driver_error(self) -> type[Exception]:
        """The DBAPI's error base class (raised by the driver-level executemany)."""
        if self.dialect == "postgresql":
            import psycopg

            return psycopg.Error
        import sqlite3

        return sqlite3.Error

    def _reload_book(self) -> None:
        """Rebuild the ack bookkeeping from the tables (at start and after a failed write)."""
        book = AckBook()
        try:
            with self.engine.connect() as conn:
                acked = {
                    (r.node_id, r.boot_epoch): r.acked_seq for r in conn.execute(select(s.streams))
                }
                for (node, epoch), seq in acked.items():
                    book.set_contiguous(node, epoch, seq)
                q = select(s.messages.c.node_id, s.messages.c.boot_epoch, s.messages.c.seq).join(
                    s.streams,
                    (s.streams.c.node_id == s.messages.c.node_id)
                    & (s.streams.c.boot_epoch == s.messages.c.boot_epoch),
                    isouter=True,
                )
                q = q.where(s.messages.c.seq > func.coalesce(s.streams.c.acked_seq, 0))
                for r in conn.execute(q):
                    book.mark_stored(r.node_id, r.boot_epoch, [r.seq])
                for r in conn.execute(select(s.data_lost)):
                    ranges = [(int(a), int(b)) for a, b in json.loads(r.seq_ranges_json)]
                    book.mark_lost(r.node_id, r.boot_epoch, ranges)
        except DBAPIError as exc:
            raise StoreUnavailableError(
                f"the store {self.safe_url} is unavailable: {exc.orig}"
            ) from exc
        self.book = book
        self._book_stale = False

    # -- writing ------------------------------------------------------------------------

    def ingest(self, batch: Sequence[Incoming]) -> IngestResult:
        """Store a batch of checked envelopes in one transaction; returns the Acks to send.

        New reliable-stream messages are stored (a resend of a stored message is counted
        as a duplicate and only acknowledged again), live positions replace older ones.
        The Acks are computed after the commit: send them only when this returns.

        Raises
        ------
        StoreUnavailableError
            The database went away or refused the write: nothing of the batch is stored,
            nothing may be acknowledged; call again with the same batch later.
        """
        track = self.track_acks
        if track and self._book_stale:
            self._reload_book()
        result = IngestResult()
        stored_ns = time.time_ns()  # when the central began storing this batch
        rows: dict[str, list[tuple[Any, ...]]] = {
            k: [] for k in ("messages", "events", "oois", "data_lost")
        }
        node_rows: dict[str, dict[str, Any]] = {}
        live: dict[str, Incoming] = {}
        touched: dict[str, set[int]] = {}
        stored: dict[tuple[str, int], list[int]] = {}
        lost: list[tuple[str, int, list[tuple[int, int]]]] = []
        seen: set[tuple[str, int, int]] = set()
        for inc in batch:
            env, node = inc.envelope, inc.node_id
            which = env.WhichOneof("payload")
            nrow = node_rows.get(node)
            if nrow is None:
                nrow = node_rows[node] = {
                    "node_id": node,
                    "first_seen_unix_ns": inc.received_unix_ns,
                    "last_seen_unix_ns": inc.received_unix_ns,
                    "boot_epoch": env.boot_epoch,
                    "messages": 0,
                }
            nrow["last_seen_unix_ns"] = max(nrow["last_seen_unix_ns"], inc.received_unix_ns)
            nrow["boot_epoch"] = max(nrow["boot_epoch"], env.boot_epoch)
            if which == "live_positions":
                prev = live.get(node)
                if prev is None or (prev.envelope.boot_epoch, prev.envelope.seq) < (
                    env.boot_epoch,
                    env.seq,
                ):
                    live[node] = inc
                continue
            touched.setdefault(node, set()).add(env.boot_epoch)
            key = (node, env.boot_epoch, env.seq)
            if key in seen or (track and not self.book.is_new(*key)):
                result.duplicates += 1
                continue
            seen.add(key)
            nrow["messages"] += 1
            stored.setdefault((node, env.boot_epoch), []).append(env.seq)
            rows["messages"].append(
                (node, env.boot_epoch, env.seq, which, env.sensor_time_s,
                 env.wall_time_unix_ns, inc.received_unix_ns, stored_ns, inc.nbytes)
            )  # fmt: skip
            if which == "event_batch":
                self._event_rows(inc, rows["events"])
            elif which == "ooi_batch":
                self._ooi_rows(inc, rows["oois"])
            elif which == "health":
                self._health(env.health, inc, nrow)
            elif which == "data_lost":
                dl = env.data_lost
                ranges = [(r.first, r.last) for r in dl.seq_ranges]
                lost.append((node, dl.boot_epoch, ranges))
                rows["data_lost"].append(
                    (node, env.boot_epoch, env.seq, dl.boot_epoch,
                     _REASON_NAME.get(dl.reason, "unknown"), dl.ooi_batches, dl.oois,
                     dl.events, dl.other_messages, dl.bytes, dl.first_sensor_time_s,
                     dl.last_sensor_time_s, json.dumps(ranges))
                )  # fmt: skip
                rows["events"].append(self._data_lost_event(inc, ranges))
        # Streams: the cumulative acks as they will be after this batch.
        stream_rows: list[dict[str, Any]] = []
        if track:
            for (node, epoch), seqs in stored.items():
                self.book.mark_stored(node, epoch, seqs)
            for node, epoch, ranges in lost:
                self.book.mark_lost(node, epoch, ranges)
                touched.setdefault(node, set()).add(epoch)
            stream_rows = [
                {"node_id": node, "boot_epoch": epoch,
                 "acked_seq": self.book.contiguous(node, epoch)}
                for node, epochs in touched.items()
                for epoch in epochs
                if self.book.contiguous(node, epoch) > 0
            ]  # fmt: skip
        try:
            with self.engine.begin() as conn:
                ins = self._insert
                cursor = conn.connection.dbapi_connection.cursor()  # type: ignore[union-attr]
                for name in ("messages", "events", "oois", "data_lost"):
                    if rows[name]:
                        cursor.executemany(self._sql[name], rows[name])
                if node_rows:
                    self._upsert_nodes(cursor, list(node_rows.values()))
                if live:
                    result.live = self._apply_live(cursor, live)
                if stream_rows:
                    stmt = ins(s.streams)
                    conn.execute(
                        stmt.on_conflict_do_update(
                            index_elements=["node_id", "boot_epoch"],
                            set_={"acked_seq": stmt.excluded.acked_seq},
                        ),
                        stream_rows,
                    )
                cursor.close()
        except (DBAPIError, SQLAlchemyError, self._driver_error) as exc:
            self._book_stale = True  # the marks above were not committed
            orig = getattr(exc, "orig", exc)
            raise StoreUnavailableError(
                f"the store {self.safe_url} refused the batch: {orig}; nothing was "
                "acknowledged, retry"
            ) from exc
        result.stored = len(rows["messages"])
        result.events = len(rows["events"])
        result.oois = len(rows["oois"])
        if track:
            result.acks = {node: self.book.acks(node, epochs) for node, epochs in touched.items()}
        return result

    @staticmethod
    def _event_rows(inc: Incoming, out: list[tuple[Any, ...]]) -> None:
        env = inc.envelope
        for i, ev in enumerate(env.event_batch.events):
            attrs_json = "{}"
            if ev.attributes:
                attrs: dict[str, Any] = {}
                for k, v in ev.attributes.items():
                    member = v.WhichOneof("value")
                    if member == "int_list":
                        attrs[k] = list(v.int_list.values)
                    elif member is not None:
                        attrs[k] = getattr(v, member)
                attrs_json = _JSON.encode(attrs)
            pos = ev.position if ev.HasField("position") else None
            geo = ev.wgs84 if ev.HasField("wgs84") else None
            out.append(
                (inc.node_id, env.boot_epoch, env.seq, i, _KIND_NAME.get(ev.kind, "unknown"),
                 ev.time_s, env.wall_time_unix_ns or inc.received_unix_ns, inc.received_unix_ns,
                 ev.track_id, ev.rule, ev.frame, _CLASS_NAME.get(ev.object_class, "unknown"),
                 pos.x_m if pos else None, pos.y_m if pos else None, pos.z_m if pos else None,
                 geo.lat_deg if geo else None, geo.lon_deg if geo else None,
                 geo.alt_m if geo else None, attrs_json, ev.HasField("thumbnail"))
            )  # fmt: skip

    @staticmethod
    def _data_lost_event(inc: Incoming, ranges: list[tuple[int, int]]) -> tuple[Any, ...]:
        env, dl = inc.envelope, inc.envelope.data_lost
        attrs = {
            "boot_epoch": dl.boot_epoch,
            "reason": _REASON_NAME.get(dl.reason, "unknown"),
            "ooi_batches": dl.ooi_batches,
            "oois": dl.oois,
            "events": dl.events,
            "other_messages": dl.other_messages,
            "bytes": dl.bytes,
            "seq_ranges": ranges,
        }
        return (
            inc.node_id, env.boot_epoch, env.seq, 0, "data_lost", env.sensor_time_s,
            env.wall_time_unix_ns or inc.received_unix_ns, inc.received_unix_ns, -1, "", "",
            "none", None, None, None, None, None, None, json.dumps(attrs, sort_keys=True), False,
        )  # fmt: skip

    @staticmethod
    def _ooi_rows(inc: Incoming, out: list[tuple[Any, ...]]) -> None:
        env = inc.envelope
        b = env.ooi_batch
        wall = env.wall_time_unix_ns or inc.received_unix_ns
        for i, o in enumerate(b.oois):
            geo = o.wgs84 if o.HasField("wgs84") else None
            vel = o.velocity if o.HasField("velocity") else None
            temp = o.temperature if o.HasField("temperature") else None
            out.append(
                (inc.node_id, env.boot_epoch, env.seq, i, b.frame_index, b.time_s, wall, b.frame,
                 o.id, _CLASS_NAME.get(o.object_class, "unknown"), o.track_id, o.confidence,
                 o.position.x_m, o.position.y_m, o.position.z_m,
                 geo.lat_deg if geo else None, geo.lon_deg if geo else None,
                 geo.alt_m if geo else None, vel.vx_m_per_s if vel else None,
                 vel.vy_m_per_s if vel else None, o.area_m2 if o.HasField("area_m2") else None,
                 temp.mean_c if temp else None, temp.min_c if temp else None,
                 temp.max_c if temp else None, len(o.boxes))
            )  # fmt: skip

    @staticmethod
    def _health(h: pb.Health, inc: Incoming, nrow: dict[str, Any]) -> None:
        nrow.update(
            health_unix_ns=inc.envelope.wall_time_unix_ns or inc.received_unix_ns,
            uptime_s=h.uptime_s,
            cpu_percent=h.cpu_percent,
            queue_depth=max([h.queue_depth, *(c.queue_depth for c in h.cameras)]),
            dropped_frames=sum(c.dropped_frames for c in h.cameras),
            outbox_messages=h.outbox_messages,
            outbox_bytes=h.outbox_bytes,
            disk_free_bytes=h.disk_free_bytes,
            clock_offset_s=h.clock_offset_s if h.HasField("clock_offset_s") else None,
            cameras_json=json.dumps(
                [
                    {
                        "camera_id": c.camera_id,
                        "frames": c.frames,
                        "dropped_frames": c.dropped_frames,
                        "queue_depth": c.queue_depth,
                        "restarts": c.restarts,
                        "running": c.running,
                    }
                    for c in h.cameras
                ]
            ),
        )

    _HEALTH = ("health_unix_ns", "uptime_s", "cpu_percent", "queue_depth", "dropped_frames",
               "outbox_messages", "outbox_bytes", "disk_free_bytes", "clock_offset_s",
               "cameras_json")  # fmt: skip
    _LIVE = ("node_id", "track_id", "boot_epoch", "live_seq", "time_s", "received_unix_ns",
             "frame", "object_class", "x_m", "y_m", "z_m", "lat_deg", "lon_deg", "vx_m_per_s",
             "vy_m_per_s")  # fmt: skip

    def _upsert_nodes(self, cursor: Any, node_rows: list[dict[str, Any]]) -> None:
        """The registry rows of a batch: three statements whatever the number of nodes."""
        ph = "?" if self.dialect == "sqlite" else "%s"
        top = "MAX" if self.dialect == "sqlite" else "GREATEST"
        cursor.executemany(
            "INSERT INTO nodes (node_id, first_seen_unix_ns, last_seen_unix_ns, boot_epoch, "
            f"messages) VALUES ({ph}, {ph}, {ph}, {ph}, {ph}) ON CONFLICT (node_id) DO UPDATE "
            f"SET last_seen_unix_ns = {top}(nodes.last_seen_unix_ns, "
            f"excluded.last_seen_unix_ns), boot_epoch = {top}(nodes.boot_epoch, "
            "excluded.boot_epoch), messages = nodes.messages + excluded.messages",
            [(r["node_id"], r["first_seen_unix_ns"], r["last_seen_unix_ns"], r["boot_epoch"],
              r["messages"]) for r in node_rows],
        )  # fmt: skip
        health = [r for r in node_rows if "health_unix_ns" in r]
        if health:
            sets = ", ".join(f"{k} = {ph}" for k in self._HEALTH)
            cursor.executemany(
                f"UPDATE nodes SET {sets} WHERE node_id = {ph}",
                [(*(r[k] for k in self._HEALTH), r["node_id"]) for r in health],
            )

    def _apply_live(self, cursor: Any, live: dict[str, Incoming]) -> int:
        """Replace the live positions of each node whose message is newer than the stored."""
        ph = "?" if self.dialect == "sqlite" else "%s"
        nodes: list[tuple[str]] = []
        rows: list[tuple[Any, ...]] = []
        for node, inc in live.items():
            env = inc.envelope
            key = (env.boot_epoch, env.seq)
            last = self._live_seen.get(node)
            if last is not None and key <= last:
                continue  # an older position arriving after a newer one
            self._live_seen[node] = key
            nodes.append((node,))
            lp = env.live_positions
            by_track = {}  # a track listed twice keeps its last entry (one row per track)
            for p in lp.positions:
                geo = p.wgs84 if p.HasField("wgs84") else None
                vel = p.velocity if p.HasField("velocity") else None
                by_track[p.track_id] = (
                    node, p.track_id, env.boot_epoch, env.seq, lp.time_s, inc.received_unix_ns,
                    lp.frame, _CLASS_NAME.get(p.object_class, "unknown"), p.position.x_m,
                    p.position.y_m, p.position.z_m, geo.lat_deg if geo else None,
                    geo.lon_deg if geo else None, vel.vx_m_per_s if vel else None,
                    vel.vy_m_per_s if vel else None,
                )  # fmt: skip
            rows.extend(by_track.values())
        if nodes:
            cursor.executemany(f"DELETE FROM live_positions WHERE node_id = {ph}", nodes)
        if rows:
            cursor.executemany(
                f"INSERT INTO live_positions ({', '.join(self._LIVE)}) VALUES "
                f"({', '.join([ph] * len(self._LIVE))})",
                rows,
            )
        return len(nodes)

    # -- reading ------------------------------------------------------------------------

    def _rows(self, query: Any) -> list[dict[str, Any]]:
        try:
            with self.engine.connect() as conn:
                return [dict(r._mapping) for r in conn.execute(query)]
        except DBAPIError as exc:
            raise StoreUnavailableError(
                f"the store {self.safe_url} is unavailable: {exc.orig}"
            ) from exc

    def events(
        self,
        *,
        since_unix_ns: int | None = None,
        until_unix_ns: int | None = None,
        node_id: str | None = None,
        kind: str | Iterable[str] | None = None,
        after_id: int | None = None,
        limit: int | None = 1000,
    ) -> list[dict[str, Any]]:
        """Stored events, oldest first, filtered by wall-time range, node and kind.

        Parameters
        ----------
        since_unix_ns, until_unix_ns : int, optional
            Half-open range ``[since, until)`` of the node's wall time, ns since 1970 UTC.
        node_id : str, optional
        kind : str or iterable of str, optional
            ``enter``, ``leave``, ``dwell``, ``count``, ``cross``, ``data_lost``.
        after_id : int, optional
            Only rows with ``id`` above this (paging and live polling).
        limit : int or None
            Most rows.
        """
        t = s.events
        q = select(t)
        if since_unix_ns is not None:
            q = q.where(t.c.wall_time_unix_ns >= since_unix_ns)
        if until_unix_ns is not None:
            q = q.where(t.c.wall_time_unix_ns < until_unix_ns)
        if node_id is not None:
            q = q.where(t.c.node_id == node_id)
        if kind is not None:
            q = q.where(t.c.kind.in_([kind] if isinstance(kind, str) else list(kind)))
        if after_id is not None:
            q = q.where(t.c.id > after_id)
        q = q.order_by(t.c.wall_time_unix_ns, t.c.id)
        if limit is not None:
            q = q.limit(limit)
        out = self._rows(q)
        for r in out:
            r["attributes"] = json.loads(r.pop("attributes_json"))
        return out

    def oois(
        self,
        *,
        since_unix_ns: int | None = None,
        until_unix_ns: int | None = None,
        node_id: str | None = None,
        limit: int | None = 10_000,
    ) -> list[dict[str, Any]]:
        """Stored objects of interest, oldest first (same filters as :meth:`events`)."""
        t = s.oois
        q = select(t)
        if since_unix_ns is not None:
            q = q.where(t.c.wall_time_unix_ns >= since_unix_ns)
        if until_unix_ns is not None:
            q = q.where(t.c.wall_time_unix_ns < until_unix_ns)
        if node_id is not None:
            q = q.where(t.c.node_id == node_id)
        q = q.order_by(t.c.wall_time_unix_ns, t.c.id)
        if limit is not None:
            q = q.limit(limit)
        return self._rows(q)

    def _event_filters(
        self,
        q: Any,
        *,
        node_id: str | Iterable[str] | None,
        kind: str | Iterable[str] | None,
        object_class: str | Iterable[str] | None,
        rule: str | Iterable[str] | None,
        since_unix_ns: int | None,
        until_unix_ns: int | None,
        acknowledged: bool | None,
    ) -> Any:
        t, a = s.events, s.acknowledgements
        for col, value in (
            (t.c.node_id, node_id), (t.c.kind, kind), (t.c.object_class, object_class),
            (t.c.rule, rule),
        ):  # fmt: skip
            if value is not None:
                q = q.where(col.in_([value] if isinstance(value, str) else list(value)))
        if since_unix_ns is not None:
            q = q.where(t.c.wall_time_unix_ns >= since_unix_ns)
        if until_unix_ns is not None:
            q = q.where(t.c.wall_time_unix_ns < until_unix_ns)
        if acknowledged is True:
            q = q.where(a.c.event_id.is_not(None))
        elif acknowledged is False:
            q = q.where(a.c.event_id.is_(None))
        return q

    def event_page(
        self,
        *,
        node_id: str | Iterable[str] | None = None,
        kind: str | Iterable[str] | None = None,
        object_class: str | Iterable[str] | None = None,
        rule: str | Iterable[str] | None = None,
        since_unix_ns: int | None = None,
        until_unix_ns: int | None = None,
        acknowledged: bool | None = None,
        before_id: int | None = None,
        after_id: int | None = None,
        limit: int = 100,
    ) -> list[dict[str, Any]]:
        """One page of events, newest (highest ``id``) first, with their acknowledgement.

        The dashboard's list: keyset paging on ``id`` (``before_id`` = the last id of the
        previous page), so that a page costs the same however many events are stored.

        Parameters
        ----------
        node_id, kind, object_class, rule : str or iterable of str, optional
            Keep events whose column is one of these (``rule`` is the zone or line name).
        since_unix_ns, until_unix_ns : int, optional
            Half-open wall-time range ``[since, until)``, ns since 1970 UTC.
        acknowledged : bool, optional
            True: only acknowledged events; False: only unacknowledged ones.
        before_id, after_id : int, optional
            Only ids below / above these.
        limit : int
            Most rows, >= 1.

        Returns
        -------
        list of dict
            The ``events`` columns (``attributes`` decoded), plus ``acknowledged_by`` and
            ``acknowledged_unix_ns`` (None when not acknowledged).
        """
        if limit < 1:
            raise InvalidInputError(f"an event page holds at least 1 event, got limit={limit}")
        t, a = s.events, s.acknowledgements
        q = select(t, a.c.operator.label("acknowledged_by"), a.c.acknowledged_unix_ns).select_from(
            t.outerjoin(a, a.c.event_id == t.c.id)
        )
        q = self._event_filters(
            q, node_id=node_id, kind=kind, object_class=object_class, rule=rule,
            since_unix_ns=since_unix_ns, until_unix_ns=until_unix_ns, acknowledged=acknowledged,
        )  # fmt: skip
        if before_id is not None:
            q = q.where(t.c.id < before_id)
        if after_id is not None:
            q = q.where(t.c.id > after_id)
        out = self._rows(q.order_by(t.c.id.desc()).limit(limit))
        for r in out:
            r["attributes"] = json.loads(r.pop("attributes_json"))
        return out

    def count_events(
        self,
        *,
        node_id: str | Iterable[str] | None = None,
        kind: str | Iterable[str] | None = None,
        object_class: str | Iterable[str] | None = None,
        rule: str | Iterable[str] | None = None,
        since_unix_ns: int | None = None,
        until_unix_ns: int | None = None,
        acknowledged: bool | None = None,
    ) -> int:
        """How many events match the filters of :meth:`event_page`."""
        t, a = s.events, s.acknowledgements
        src = t if acknowledged is None else t.outerjoin(a, a.c.event_id == t.c.id)
        q = select(func.count().label("n")).select_from(src)
        q = self._event_filters(
            q, node_id=node_id, kind=kind, object_class=object_class, rule=rule,
            since_unix_ns=since_unix_ns, until_unix_ns=until_unix_ns, acknowledged=acknowledged,
        )  # fmt: skip
        return int(self._rows(q)[0]["n"])

    def event_facets(self) -> dict[str, list[str]]:
        """The distinct ``node_id``, ``kind``, ``object_class`` and ``rule`` values stored."""
        t = s.events
        out = {}
        for name in ("node_id", "kind", "object_class", "rule"):
            col = t.c[name]
            rows = self._rows(select(col.label("v")).distinct().order_by(col))
            out[name] = [r["v"] for r in rows if r["v"]]
        return out

    def max_event_id(self) -> int:
        """The highest event ``id`` stored; 0 for none (ids grow with every stored event)."""
        rows = self._rows(select(func.max(s.events.c.id).label("m")))
        return int(rows[0]["m"] or 0)

    def acknowledge(self, event_id: int, operator: str, *, note: str = "") -> dict[str, Any]:
        """Record that an operator acknowledged an event; the first acknowledgement stays.

        Parameters
        ----------
        event_id : int
            The event's ``id``.
        operator : str
            Who (the logged-in operator's name), 1-128 characters.
        note : str
            A remark, at most 1000 characters.

        Returns
        -------
        dict
            ``event_id``, ``operator``, ``acknowledged_unix_ns``, ``note`` as stored, and
            ``new``: False when the event was acknowledged before (then who and when are
            those of the first acknowledgement).

        Raises
        ------
        UnknownEventError
            No event has this id.
        InvalidInputError
            An empty or too long operator name or note.
        StoreUnavailableError
            The database is unavailable.
        """
        if not 1 <= len(operator) <= 128:
            raise InvalidInputError("an acknowledging operator's name has 1-128 characters")
        if len(note) > 1000:
            raise InvalidInputError(
                f"an acknowledgement note has at most 1000 characters, got {len(note)}"
            )
        t, a = s.events, s.acknowledgements
        try:
            with self.engine.begin() as conn:
                if conn.execute(select(t.c.id).where(t.c.id == event_id)).first() is None:
                    raise UnknownEventError(
                        f"no event with id {event_id} in the store: take the id from "
                        "GET /api/dashboard/events"
                    )
                ins = self._insert(a).values(
                    event_id=event_id, operator=operator,
                    acknowledged_unix_ns=time.time_ns(), note=note,
                ).on_conflict_do_nothing(index_elements=["event_id"])  # fmt: skip
                new = conn.execute(ins.returning(a.c.event_id)).first() is not None
                row = conn.execute(select(a).where(a.c.event_id == event_id)).one()
        except DBAPIError as exc:
            raise StoreUnavailableError(
                f"the store {self.safe_url} refused the acknowledgement: {exc.orig}; retry"
            ) from exc
        return {**dict(row._mapping), "new": new}

    def acknowledgements(self) -> list[dict[str, Any]]:
        """Every acknowledgement, by event id."""
        t = s.acknowledgements
        return self._rows(select(t).order_by(t.c.event_id))

    def nodes(self) -> list[dict[str, Any]]:
        """The node registry with each node's latest health, by node id."""
        out = self._rows(select(s.nodes).order_by(s.nodes.c.node_id))
        for r in out:
            r["cameras"] = json.loads(r.pop("cameras_json") or "[]")
        return out

    def live_positions(self, node_id: str | None = None) -> list[dict[str, Any]]:
        """The newest position of every live track (per node)."""
        t = s.live_positions
        q = select(t).order_by(t.c.node_id, t.c.track_id)
        if node_id is not None:
            q = q.where(t.c.node_id == node_id)
        return self._rows(q)

    def data_lost(self, node_id: str | None = None) -> list[dict[str, Any]]:
        """The DataLost reports, in the order stored."""
        t = s.data_lost
        q = select(t).order_by(t.c.id)
        if node_id is not None:
            q = q.where(t.c.node_id == node_id)
        out = self._rows(q)
        for r in out:
            r["seq_ranges"] = json.loads(r.pop("seq_ranges_json"))
        return out

    def messages(self, node_id: str | None = None) -> list[dict[str, Any]]:
        """Every stored reliable-stream message's identity, kind, times and size."""
        t = s.messages
        q = select(t).order_by(t.c.node_id, t.c.boot_epoch, t.c.seq)
        if node_id is not None:
            q = q.where(t.c.node_id == node_id)
        return self._rows(q)

    def counts(self) -> dict[str, int]:
        """Rows per table."""
        out = {}
        try:
            with self.engine.connect() as conn:
                for name in ("nodes", "messages", "events", "oois", "live_positions", "data_lost",
                             "acknowledgements"):  # fmt: skip
                    tbl = s.metadata.tables[name]
                    out[name] = int(
                        conn.execute(select(func.count()).select_from(tbl)).scalar_one()
                    )
        except DBAPIError as exc:
            raise StoreUnavailableError(
                f"the store {self.safe_url} is unavailable: {exc.orig}"
            ) from exc
        return out

    def close(self) -> None:
        """Release the connection pool."""
        self.engine.dispose()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def wait_for(store_url: str, timeout_s: float) -> Store:
    """Open a store, retrying while the database is unavailable (a server still starting)."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return Store(store_url)
        except StoreUnavailableError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)
