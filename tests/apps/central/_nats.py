"""Throw-away NATS JetStream servers for tests: one server or a cluster on 127.0.0.1.

Debian's ``nats-server`` (the Makefile installs it), each server with its own store folder,
stopped (SIGTERM, then SIGKILL) afterwards.
"""

from __future__ import annotations

import asyncio
import shutil
import socket
import subprocess
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path


def nats_missing() -> str | None:
    """Why no server can be started here, or None."""
    if shutil.which("nats-server") is None:
        return "nats-server is not installed (make test installs Debian's nats-server)"
    try:
        import nats  # noqa: F401
    except ImportError:
        return "nats-py is not installed (the central extra)"
    return None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class NatsCluster:
    root: Path
    ports: list[int]
    cluster_ports: list[int]
    procs: list[subprocess.Popen[bytes] | None] = field(default_factory=list)

    @property
    def urls(self) -> list[str]:
        return [f"nats://127.0.0.1:{p}" for p in self.ports]

    def _config(self, i: int) -> Path:
        routes = ", ".join(
            f"nats-route://127.0.0.1:{p}" for j, p in enumerate(self.cluster_ports) if j != i
        )
        cluster = (
            f"cluster {{ name: tk, host: 127.0.0.1, port: {self.cluster_ports[i]}, "
            f"routes: [{routes}] }}"
            if len(self.ports) > 1
            else ""
        )
        text = (
            f"server_name: tk{i}\nhost: 127.0.0.1\nport: {self.ports[i]}\n"
            f'jetstream {{ store_dir: "{self.root / f"js{i}"}", max_memory_store: 64MB, '
            f"max_file_store: 2GB }}\n{cluster}\n"
        )
        path = self.root / f"nats{i}.conf"
        path.write_text(text, encoding="utf-8")
        return path

    def start(self, i: int) -> None:
        log = (self.root / f"nats{i}.log").open("ab")
        self.procs[i] = subprocess.Popen(
            ["nats-server", "-c", str(self._config(i))], stdout=log, stderr=subprocess.STDOUT
        )

    def kill(self, i: int) -> None:
        p = self.procs[i]
        if p is not None:
            p.kill()
            p.wait(timeout=10)
            self.procs[i] = None

    def stop(self) -> None:
        for p in self.procs:
            if p is not None and p.poll() is None:
                p.terminate()
        for i, p in enumerate(self.procs):
            if p is not None:
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                self.procs[i] = None

    def wait_ready(self, timeout_s: float = 30.0) -> None:
        """Until JetStream answers on every server (the cluster has a meta leader)."""

        async def quiet(_exc: Exception) -> None:  # refused while a server starts: expected
            return None

        async def ready() -> None:
            import nats

            for url in self.urls:
                deadline = time.monotonic() + timeout_s
                while True:
                    try:
                        nc = await nats.connect(
                            url, connect_timeout=1, allow_reconnect=False, error_cb=quiet
                        )
                        try:
                            await nc.jetstream().account_info()
                            break
                        finally:
                            await nc.close()
                    except Exception:
                        if time.monotonic() > deadline:
                            raise
                        await asyncio.sleep(0.25)

        asyncio.run(ready())


@contextmanager
def nats_cluster(servers: int = 3) -> Iterator[NatsCluster]:
    root = Path(tempfile.mkdtemp(prefix="thermokit-nats-"))
    c = NatsCluster(root, [_free_port() for _ in range(servers)],
                    [_free_port() for _ in range(servers)], [None] * servers)  # fmt: skip
    try:
        for i in range(servers):
            c.start(i)
        c.wait_ready()
        yield c
    finally:
        c.stop()
        shutil.rmtree(root, ignore_errors=True)


def bus_child(kind: str, config: dict[str, object], log: Path) -> subprocess.Popen[bytes]:
    """A gateway or worker child: ``central gateway|worker`` without the CLI's imports."""
    import json
    import sys

    return subprocess.Popen(
        [sys.executable, "-c",
         "import sys; from thermokit.apps.central._bus import run_json; run_json(*sys.argv[1:])",
         kind, json.dumps(config)],
        stdout=log.open("ab"), stderr=subprocess.STDOUT,
    )  # fmt: skip


def wait_file(path: Path, proc: subprocess.Popen[bytes], log: Path, timeout_s: float = 60) -> None:
    """Until a child writes its ready file (fails with the child's log when it dies)."""
    deadline = time.monotonic() + timeout_s
    while not path.exists():
        if proc.poll() is not None or time.monotonic() > deadline:
            raise AssertionError(f"{path.name} never appeared:\n{log.read_text()[-3000:]}")
        time.sleep(0.1)


def stop_children(procs: list[subprocess.Popen[bytes]], timeout_s: float = 20) -> None:
    """SIGTERM every child still running, wait, SIGKILL what does not stop."""
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            p.kill()


def event_batch(k: int) -> object:
    """The k-th test event: one ``enter`` per ``EventBatch``, as a node sends it."""
    from thermokit.transport import pb

    batch = pb.EventBatch()
    ev = batch.events.add(
        kind=pb.EVENT_KIND_ENTER, time_s=float(k), track_id=k + 1, rule="gate", frame="site",
        object_class=pb.OBJECT_CLASS_PERSON,
    )  # fmt: skip
    ev.position.x_m, ev.position.y_m = float(k % 17), float(k % 5)
    return batch
