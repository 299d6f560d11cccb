"""The JetStream scale-out: node → gateway → 3-server JetStream cluster → 2 workers → PostgreSQL.

Real servers: a throw-away PostgreSQL cluster, three ``nats-server`` processes clustered on
127.0.0.1, the gateway and the workers as ``thermokit central`` child processes, a real
:class:`~thermokit.transport.NodeLink` with its on-disk outbox. One NATS server is SIGKILLed
mid-stream and one worker is SIGKILLed too; every event must be stored exactly once.
"""

from __future__ import annotations

import shutil
import signal
import time
from pathlib import Path

import pytest

from tests.apps.central._nats import (
    bus_child,
    event_batch,
    nats_cluster,
    nats_missing,
    stop_children,
    wait_file,
)
from tests.store._postgres import postgres_cluster, postgres_missing
from thermokit import InvalidInputError
from thermokit.apps.central import Gateway, GatewayConfig, IngestWorker, WorkerConfig
from thermokit.apps.central._bus import parse_servers
from thermokit.apps.central._service import prepare_keys
from thermokit.transport import NodeLink, Outbox, load_keypair, new_keypair

missing = nats_missing() or postgres_missing()


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_server_urls_and_options_are_checked() -> None:
    assert parse_servers("nats://a:1, nats://b:2") == ["nats://a:1", "nats://b:2"]
    with pytest.raises(InvalidInputError, match="nats://"):
        parse_servers("a:4222")
    with pytest.raises(InvalidInputError, match="at least one"):
        parse_servers("")
    with pytest.raises(InvalidInputError, match="--replicas"):
        Gateway(GatewayConfig(bind="tcp://127.0.0.1:1", nats=["nats://x:1"], replicas=7))
    with pytest.raises(InvalidInputError, match="--batch"):
        IngestWorker(WorkerConfig(nats=["nats://x:1"], db="sqlite:///x", batch=0))
    from typer.testing import CliRunner

    from thermokit.cli import app

    res = CliRunner().invoke(app, ["central", "worker", "--nats", "localhost:4222", "--db", "x"])
    assert isinstance(res.exception, InvalidInputError) and "nats://" in str(res.exception)


@pytest.mark.skipif(missing is not None, reason=str(missing))
def test_cluster_loses_and_doubles_nothing_when_a_server_and_a_worker_die(tmp_path: Path):
    n_events = 300
    with postgres_cluster() as pg, nats_cluster(3) as nats:
        db = pg.new_database()
        keys = tmp_path / "central-keys"
        prepare_keys(keys)
        node = new_keypair("node-a", tmp_path / "node-keys")
        shutil.copy(tmp_path / "node-keys" / "node-a.key", keys / "nodes" / "node-a.key")
        bind = f"tcp://127.0.0.1:{_free_port()}"
        logs = {n: tmp_path / f"{n}.log" for n in ("gateway", "w1", "w2")}
        gw = bus_child("gateway", {"bind": bind, "nats": nats.urls, "keys": str(keys),
                                "replicas": 3, "ready_file": str(tmp_path / "gw.ready")},
                    logs["gateway"])  # fmt: skip
        workers = {
            w: bus_child(
                "worker",
                {
                    "nats": nats.urls,
                    "db": db,
                    "replicas": 3,
                    "name": w,
                    "ack_wait_s": 2.0,
                    "ready_file": str(tmp_path / f"{w}.ready"),
                },
                logs[w],
            )
            for w in ("w1", "w2")
        }
        procs = [gw, *workers.values()]
        try:
            wait_file(tmp_path / "gw.ready", gw, logs["gateway"])
            for w, p in workers.items():
                wait_file(tmp_path / f"{w}.ready", p, logs[w])
            outbox = Outbox(tmp_path / "outbox.sqlite", "node-a", durable=False)
            server = load_keypair(keys / "central.key_secret")
            link = NodeLink(bind, outbox, node, server.public).start()
            for k in range(n_events):
                link.send(event_batch(k), float(k))
                if k == n_events // 3:
                    nats.kill(1)  # one of the three JetStream servers dies mid-stream
                if k == n_events // 2:
                    workers["w2"].send_signal(signal.SIGKILL)  # and one worker
                time.sleep(0.005)
            assert link.wait_drained(60), "the gateway never acknowledged everything"
            link.close()
            outbox.close()
            # the surviving worker drains the stream (w2's unacked messages come back)
            from thermokit.store import Store

            store = Store(db)
            deadline = time.monotonic() + 60
            while store.counts()["events"] < n_events and time.monotonic() < deadline:
                time.sleep(0.2)
            rows = store.events(limit=10 * n_events)
            store.close()
        finally:
            stop_children(procs)
        keys_seen = [(r["node_id"], r["boot_epoch"], r["seq"]) for r in rows]
        assert len(keys_seen) == n_events, (len(keys_seen), logs["w1"].read_text()[-2000:])
        assert len(set(keys_seen)) == n_events  # nothing doubled
        assert sorted(s for _, _, s in keys_seen) == list(range(1, n_events + 1))  # nothing lost
        assert gw.returncode == 0 and workers["w1"].returncode == 0
