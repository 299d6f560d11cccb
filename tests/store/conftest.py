from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.store._postgres import PgCluster, postgres_cluster, postgres_missing


@pytest.fixture(scope="session")
def pg_cluster() -> Iterator[PgCluster]:
    why = postgres_missing()
    if why:
        pytest.skip(why)
    with postgres_cluster() as cluster:
        yield cluster
