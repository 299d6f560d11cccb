"""The node's on-disk outbox: reliable-stream messages kept until the central acknowledges.

One SQLite file (WAL journal) per node. Opening it increments and persists the node's boot
epoch, so a node that restarts numbers its new messages in a new epoch while the messages
of earlier epochs stay queued with the epoch and seq they were made with. Each row holds
the *encoded* envelope: a resend sends exactly the bytes first sent (``docs/protocol.md``:
a seq names one content).

The outbox is bounded: when the stored bytes exceed ``capacity_bytes`` the oldest OOI
batches go first, then health reports, then events; ``DataLost`` reports are never
dropped. Every drop is announced by a ``DataLost`` message appended to the outbox (one per
boot epoch of the dropped messages) that lists the dropped seqs as ranges. A full outbox
frees 10 % of its capacity at once, so that one report covers many dropped messages.
"""

from __future__ import annotations

import contextlib
import os
import sqlite3
import threading
from dataclasses import dataclass
from pathlib import Path

from thermokit._errors import InvalidInputError, ThermokitIOError
from thermokit.transport._codec import MAX_MESSAGE_BYTES, Payload, encode_envelope
from thermokit.transport._pb import node_pb2 as pb

#: Drop order when the outbox is full (lowest first); DataLost is never dropped.
_PRIORITY = {"ooi_batch": 0, "health": 1, "event_batch": 2, "data_lost": 3}
_NEVER_DROPPED = 3
#: When full, the outbox frees this fraction of its capacity at once.
_DROP_FRACTION = 0.1

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS messages (
    boot_epoch INTEGER NOT NULL,
    seq INTEGER NOT NULL,
    kind TEXT NOT NULL,
    priority INTEGER NOT NULL,
    items INTEGER NOT NULL,
    sensor_time_s REAL NOT NULL,
    nbytes INTEGER NOT NULL,
    data BLOB NOT NULL,
    PRIMARY KEY (boot_epoch, seq)
) WITHOUT ROWID;
CREATE INDEX IF NOT EXISTS messages_priority ON messages (priority, boot_epoch, seq);
"""


@dataclass(frozen=True)
class OutboxMessage:
    """One queued message: its identity and its encoded envelope."""

    boot_epoch: int
    seq: int
    kind: str
    data: bytes


@dataclass(frozen=True)
class OutboxStats:
    """What the outbox holds and has dropped since it was opened.

    Attributes
    ----------
    messages, bytes : int
        Messages waiting and their encoded size, bytes.
    capacity_bytes : int
        The limit on ``bytes``.
    dropped_messages, dropped_bytes : int
        Messages (and bytes) dropped because the outbox was full, since it was opened.
    """

    messages: int
    bytes: int
    capacity_bytes: int
    dropped_messages: int
    dropped_bytes: int


def _items(payload: Payload) -> int:
    if isinstance(payload, pb.OoiBatch):
        return len(payload.oois)
    if isinstance(payload, pb.EventBatch):
        return len(payload.events)
    return 1


def _ranges(seqs: list[int]) -> list[tuple[int, int]]:
    out: list[tuple[int, int]] = []
    for s in sorted(seqs):
        if out and s == out[-1][1] + 1:
            out[-1] = (out[-1][0], s)
        else:
            out.append((s, s))
    return out


class Outbox:
    """A node's bounded on-disk queue of unacknowledged reliable-stream messages.

    Thread-safe: the node's pipeline appends while the link's thread reads and deletes.

    Parameters
    ----------
    path : path
        The SQLite file (created with its folder if missing).
    node_id : str
        The node's id, written into every envelope.
    capacity_bytes : int
        Limit on the encoded messages kept, bytes (the file is somewhat larger: SQLite's
        pages and indexes). Default 64 MiB.
    max_message_bytes : int
        Largest envelope accepted by :meth:`append`.
    durable : bool
        ``synchronous=FULL`` (default): an appended message survives a power loss; False =
        ``NORMAL``: it survives a crash of the process, not of the machine (faster).

    Raises
    ------
    ThermokitIOError
        The file cannot be opened or is not an outbox.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        node_id: str,
        *,
        capacity_bytes: int = 64 << 20,
        max_message_bytes: int = MAX_MESSAGE_BYTES,
        durable: bool = True,
    ) -> None:
        if isinstance(capacity_bytes, bool) or not isinstance(capacity_bytes, int):
            raise InvalidInputError(f"capacity_bytes must be an int, got {capacity_bytes!r}")
        if capacity_bytes < 4096:
            raise InvalidInputError(
                f"capacity_bytes must be at least 4096 (a few messages), got {capacity_bytes}"
            )
        self.path = Path(path)
        self.node_id = node_id
        self.capacity_bytes = capacity_bytes
        self.max_message_bytes = max_message_bytes
        self._lock = threading.Lock()
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute(f"PRAGMA synchronous={'FULL' if durable else 'NORMAL'}")
            self._db.executescript(_SCHEMA)
            row = self._db.execute("SELECT value FROM meta WHERE key='boot_epoch'").fetchone()
            self.boot_epoch = (row[0] if row else 0) + 1
            self._db.execute(
                "INSERT OR REPLACE INTO meta (key, value) VALUES ('boot_epoch', ?)",
                (self.boot_epoch,),
            )
            count, size = self._db.execute(
                "SELECT count(*), coalesce(sum(nbytes), 0) FROM messages"
            ).fetchone()
        except sqlite3.DatabaseError as exc:
            raise ThermokitIOError(
                f"cannot open the outbox {self.path}: {exc}; move the file away to start "
                "with an empty outbox (its messages are then lost)"
            ) from exc
        self._count, self._bytes = int(count), int(size)
        self._next_seq = 1
        self._dropped_messages = 0
        self._dropped_bytes = 0

    # -- writing ------------------------------------------------------------------------

    def append(
        self, payload: Payload, sensor_time_s: float, *, wall_time_unix_ns: int | None = None
    ) -> int:
        """Number, encode and store one reliable-stream payload; returns its seq.

        Parameters
        ----------
        payload : OoiBatch, EventBatch, Health or DataLost
            Not ``LivePositions`` (the live stream is never stored).
        sensor_time_s : float
            When it was made, seconds on the node's sensor clock.
        wall_time_unix_ns : int, optional
            The node's wall clock then (default now).

        Raises
        ------
        InvalidInputError
            ``payload`` is a ``LivePositions`` (send it with ``NodeLink.send_live``).
        MessageError
            The envelope is invalid or too large.
        """
        if isinstance(payload, pb.LivePositions):
            raise InvalidInputError(
                "LivePositions are latest-only and never stored: use NodeLink.send_live"
            )
        with self._lock:
            seq = self._store(payload, sensor_time_s, wall_time_unix_ns)
            self._enforce_capacity()
            return seq

    def _store(self, payload: Payload, sensor_time_s: float, wall_ns: int | None) -> int:
        seq = self._next_seq
        data = encode_envelope(
            payload,
            node_id=self.node_id,
            boot_epoch=self.boot_epoch,
            seq=seq,
            sensor_time_s=sensor_time_s,
            wall_time_unix_ns=wall_ns,
            max_bytes=self.max_message_bytes,
        )
        kind = {
            pb.OoiBatch: "ooi_batch",
            pb.EventBatch: "event_batch",
            pb.Health: "health",
            pb.DataLost: "data_lost",
        }[type(payload)]
        row = (self.boot_epoch, seq, kind, _PRIORITY[kind], _items(payload), sensor_time_s)
        try:
            self._insert(row, data)
        except sqlite3.OperationalError as exc:
            if "full" not in str(exc).lower():
                raise ThermokitIOError(f"cannot write to the outbox {self.path}: {exc}") from exc
            # The disk is full: make room by the same rule as a full outbox, then retry once.
            self._drop(max(len(data), self._bytes // 10), pb.LOSS_REASON_DISK_FULL)
            try:
                self._insert(row, data)
            except sqlite3.OperationalError as exc2:
                raise ThermokitIOError(
                    f"the outbox's disk is full ({self.path}): free space or lower "
                    f"capacity_bytes; {exc2}"
                ) from exc2
        self._next_seq = seq + 1
        self._count += 1
        self._bytes += len(data)
        return seq

    def _insert(self, row: tuple[int, int, str, int, int, float], data: bytes) -> None:
        self._db.execute(
            "INSERT INTO messages (boot_epoch, seq, kind, priority, items, sensor_time_s, "
            "nbytes, data) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            (*row, len(data), data),
        )

    def _enforce_capacity(self) -> None:
        if self._bytes > self.capacity_bytes:
            # Free down to 90 %: drops come in chunks, so that one DataLost report covers
            # many messages (reports are never dropped themselves).
            target = int(self.capacity_bytes * (1 - _DROP_FRACTION))
            self._drop(self._bytes - target, pb.LOSS_REASON_OUTBOX_FULL)

    def _drop(self, need_bytes: int, reason: int) -> None:
        """Delete the lowest-priority, oldest messages until ``need_bytes`` are freed."""
        victims: list[tuple[int, int, str, int, float, int]] = []
        freed = 0
        cursor = self._db.execute(
            "SELECT boot_epoch, seq, kind, items, sensor_time_s, nbytes FROM messages "
            "WHERE priority < ? ORDER BY priority, boot_epoch, seq",
            (_NEVER_DROPPED,),
        )
        for row in cursor:
            victims.append(row)
            freed += row[5]
            if freed >= need_bytes:
                break
        cursor.close()
        if not victims:
            return
        self._db.execute("BEGIN")
        self._db.executemany(
            "DELETE FROM messages WHERE boot_epoch = ? AND seq = ?", [v[:2] for v in victims]
        )
        self._db.execute("COMMIT")
        self._count -= len(victims)
        self._bytes -= freed
        self._dropped_messages += len(victims)
        self._dropped_bytes += freed
        by_epoch: dict[int, list[tuple[int, int, str, int, float, int]]] = {}
        for v in victims:
            by_epoch.setdefault(v[0], []).append(v)
        for epoch, rows in sorted(by_epoch.items()):
            lost = pb.DataLost(
                boot_epoch=epoch,
                reason=reason,  # type: ignore[arg-type]  # an int is a LossReason value
                ooi_batches=sum(1 for r in rows if r[2] == "ooi_batch"),
                oois=sum(r[3] for r in rows if r[2] == "ooi_batch"),
                events=sum(r[3] for r in rows if r[2] == "event_batch"),
                other_messages=sum(1 for r in rows if r[2] not in ("ooi_batch", "event_batch")),
                bytes=sum(r[5] for r in rows),
                first_sensor_time_s=min(r[4] for r in rows),
                last_sensor_time_s=max(r[4] for r in rows),
            )
            for first, last in _ranges([r[1] for r in rows]):
                lost.seq_ranges.add(first=first, last=last)
            self._store(lost, max(r[4] for r in rows), None)

    # -- reading and acknowledging ------------------------------------------------------

    def unsent(self, after: tuple[int, int] | None, limit: int) -> list[OutboxMessage]:
        """Up to ``limit`` messages after ``(boot_epoch, seq)`` (None: from the start), in order."""
        with self._lock:
            if after is None:
                rows = self._db.execute(
                    "SELECT boot_epoch, seq, kind, data FROM messages "
                    "ORDER BY boot_epoch, seq LIMIT ?",
                    (limit,),
                ).fetchall()
            else:
                rows = self._db.execute(
                    "SELECT boot_epoch, seq, kind, data FROM messages "
                    "WHERE (boot_epoch, seq) > (?, ?) ORDER BY boot_epoch, seq LIMIT ?",
                    (*after, limit),
                ).fetchall()
        return [OutboxMessage(int(e), int(s), str(k), bytes(d)) for e, s, k, d in rows]

    def ack(self, boot_epoch: int, seq: int) -> int:
        """Delete every message of ``boot_epoch`` up to ``seq``; returns how many went."""
        with self._lock:
            row = self._db.execute(
                "SELECT count(*), coalesce(sum(nbytes), 0) FROM messages "
                "WHERE boot_epoch = ? AND seq <= ?",
                (boot_epoch, seq),
            ).fetchone()
            if not row[0]:
                return 0
            self._db.execute(
                "DELETE FROM messages WHERE boot_epoch = ? AND seq <= ?", (boot_epoch, seq)
            )
            self._count -= int(row[0])
            self._bytes -= int(row[1])
            return int(row[0])

    def stats(self) -> OutboxStats:
        """Messages and bytes waiting, the limit, and what was dropped since opening."""
        with self._lock:
            return OutboxStats(
                self._count,
                self._bytes,
                self.capacity_bytes,
                self._dropped_messages,
                self._dropped_bytes,
            )

    def __len__(self) -> int:
        return self._count

    def close(self) -> None:
        """Close the file (safe to call twice)."""
        with self._lock, contextlib.suppress(sqlite3.Error):  # a broken connection
            self._db.close()

    def __enter__(self) -> Outbox:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
