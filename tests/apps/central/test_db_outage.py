"""The database going away under a running central: no Ack until stored, nothing lost."""

from __future__ import annotations

import shutil
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("sqlalchemy")

from tests.store._postgres import postgres_cluster, postgres_missing
from thermokit.apps.central import CentralConfig, CentralService
from thermokit.store import Store
from thermokit.transport import NodeLink, Outbox, load_keypair, new_keypair, pb


def _event(i: int) -> pb.EventBatch:
    b = pb.EventBatch()
    b.events.add(kind=pb.EVENT_KIND_ENTER, time_s=float(i), track_id=i, rule="z", frame="site")
    return b


@pytest.mark.skipif(postgres_missing() is not None, reason=str(postgres_missing()))
def test_postgres_restart_under_a_running_central(tmp_path: Path):
    keys = tmp_path / "keys"
    node = new_keypair("node-a", tmp_path / "node")
    (keys / "nodes").mkdir(parents=True)
    shutil.copy(tmp_path / "node" / "node-a.key", keys / "nodes" / "node-a.key")
    with postgres_cluster() as pg:
        url = pg.new_database()
        svc = CentralService(CentralConfig(db=url, bind="tcp://127.0.0.1:0", keys=keys))
        ready = threading.Event()
        thread = threading.Thread(
            target=svc.run, kwargs={"handle_signals": False, "ready": lambda _s: ready.set()},
            daemon=True,
        )  # fmt: skip
        thread.start()
        assert ready.wait(30) and svc.link is not None
        server = load_keypair(keys / "central.key_secret")
        try:
            with (
                Outbox(tmp_path / "ob.sqlite", "node-a", durable=False) as ob,
                NodeLink(svc.link.endpoint, ob, node, server.public) as link,
            ):
                link.send(_event(1), 1.0)
                assert link.wait_drained(15)
                pg.stop()  # the database goes away
                for i in range(2, 12):
                    link.send(_event(i), float(i))
                time.sleep(2.0)
                assert len(ob) == 10  # nothing acknowledged while it cannot be stored
                assert svc.counters["db_retries"] > 0
                pg.start()  # ... and comes back
                assert link.wait_drained(30)
        finally:
            svc.stop_event.set()
            thread.join(10)
        with Store(url) as store:
            assert [e["track_id"] for e in store.events()] == list(range(1, 12))
