"""The central store on SQLite and on a real PostgreSQL server."""

from __future__ import annotations

import time

import pytest
from sqlalchemy import create_engine, text

from thermokit import InvalidInputError
from thermokit.store import SCHEMA_VERSION, SchemaError, Store, StoreUnavailableError
from thermokit.transport import Incoming, decode_envelope, encode_envelope, pb

T0 = 1_700_000_000_000_000_000


def _inc(node: str, seq: int, payload, *, epoch: int = 1, wall: int | None = None) -> Incoming:
    data = encode_envelope(
        payload, node_id=node, boot_epoch=epoch, seq=seq, sensor_time_s=float(seq),
        wall_time_unix_ns=T0 + seq * 1_000_000_000 if wall is None else wall,
    )  # fmt: skip
    return Incoming(node, decode_envelope(data), len(data), time.time_ns())


def _event(kind=pb.EVENT_KIND_ENTER, track=1, n=1) -> pb.EventBatch:
    b = pb.EventBatch()
    for i in range(n):
        e = b.events.add(kind=kind, time_s=1.0, track_id=track + i, rule="gate", frame="site",
                         object_class=pb.OBJECT_CLASS_PERSON)  # fmt: skip
        e.position.x_m, e.position.y_m = 2.0 + i, 3.0
        e.wgs84.lat_deg, e.wgs84.lon_deg = 48.1, 11.5
    return b


def _oois(n: int) -> pb.OoiBatch:
    b = pb.OoiBatch(time_s=1.0, frame_index=7, frame="site")
    for k in range(n):
        o = b.oois.add(id=k, object_class=pb.OBJECT_CLASS_CAR, track_id=k, confidence=0.9)
        o.position.x_m = float(k)
        o.temperature.min_c, o.temperature.mean_c, o.temperature.max_c = 20.0, 25.0, 30.0
    return b


def test_ingest_stores_each_message_once_and_acks_cumulatively(store_url):
    with Store(store_url) as store:
        r = store.ingest([_inc("a", s, _event(track=s)) for s in (1, 2, 4)])
        assert (r.stored, r.duplicates, r.events) == (3, 0, 3)
        assert r.acks == {"a": {1: 2}}  # 3 is missing
        r = store.ingest([_inc("a", 2, _event(track=2)), _inc("a", 3, _event(track=3))])
        assert (r.stored, r.duplicates) == (1, 1)
        assert r.acks == {"a": {1: 4}}
        rows = store.events()
        assert [(e["seq"], e["track_id"]) for e in rows] == [(1, 1), (2, 2), (3, 3), (4, 4)]
        assert rows[0]["kind"] == "enter" and rows[0]["lat_deg"] == pytest.approx(48.1)


def test_a_foreign_multi_event_batch_stores_each_event_once(store_url):
    with Store(store_url) as store:
        store.ingest([_inc("a", 1, _event(n=3)), _inc("a", 1, _event(n=3))])
        rows = store.events()
        assert [(e["seq"], e["event_index"]) for e in rows] == [(1, 0), (1, 1), (1, 2)]


def test_ack_state_survives_a_restart_of_the_central(store_url):
    with Store(store_url) as store:
        store.ingest([_inc("a", s, _event(track=s)) for s in (1, 2, 3, 5)])
    with Store(store_url) as store:  # a new process: the bookkeeping comes from the tables
        r = store.ingest([_inc("a", 3, _event(track=3)), _inc("a", 5, _event(track=5))])
        assert (r.stored, r.duplicates) == (0, 2)
        assert r.acks == {"a": {1: 3}}
        r = store.ingest([_inc("a", 4, _event(track=4))])
        assert r.acks == {"a": {1: 5}}
        assert store.counts()["events"] == 5


def test_data_lost_moves_the_ack_past_the_gap_and_is_recorded(store_url):
    lost = pb.DataLost(boot_epoch=1, reason=pb.LOSS_REASON_OUTBOX_FULL, ooi_batches=3, oois=9,
                       bytes=300, first_sensor_time_s=2.0, last_sensor_time_s=4.0)  # fmt: skip
    lost.seq_ranges.add(first=2, last=4)
    with Store(store_url) as store:
        r = store.ingest([_inc("a", 1, _oois(2)), _inc("a", 5, lost)])
        assert r.acks == {"a": {1: 5}}
        (report,) = store.data_lost()
        assert report["seq_ranges"] == [[2, 4]] and report["reason"] == "outbox_full"
        (ev,) = store.events(kind="data_lost")
        assert ev["attributes"]["oois"] == 9
    with Store(store_url) as store:
        assert store.ingest([_inc("a", 6, _oois(1))]).acks == {"a": {1: 6}}


