"""The central unit's store: SQLAlchemy 2 over SQLite (WAL, embedded default) or PostgreSQL.

- :class:`Store` — open by URL (``sqlite:///PATH``, ``postgresql+psycopg://…``), migrate the
  schema (:data:`SCHEMA_VERSION`, ``schema_version`` table), :meth:`Store.ingest` a batch of
  checked envelopes in one transaction and get the Acks to send after the commit; read
  back events (time range, node, kind), OOIs, latest live positions, the node registry and
  health, DataLost reports.
- :data:`tables` — the SQLAlchemy ``MetaData`` (documented in ``docs/central.md``).

Needs the ``central`` extra (``sqlalchemy``, ``psycopg`` for PostgreSQL).
"""

from thermokit.store._migrations import MIGRATIONS, SCHEMA_VERSION, SchemaError, migrate
from thermokit.store._schema import metadata as tables
from thermokit.store._store import IngestResult, Store, StoreUnavailableError, wait_for

__all__ = [
    "MIGRATIONS",
    "SCHEMA_VERSION",
    "IngestResult",
    "SchemaError",
    "Store",
    "StoreUnavailableError",
    "migrate",
    "tables",
    "wait_for",
]
