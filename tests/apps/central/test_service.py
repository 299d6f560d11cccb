"""The central service: HTTP API with login, the ingest loop, SIGTERM, two centrals on a port."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

pytest.importorskip("fastapi")
pytest.importorskip("uvicorn")

from thermokit.apps.central import CentralConfig, CentralService
from thermokit.transport import NodeLink, Outbox, load_keypair, new_keypair, pb

ROOT = Path(__file__).resolve().parents[3]


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _request(url: str, *, data: dict | None = None, token: str | None = None):
    req = urllib.request.Request(url, data=json.dumps(data).encode() if data else None)
    if data is not None:
        req.add_header("Content-Type", "application/json")
    if token:
        req.add_header("Authorization", f"Bearer {token}")
    try:
        with urllib.request.urlopen(req, timeout=10) as resp:
            return resp.status, json.loads(resp.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read() or b"null")


def _wait(cond, timeout_s: float = 15.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


@pytest.fixture
def service(tmp_path: Path):
    keys = tmp_path / "keys"
    node = new_keypair("node-a", tmp_path / "node")
    (keys / "nodes").mkdir(parents=True)
    shutil.copy(tmp_path / "node" / "node-a.key", keys / "nodes" / "node-a.key")
    http = f"127.0.0.1:{_port()}"
    svc = CentralService(
        CentralConfig(
            db=f"sqlite:///{tmp_path / 'c.sqlite'}", bind="tcp://127.0.0.1:0", http=http, keys=keys
        )
    )
    ready = threading.Event()
    thread = threading.Thread(
        target=svc.run, kwargs={"handle_signals": False, "ready": lambda _s: ready.set()},
        daemon=True,
    )  # fmt: skip
    thread.start()
    assert ready.wait(30)
    assert _wait(lambda: _request(f"http://{http}/api/events")[0] == 401)
    yield svc, f"http://{http}", node, keys
    svc.stop_event.set()
    thread.join(10)


def test_api_needs_a_login_and_shows_what_a_node_sent(service, tmp_path):
    svc, base, node, keys = service
    status, body = _request(f"{base}/api/events")
    assert status == 401 and "log in" in body["detail"]
    assert _request(f"{base}/api/nodes")[0] == 401
    assert _request(f"{base}/api/events", token="forged")[0] == 401
    status, body = _request(f"{base}/api/login", data={"username": "operator", "password": "x"})
    assert status == 401 and body["detail"] == "wrong user name or password"
    password = (keys / "operator.password").read_text().strip()
    status, body = _request(
        f"{base}/api/login", data={"username": "operator", "password": password}
    )
    assert status == 200
    token = body["token"]

    server = load_keypair(keys / "central.key_secret")
    assert svc.link is not None
    with (
        Outbox(tmp_path / "ob.sqlite", "node-a", durable=False) as ob,
        NodeLink(svc.link.endpoint, ob, node, server.public) as link,
    ):
        batch = pb.EventBatch()
        batch.events.add(kind=pb.EVENT_KIND_CROSS, time_s=1.0, track_id=5, rule="gate",
                             frame="site")  # fmt: skip
        link.send(batch, 1.0)
        assert link.wait_drained(15)  # acknowledged = committed
    status, events = _request(f"{base}/api/events?node_id=node-a&kind=cross", token=token)
    assert status == 200
    assert [(e["node_id"], e["kind"], e["track_id"]) for e in events] == [("node-a", "cross", 5)]
    status, nodes = _request(f"{base}/api/nodes", token=token)
    assert status == 200 and [n["node_id"] for n in nodes] == ["node-a"]
    status, st = _request(f"{base}/api/status", token=token)
    assert status == 200 and st["counts"]["events"] == 1 and st["stored"] == 1
    assert _request(f"{base}/api/events?limit=0", token=token)[0] == 422


def _serve(tmp_path: Path, bind: str, http: str, name: str) -> subprocess.Popen[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    return subprocess.Popen(
        [sys.executable, "-c", "from thermokit.cli import main; main()", "central", "serve",
         "--db", f"sqlite:///{tmp_path / 'c.sqlite'}", "--bind", bind, "--http", http,
         "--keys", str(tmp_path / "keys"), "--ready-file", str(tmp_path / f"{name}.ready")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip


def test_cli_serve_refuses_a_port_in_use_and_stops_on_sigterm(tmp_path):
    bind, http = f"tcp://127.0.0.1:{_port()}", f"127.0.0.1:{_port()}"
    first = _serve(tmp_path, bind, http, "first")
    try:
        assert _wait(lambda: (tmp_path / "first.ready").exists() or first.poll() is not None, 90)
        assert first.poll() is None, first.communicate()
        second = _serve(tmp_path, bind, f"127.0.0.1:{_port()}", "second")
        _, err = second.communicate(timeout=90)
        assert second.returncode == 2
        assert "in use" in err and "another central" in err
        from thermokit.transport import LinkError

        third = CentralService(  # the HTTP port is taken: refused before anything is bound
            CentralConfig(db=f"sqlite:///{tmp_path / 'c.sqlite'}",
                          bind=f"tcp://127.0.0.1:{_port()}", http=http, keys=tmp_path / "keys")
        )  # fmt: skip
        with pytest.raises(LinkError, match="--http"):
            third.start()
        first.send_signal(signal.SIGTERM)
        _, err = first.communicate(timeout=30)
        assert first.returncode == 0, err
        assert "central stopped" in err
    finally:
        if first.poll() is None:
            first.kill()