def test_oois_health_and_live_positions(store_url):
    health = pb.Health(period_s=1.0, uptime_s=10.0, cpu_percent=42.0, outbox_messages=3,
                       disk_free_bytes=10**9, queue_depth=2, clock_offset_s=0.25)  # fmt: skip
    health.cameras.add(camera_id="t0", frames=100, dropped_frames=4, queue_depth=5)
    health.cameras.add(camera_id="t1", frames=100, dropped_frames=1)

    def live(seq: int, x: float) -> Incoming:
        lp = pb.LivePositions(time_s=float(seq), frame="site")
        p = lp.positions.add(track_id=7, object_class=pb.OBJECT_CLASS_PERSON)
        p.position.x_m = x
        return _inc("a", seq, lp)

    with Store(store_url) as store:
        r = store.ingest([_inc("a", 1, _oois(3)), _inc("a", 2, health), live(5, 5.0),
                          live(4, 4.0)])  # fmt: skip
        assert (r.oois, r.live) == (3, 1)
        assert r.acks == {"a": {1: 2}}  # live positions are not acknowledged
        assert [o["x_m"] for o in store.oois()] == [0.0, 1.0, 2.0]
        (node,) = store.nodes()
        assert node["cpu_percent"] == 42.0 and node["dropped_frames"] == 5
        assert node["queue_depth"] == 5 and node["clock_offset_s"] == 0.25
        assert [c["camera_id"] for c in node["cameras"]] == ["t0", "t1"]
        assert [p["x_m"] for p in store.live_positions()] == [5.0]
        store.ingest([live(3, 3.0)])  # older than the one stored: ignored
        assert [p["x_m"] for p in store.live_positions()] == [5.0]
        store.ingest([live(6, 6.0)])
        assert [p["x_m"] for p in store.live_positions("a")] == [6.0]


def test_event_queries_by_time_node_and_kind(store_url):
    with Store(store_url) as store:
        store.ingest(
            [_inc("a", s, _event(pb.EVENT_KIND_ENTER if s % 2 else pb.EVENT_KIND_LEAVE, s))
             for s in range(1, 11)]
            + [_inc("b", s, _event(track=100 + s)) for s in range(1, 4)]
        )  # fmt: skip
        t = lambda s: T0 + s * 1_000_000_000  # noqa: E731
        assert len(store.events(since_unix_ns=t(3), until_unix_ns=t(6))) == 3 + 1  # a: 3-5, b: 3
        assert {e["node_id"] for e in store.events(node_id="b")} == {"b"}
        assert len(store.events(node_id="a", kind="leave")) == 5
        assert len(store.events(kind=["enter", "leave"], limit=4)) == 4
        first = store.events(limit=2)
        assert store.events(after_id=first[-1]["id"], limit=1)[0]["id"] > first[-1]["id"]


def test_schema_is_versioned(store_url):
    with Store(store_url) as store, store.engine.begin() as conn:
        assert conn.execute(text("SELECT version FROM schema_version")).scalar() == (SCHEMA_VERSION)
        conn.execute(text("UPDATE schema_version SET version = 99"))
    with pytest.raises(SchemaError, match="update thermokit"):
        Store(store_url)


def test_a_database_that_is_not_a_store_is_refused(tmp_path):
    url = f"sqlite:///{tmp_path / 'other.sqlite'}"
    with create_engine(url).begin() as conn:
        conn.execute(text("CREATE TABLE customers (id INTEGER)"))
    with pytest.raises(SchemaError, match="not a thermokit store"):
        Store(url)


def test_bad_urls(tmp_path):
    with pytest.raises(InvalidInputError, match="sqlite:/// and postgresql"):
        Store("mysql://localhost/db")
    with pytest.raises(InvalidInputError, match="does not exist"):
        Store(f"sqlite:///{tmp_path / 'missing' / 'x.sqlite'}")
    with pytest.raises(InvalidInputError, match="non-empty string"):
        Store("")
    with pytest.raises(StoreUnavailableError, match="database server runs"):
        Store("postgresql+psycopg://postgres@127.0.0.1:1/none")


def test_the_database_going_away_and_coming_back(pg_cluster):
    url = pg_cluster.new_database()
    with Store(url) as store:
        store.ingest([_inc("a", 1, _event(track=1))])
        pg_cluster.stop()
        try:
            with pytest.raises(StoreUnavailableError, match="nothing was acknowledged"):
                store.ingest([_inc("a", 2, _event(track=2))])
        finally:
            pg_cluster.start()
        r = store.ingest([_inc("a", 2, _event(track=2))])  # the same batch again
        assert (r.stored, r.acks) == (1, {"a": {1: 2}})
        assert store.counts()["events"] == 2
