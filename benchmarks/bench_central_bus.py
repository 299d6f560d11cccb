"""The JetStream path (#20 item 4): throughput and loss with 1 and 2 ingest workers.

Set-up per run, all real and on 127.0.0.1: a throw-away PostgreSQL cluster (a fresh database
per run), a fresh 3-server ``nats-server`` cluster (stream with 3 replicas), one gateway and
W ingest workers as child processes, ``--nodes`` real node links (CurveZMQ, on-disk outboxes)
sending ``--events`` single-event batches in all, as fast as their windows allow.

Measured per run: events/s, events lost and doubled in the store (against what the nodes
sent), and the CPU seconds of the gateway and the workers. Runs:

1. **backlog, W = 1 and W = 2** — the nodes fill the stream through the gateway first (the
   workers are not running), then the workers start and drain it: events/s from the
   workers' start to the last event stored. The ratio W = 2 / W = 1 is the scaling figure
   (on this 2-core machine three NATS servers, PostgreSQL and the workers share the cores).
2. **end to end, W = 1** — first send → last event stored, nodes sending as fast as their
   windows allow (the node side, one SQLite outbox insert per message, is the limit here).
3. **end to end, W = 2, one of the three NATS servers SIGKILLed** shortly after the start:
   loss and duplicates must be 0.

    python -m benchmarks.bench_central_bus [--events 10000] [--nodes 4]

Needs ``nats-server`` and PostgreSQL's server binaries (``make test`` installs both).
Writes ``benchmarks/results/bench_central_bus.json``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from tests.apps.central._nats import (
    bus_child,
    event_batch,
    nats_cluster,
    nats_missing,
    stop_children,
    wait_file,
)
from tests.store._postgres import postgres_cluster, postgres_missing

from benchmarks._common import write_result
from thermokit.apps.central._service import prepare_keys
from thermokit.store import Store
from thermokit.transport import NodeLink, Outbox, load_keypair, new_keypair


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _cpu_s(pid: int) -> float:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / 100.0  # utime + stime, clock ticks
    except (OSError, IndexError, ValueError):
        return float("nan")


def run(
    pg: Any, workers: int, events: int, nodes: int, kill_server: bool, backlog: bool = False
) -> dict[str, Any]:
    """One run; ``backlog``: the workers start only once everything is in the stream."""
    root = Path(tempfile.mkdtemp(prefix="thermokit-bench-bus-"))
    try:
        with nats_cluster(3) as nats:
            db = pg.new_database()
            Store(db).close()  # the schema, before the workers race to create it
            keys = root / "central-keys"
            prepare_keys(keys)
            bind = f"tcp://127.0.0.1:{_free_port()}"
            made = []  # the nodes' keys go into the allow-list before the gateway binds
            for n in range(nodes):
                pair = new_keypair(f"node-{n}", root / "node-keys")
                shutil.copy(root / "node-keys" / f"node-{n}.key", keys / "nodes" / f"node-{n}.key")
                made.append((pair, Outbox(root / f"outbox-{n}.sqlite", f"node-{n}", durable=False)))
            gw = bus_child("gateway", {"bind": bind, "nats": nats.urls, "keys": str(keys),
                                    "replicas": 3, "ready_file": str(root / "gw.ready")},
                        root / "gateway.log")  # fmt: skip

            def start_workers() -> list[subprocess.Popen[bytes]]:
                return [
                    bus_child(
                        "worker",
                        {"nats": nats.urls, "db": db, "replicas": 3, "name": f"w{i}",
                         "ready_file": str(root / f"w{i}.ready")},
                        root / f"w{i}.log",
                    )
                    for i in range(workers)
                ]  # fmt: skip

            ws = [] if backlog else start_workers()
            procs = [gw, *ws]
            try:
                wait_file(root / "gw.ready", gw, root / "gateway.log", 90)
                for i, w in enumerate(ws):
                    wait_file(root / f"w{i}.ready", w, root / f"w{i}.log", 90)
                server = load_keypair(keys / "central.key_secret")
                links = [(NodeLink(bind, ob, pair, server.public).start(), ob) for pair, ob in made]
                cpu0 = {p.pid: _cpu_s(p.pid) for p in procs}
                per_node = events // nodes
                t0 = time.perf_counter()

                def send(link: NodeLink, offset: int) -> None:
                    for k in range(per_node):
                        link.send(event_batch(offset + k), float(k))

                threads = [threading.Thread(target=send, args=(ln, i * per_node))
                           for i, (ln, _) in enumerate(links)]  # fmt: skip
                for th in threads:
                    th.start()
                if kill_server:
                    time.sleep(0.5)
                    nats.kill(1)
                for th in threads:
                    th.join()
                sent = per_node * nodes
                if backlog:  # everything acknowledged = everything in the stream
                    assert all(ln.wait_drained(120) for ln, _ in links), "gateway stalled"
                    ws = start_workers()
                    procs += ws
                    for i, w in enumerate(ws):
                        wait_file(root / f"w{i}.ready", w, root / f"w{i}.log", 90)
                    cpu0.update({w.pid: _cpu_s(w.pid) for w in ws})
                    t0 = time.perf_counter()
                store = Store(db)
                deadline = time.monotonic() + 300
                while store.counts()["events"] < sent and time.monotonic() < deadline:
                    time.sleep(0.05)
                wall = time.perf_counter() - t0
                rows = store.events(limit=10 * sent)
                store.close()
                cpu = {p.pid: _cpu_s(p.pid) - cpu0[p.pid] for p in procs}
                drained = all(ln.wait_drained(30) for ln, _ in links)
                for ln, ob in links:
                    ln.close()
                    ob.close()
            finally:
                stop_children(procs)
        ids = [(r["node_id"], r["seq"]) for r in rows]
        return {
            "workers": workers,
            "nats_server_killed": kill_server,
            "mode": "backlog (workers drain a full stream)" if backlog else "end to end",
            "events_sent": sent,
            "events_stored": len(ids),
            "lost": sent - len(set(ids)),
            "duplicates": len(ids) - len(set(ids)),
            "outboxes_drained": drained,
            "wall_s": round(wall, 3),
            "events_per_s": round(sent / wall, 1),
            "cpu_s": {
                "gateway": round(cpu[gw.pid], 2),
                "workers": [round(cpu[w.pid], 2) for w in ws],
            },
        }
    finally:
        shutil.rmtree(root, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--events", type=int, default=10000)
    ap.add_argument("--nodes", type=int, default=4)
    args = ap.parse_args()
    missing = nats_missing() or postgres_missing()
    if missing:
        raise SystemExit(f"cannot run: {missing}")
    result: dict[str, Any] = {"events": args.events, "nodes": args.nodes, "nats_servers": 3,
                              "replicas": 3, "runs": []}  # fmt: skip
    with postgres_cluster() as pg:
        plan = ((1, False, True), (2, False, True), (1, False, False), (2, True, False))
        for workers, kill, backlog in plan:
            r = run(pg, workers, args.events, args.nodes, kill, backlog)
            print(json.dumps(r), flush=True)
            result["runs"].append(r)
    one, two = result["runs"][0], result["runs"][1]
    result["backlog_events_per_s"] = {"1_worker": one["events_per_s"],
                                      "2_workers": two["events_per_s"]}  # fmt: skip
    result["throughput_ratio_2_vs_1_workers"] = round(two["events_per_s"] / one["events_per_s"], 3)
    result["lost_total"] = sum(r["lost"] for r in result["runs"])
    result["duplicates_total"] = sum(r["duplicates"] for r in result["runs"])
    write_result("bench_central_bus", result)
    print(json.dumps({k: v for k, v in result.items() if k != "runs"}, indent=1))


if __name__ == "__main__":
    main()
