"""Schema version 2: acknowledgements, the upgrade from version 1, the dashboard's event pages."""

from __future__ import annotations

import time

import pytest
from sqlalchemy import create_engine, inspect, text

from thermokit import InvalidInputError
from thermokit.store import MIGRATIONS, SCHEMA_VERSION, Store, UnknownEventError
from thermokit.transport import Incoming, decode_envelope, encode_envelope, pb

T0 = 1_700_000_000_000_000_000
KINDS = {"enter": pb.EVENT_KIND_ENTER, "cross": pb.EVENT_KIND_CROSS}
CLASSES = {"person": pb.OBJECT_CLASS_PERSON, "car": pb.OBJECT_CLASS_CAR}


def _inc(node: str, seq: int, kind: str, rule: str, cls: str) -> Incoming:
    b = pb.EventBatch()
    b.events.add(kind=KINDS[kind], time_s=float(seq), track_id=seq, rule=rule, frame="site",
                 object_class=CLASSES[cls])  # fmt: skip
    data = encode_envelope(
        b, node_id=node, boot_epoch=1, seq=seq, sensor_time_s=float(seq),
        wall_time_unix_ns=T0 + seq * 1_000_000_000,
    )  # fmt: skip
    return Incoming(node, decode_envelope(data), len(data), time.time_ns())


#: What the fixture sends: (node, seq, kind, zone, class); ground truth for the filters.
SENT = [
    (node, seq, kind, rule, cls)
    for seq in range(1, 31)
    for node, kind, rule, cls in [
        ("a" if seq % 3 else "b", "enter" if seq % 2 else "cross",
         "gate" if seq % 5 else "yard", "person" if seq % 4 else "car"),
    ]
]  # fmt: skip


@pytest.fixture
def store(store_url):
    with Store(store_url) as st:
        st.ingest([_inc(*row) for row in SENT])
        yield st


def test_acknowledge_stores_who_and_when_and_keeps_the_first(store):
    ev = store.event_page(limit=1)[0]
    t0 = time.time_ns()
    ack = store.acknowledge(ev["id"], "alice", note="checked on camera")
    t1 = time.time_ns()
    assert ack["new"] and ack["operator"] == "alice" and ack["note"] == "checked on camera"
    assert t0 <= ack["acknowledged_unix_ns"] <= t1
    again = store.acknowledge(ev["id"], "bob")
    assert not again["new"] and again["operator"] == "alice"
    assert again["acknowledged_unix_ns"] == ack["acknowledged_unix_ns"]
    row = store.event_page(limit=1)[0]
    assert (row["acknowledged_by"], row["acknowledged_unix_ns"]) == (
        "alice",
        ack["acknowledged_unix_ns"],
    )
    assert [a["event_id"] for a in store.acknowledgements()] == [ev["id"]]
    assert store.counts()["acknowledgements"] == 1


def test_acknowledge_refuses_an_unknown_event_and_bad_names(store):
    with pytest.raises(UnknownEventError, match="no event with id 999999"):
        store.acknowledge(999_999, "alice")
    ev = store.event_page(limit=1)[0]
    with pytest.raises(InvalidInputError, match="1-128 characters"):
        store.acknowledge(ev["id"], "")
    with pytest.raises(InvalidInputError, match="at most 1000"):
        store.acknowledge(ev["id"], "alice", note="x" * 1001)
    with pytest.raises(InvalidInputError, match="at least 1"):
        store.event_page(limit=0)


def test_event_pages_filter_and_page_newest_first(store):
    want = [r for r in SENT if r[0] == "a" and r[2] == "enter"]
    got = store.event_page(node_id="a", kind="enter", limit=1000)
    assert [e["seq"] for e in got] == sorted((r[1] for r in want), reverse=True)
    assert store.count_events(node_id="a", kind="enter") == len(want)
    for col, idx, value in (("rule", 3, "yard"), ("object_class", 4, "car")):
        rows = store.event_page(**{col: value}, limit=1000)
        assert sorted(e["seq"] for e in rows) == [r[1] for r in SENT if r[idx] == value]
    # Keyset pages of 7: together every event once, newest first.
    seen, before = [], None
    while True:
        page = store.event_page(limit=7, before_id=before)
        seen += [e["seq"] for e in page]
        if len(page) < 7:
            break
        before = page[-1]["id"]
    assert seen == sorted((r[1] for r in SENT), reverse=True)
    # Time range and acknowledgement state.
    rows = store.event_page(since_unix_ns=T0 + 10 * 10**9, until_unix_ns=T0 + 20 * 10**9)
    assert sorted(e["seq"] for e in rows) == list(range(10, 20))
    first = store.event_page(limit=1)[0]
    store.acknowledge(first["id"], "alice")
    assert [e["id"] for e in store.event_page(acknowledged=True)] == [first["id"]]
    assert store.count_events(acknowledged=False) == len(SENT) - 1
    assert store.max_event_id() == first["id"]
    facets = store.event_facets()
    assert facets == {"node_id": ["a", "b"], "kind": ["cross", "enter"],
                      "object_class": ["car", "person"], "rule": ["gate", "yard"]}  # fmt: skip


def test_a_version_1_store_is_upgraded_and_keeps_its_events(tmp_path):
    url = f"sqlite:///{tmp_path / 'v1.sqlite'}"
    with Store(url) as st:
        st.ingest([_inc(*row) for row in SENT[:3]])
    # Make it the version-1 database the previous release wrote: no acknowledgements table.
    engine = create_engine(url)
    with engine.begin() as conn:
        conn.exec_driver_sql("DROP TABLE acknowledgements")
        conn.exec_driver_sql("UPDATE schema_version SET version = 1")
    engine.dispose()
    assert len(MIGRATIONS) == SCHEMA_VERSION
    with Store(url) as st:  # opening migrates 1 → 2
        assert st.count_events() == 3
        ack = st.acknowledge(st.max_event_id(), "alice")
        assert ack["new"]
    engine = create_engine(url)
    with engine.connect() as conn:
        assert conn.execute(text("SELECT version FROM schema_version")).scalar() == SCHEMA_VERSION
        assert "acknowledgements" in inspect(conn).get_table_names()
    engine.dispose()
    assert SCHEMA_VERSION == 2
