from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("sqlalchemy")

from tests.store._postgres import PgCluster, postgres_cluster, postgres_missing


@pytest.fixture(scope="session")
def pg_cluster() -> Iterator[PgCluster]:
    why = postgres_missing()
    if why:
        pytest.skip(why)
    with postgres_cluster() as cluster:
        yield cluster


@pytest.fixture(params=["sqlite", "postgresql"])
def store_url(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    """A new empty store on each database this machine has (PostgreSQL: a temp cluster)."""
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'central.sqlite'}"
    cluster = request.getfixturevalue("pg_cluster")
    return cluster.new_database()
