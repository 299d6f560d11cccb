"""Central ingest: batched transactions with acks vs a naive one-commit-per-event insert.

Claim (issue #20): ≥ 20 000 events/s sustained *with acks* on one core, SQLite, and ≥ 20×
a naive insert that commits every event, in the same run; the PostgreSQL figure too.

What is timed, per event (one event per ``EventBatch``, as a thermokit node sends them,
16 nodes interleaved): decoding and checking the envelope (``decode_envelope``), the
de-duplication check, storing the message and its event row, and encoding the node's
cumulative Ack — in the batched path ``Store.ingest`` over batches of ``--batch``
envelopes (one transaction each, ``executemany``) plus ``encode_ack`` per node and batch;
in the naive path the same decode, then one transaction per event (insert the message row,
insert the event row, commit) and one Ack per event. Both on the same SQLite settings (WAL,
``synchronous=FULL``: an acknowledged event survives a power loss) on a new file each run.
Median of 5 runs after a warm-up; the naive path runs on fewer events (it is slow), its
rate is per event all the same.

Run: ``python -m benchmarks.bench_central_ingest [--quick] [--pg-url URL]``; without
``--pg-url`` a throw-away PostgreSQL cluster is started when the server binaries are
installed (``tests/store/_postgres.py``). Writes ``benchmarks/results/bench_central_ingest.json``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmarks._common import write_result
from thermokit.store import Store, tables
from thermokit.transport import Incoming, decode_envelope, encode_ack, encode_envelope, pb

NODES = 16


def make_envelopes(n: int) -> list[bytes]:
    out = []
    for i in range(n):
        node = f"node-{i % NODES:02d}"
        seq = i // NODES + 1
        batch = pb.EventBatch()
        ev = batch.events.add(
            kind=pb.EVENT_KIND_ENTER, time_s=seq * 0.1, track_id=seq, rule="gate",
            frame="site", object_class=pb.OBJECT_CLASS_PERSON,
        )  # fmt: skip
        ev.position.x_m, ev.position.y_m = float(i % 37), float(i % 11)
        ev.attributes["dwell_s"].double_value = 1.5
        out.append(
            encode_envelope(batch, node_id=node, boot_epoch=1, seq=seq, sensor_time_s=seq * 0.1)
        )
    return out


def batched(url: str, data: list[bytes], batch: int) -> tuple[float, float]:
    store = Store(url)
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(0, len(data), batch):
        now = time.time_ns()
        incoming = []
        for d in data[k : k + batch]:
            env = decode_envelope(d)
            incoming.append(Incoming(env.node_id, env, len(d), now))
        result = store.ingest(incoming)
        for node, acks in result.acks.items():
            encode_ack(node, acks)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    assert store.counts()["events"] == len(data), "the batched path lost events"
    store.close()
    return len(data) / wall, len(data) / cpu


def naive(url: str, data: list[bytes]) -> tuple[float, float]:
    store = Store(url)  # same engine settings, schema and tables
    m, ev = tables.tables["messages"], tables.tables["events"]
    t0, c0 = time.perf_counter(), time.process_time()
    for d in data:
        env = decode_envelope(d)
        e = env.event_batch.events[0]
        now = time.time_ns()
        with store.engine.begin() as conn:  # one transaction (one commit) per event
            conn.execute(
                m.insert().values(
                    node_id=env.node_id, boot_epoch=env.boot_epoch, seq=env.seq,
                    kind="event_batch", sensor_time_s=env.sensor_time_s,
                    wall_time_unix_ns=env.wall_time_unix_ns, received_unix_ns=now,
                    stored_unix_ns=now, nbytes=len(d),
                )
            )  # fmt: skip
            conn.execute(
                ev.insert().values(
                    node_id=env.node_id, boot_epoch=env.boot_epoch, seq=env.seq, event_index=0,
                    kind="enter", time_s=e.time_s, wall_time_unix_ns=env.wall_time_unix_ns,
                    received_unix_ns=now, track_id=e.track_id, rule=e.rule, frame=e.frame,
                    object_class="person", x_m=e.position.x_m, y_m=e.position.y_m,
                    z_m=e.position.z_m, attributes_json="{}", has_thumbnail=False,
                )
            )  # fmt: skip
        encode_ack(env.node_id, {env.boot_epoch: env.seq})
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    store.close()
    return len(data) / wall, len(data) / cpu


def measure(make_url: Any, n_batched: int, n_naive: int, batch: int, runs: int) -> dict[str, Any]:
    data_b, data_n = make_envelopes(n_batched), make_envelopes(n_naive)
    batched(make_url(), data_b[: max(batch, n_batched // 10)], batch)  # warm-up
    naive(make_url(), data_n[: max(10, n_naive // 10)])
    b = [batched(make_url(), data_b, batch) for _ in range(runs)]
    n = [naive(make_url(), data_n) for _ in range(runs)]
    b_wall = statistics.median(x[0] for x in b)
    n_wall = statistics.median(x[0] for x in n)
    return {
        "batched_events_per_s": round(b_wall),
        "batched_events_per_cpu_s": round(statistics.median(x[1] for x in b)),
        "naive_events_per_s": round(n_wall),
        "naive_events_per_cpu_s": round(statistics.median(x[1] for x in n)),
        "ratio": round(b_wall / n_wall, 1),
        "events_batched": n_batched,
        "events_naive": n_naive,
        "batch": batch,
        "runs": runs,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer events")
    ap.add_argument("--batch", type=int, default=2000, help="envelopes per transaction")
    ap.add_argument("--pg-url", default=None, help="PostgreSQL URL (default: a temp cluster)")
    args = ap.parse_args()
    n_b, n_n = (20_000, 200) if args.quick else (100_000, 1_000)
    tmp = Path(tempfile.mkdtemp(prefix="bench-central-"))
    counter = iter(range(10**6))

    def sqlite_url() -> str:
        return f"sqlite:///{tmp / f'run{next(counter)}.sqlite'}"

    result: dict[str, Any] = {"load_average": os.getloadavg()}
    result["sqlite"] = measure(sqlite_url, n_b, n_n, args.batch, 5)
    print("sqlite", result["sqlite"])
    pg = _postgres(args.pg_url)
    if pg is not None:
        url_factory, stop = pg
        try:
            result["postgresql"] = measure(url_factory, n_b // 2, n_n, args.batch, 5)
            print("postgresql", result["postgresql"])
        finally:
            stop()
    else:
        result["postgresql"] = "not measured: no PostgreSQL server binaries (make system-deps)"
    result["targets"] = {"sqlite_events_per_s": 20_000, "ratio": 20}
    write_result("bench_central_ingest", result)


def _postgres(url: str | None) -> tuple[Any, Any] | None:
    import psycopg

    counter = iter(range(10**6))
    if url is None:
        try:
            from tests.store._postgres import postgres_cluster, postgres_missing
        except ImportError:
            return None
        if postgres_missing():
            return None
        ctx = postgres_cluster()
        cluster = ctx.__enter__()
        base = cluster.url

        def stop() -> None:
            ctx.__exit__(None, None, None)
    else:
        base = url

        def stop() -> None:
            pass

    def make() -> str:
        name = f"bench_{os.getpid()}_{next(counter)}"
        plain = base.replace("postgresql+psycopg://", "postgresql://")
        with psycopg.connect(plain, autocommit=True) as conn:
            conn.execute(f"DROP DATABASE IF EXISTS {name}")
            conn.execute(f"CREATE DATABASE {name}")
        return base.rsplit("/", 1)[0] + "/" + name

    return make, stop


if __name__ == "__main__":
    main()
