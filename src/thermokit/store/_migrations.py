"""Schema versions of the central store: a ``schema_version`` table and ordered migrations.

Not Alembic: the store is created by the application, on SQLite and PostgreSQL alike, with
no migration scripts folder or ``alembic.ini`` to ship and find at run time; an ordered
list of Python functions, each run in one transaction with the version bump, is all it
needs (and it is tested on both databases). Add a migration by appending a function to
:data:`MIGRATIONS`; never edit a released one.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from sqlalchemy import Connection, Engine, inspect, select

from thermokit._errors import ThermokitError
from thermokit.store import _schema as s


class SchemaError(ThermokitError):
    """The database's schema is newer than this code, or not a thermokit store."""


def _v1(conn: Connection) -> None:
    """Version 1: every table of ``_schema``."""
    s.metadata.create_all(conn)


def _v2(conn: Connection) -> None:
    """Version 2: ``acknowledgements`` (who acknowledged which event, when).

    ``_v1`` builds every table of the current ``_schema``, so on a new database the table
    exists already; an upgraded version-1 database gets it here.
    """
    s.acknowledgements.create(conn, checkfirst=True)


#: Migration i + 1 brings the schema from version i to i + 1.
MIGRATIONS: list[Callable[[Connection], None]] = [_v1, _v2]
#: The version this code writes and reads.
SCHEMA_VERSION = len(MIGRATIONS)


def current_version(conn: Connection) -> int:
    """The database's schema version; 0 for an empty database."""
    if not inspect(conn).has_table("schema_version"):
        if inspect(conn).get_table_names():
            raise SchemaError(
                "the database has tables but no schema_version: it is not a thermokit "
                "store; give another --db URL"
            )
        return 0
    row = conn.execute(select(s.schema_version.c.version)).first()
    return 0 if row is None else int(row[0])


def migrate(engine: Engine) -> int:
    """Bring the database to :data:`SCHEMA_VERSION`; returns the version it was at.

    Raises
    ------
    SchemaError
        The database is at a newer version (update thermokit) or is not a store.
    """
    with engine.begin() as conn:
        start = current_version(conn)
    if start > SCHEMA_VERSION:
        raise SchemaError(
            f"the store is at schema version {start}, this thermokit reads up to "
            f"{SCHEMA_VERSION}: update thermokit"
        )
    for version in range(start, SCHEMA_VERSION):
        with engine.begin() as conn:
            MIGRATIONS[version](conn)
            conn.execute(s.schema_version.delete())
            conn.execute(
                s.schema_version.insert().values(
                    version=version + 1, migrated_unix_ns=time.time_ns()
                )
            )
    return start
