"""The central unit's store: SQLAlchemy 2 over SQLite (WAL, embedded default) or PostgreSQL.

- :class:`Store` — open by URL (``sqlite:///PATH``, ``postgresql+psycopg://…``), migrate the
  schema (:data:`SCHEMA_VERSION`, ``schema_version`` table), :meth:`Store.ingest` a batch of
  checked envelopes in one transaction and get the Acks to send after the commit; read
  back events (time range, node, kind), OOIs, latest live positions, the node registry and
  health, DataLost reports; the dashboard's event pages (:meth:`Store.event_page`) and
  the operator's acknowledgements (:meth:`Store.acknowledge`, schema version 2).
- :data:`tables` — the SQLAlchemy ``MetaData`` (documented in ``docs/central.md``).

Needs the ``central`` extra (``sqlalchemy``, ``psycopg`` for PostgreSQL).
"""

from thermokit.store._migrations import MIGRATIONS, SCHEMA_VERSION, SchemaError, migrate
from thermokit.store._schema import metadata as tables
from thermokit.store._store import (
    IngestResult,
    Store,
    StoreUnavailableError,
    UnknownEventError,
    wait_for,
)

__all__ = [
    "MIGRATIONS",
    "SCHEMA_VERSION",
    "IngestResult",
    "SchemaError",
    "Store",
    "StoreUnavailableError",
    "UnknownEventError",
    "migrate",
    "tables",
    "wait_for",
]
