"""A throw-away PostgreSQL cluster for tests: ``initdb`` + ``pg_ctl`` in a temp folder.

Both refuse to run as root, so as root they run as the ``postgres`` user (the Debian
package creates it) on a folder chowned to it. Bound to 127.0.0.1 on a free port, trust
authentication, stopped (``pg_ctl stop -m immediate``) afterwards.
"""

from __future__ import annotations

import glob
import os
import pwd
import shutil
import socket
import subprocess
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def _bin(name: str) -> str | None:
    found = sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{name}"))
    return found[-1] if found else shutil.which(name)


def postgres_missing() -> str | None:
    """Why no test cluster can be started here, or None."""
    if _bin("initdb") is None or _bin("pg_ctl") is None:
        return "PostgreSQL server binaries (initdb, pg_ctl) are not installed: make system-deps"
    if os.geteuid() == 0:
        try:
            pwd.getpwnam("postgres")
        except KeyError:
            return "running as root and there is no 'postgres' user to run initdb as"
    try:
        import psycopg  # noqa: F401
    except ImportError:
        return "psycopg is not installed (the central extra)"
    return None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class PgCluster:
    def __init__(self, root: Path, port: int, run_as: list[str]) -> None:
        self.root, self.port, self._run_as = root, port, run_as
        self.data = root / "data"

    @property
    def url(self) -> str:
        return f"postgresql+psycopg://postgres@127.0.0.1:{self.port}/postgres"

    def _run(self, *args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [*self._run_as, *args], check=check, capture_output=True, text=True, timeout=60
        )

    def new_database(self) -> str:
        """A fresh empty database in the cluster; returns its URL."""
        import uuid

        import psycopg

        name = "t_" + uuid.uuid4().hex[:12]
        with psycopg.connect(
            f"host=127.0.0.1 port={self.port} user=postgres dbname=postgres", autocommit=True
        ) as conn:
            conn.execute(f"CREATE DATABASE {name}")
        return f"postgresql+psycopg://postgres@127.0.0.1:{self.port}/{name}"

    def start(self) -> None:
        self._run(
            _bin("pg_ctl") or "pg_ctl", "-D", str(self.data), "-l", str(self.root / "log"),
            "-w", "-t", "30", "-o",
            f"-p {self.port} -h 127.0.0.1 -k {self.root} -c fsync=off", "start",
        )  # fmt: skip

    def stop(self) -> None:
        self._run(
            _bin("pg_ctl") or "pg_ctl", "-D", str(self.data), "-w", "-m", "immediate", "stop",
            check=False,
        )  # fmt: skip


@contextmanager
def postgres_cluster() -> Iterator[PgCluster]:
    root = Path(tempfile.mkdtemp(prefix="thermokit-pg-"))
    run_as: list[str] = []
    if os.geteuid() == 0:
        pw = pwd.getpwnam("postgres")
        os.chown(root, pw.pw_uid, pw.pw_gid)
        run_as = ["runuser", "-u", "postgres", "--"]
    cluster = PgCluster(root, free_port(), run_as)
    cluster._run(
        _bin("initdb") or "initdb", "-D", str(cluster.data), "-U", "postgres",
        "--auth=trust", "-E", "UTF8", "--no-sync",
    )  # fmt: skip
    cluster.start()
    try:
        yield cluster
    finally:
        cluster.stop()
        shutil.rmtree(root, ignore_errors=True)
