"""Who may connect to a central, modelled on pyzmq's own ``zmq/tests/test_auth.py``.

A real ROUTER behind a ``ThreadAuthenticator`` on 127.0.0.1; clients are real DEALERs.
Unknown keys, a wrong server key and plaintext clients never get a frame through; a node
claiming another's id is rejected and counted; replays are de-duplicated by the store;
fuzzed frames are rejected and counted and the central keeps serving.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

zmq = pytest.importorskip("zmq")

from thermokit.transport import (  # noqa: E402
    CentralLink,
    KeyPair,
    LinkError,
    encode_envelope,
    load_allow_list,
    new_keypair,
    pack_frame,
    pb,
)


class Keys:
    def __init__(self, root: Path) -> None:
        self.server = new_keypair("central", root / "central")
        self.a = new_keypair("node-a", root / "nodes")
        self.b = new_keypair("node-b", root / "nodes")
        self.stranger = new_keypair("node-x", root / "strangers")
        self.allow = root / "allow"
        self.allow.mkdir()
        for n in ("node-a", "node-b"):
            (self.allow / f"{n}.key").write_bytes((root / "nodes" / f"{n}.key").read_bytes())


@pytest.fixture
def keys(tmp_path: Path) -> Keys:
    return Keys(tmp_path)


@pytest.fixture
def central(keys: Keys):
    link = CentralLink("tcp://127.0.0.1:0", keys.server, keys.allow)
    yield link
    link.close()


@pytest.fixture
def ctx():
    c = zmq.Context()
    yield c
    c.destroy(linger=0)


def _client(ctx, endpoint: str, pair: KeyPair | None, server_public: bytes | None):
    sock = ctx.socket(zmq.DEALER)
    sock.linger = 0
    if pair is not None:
        sock.curve_secretkey = pair.secret
        sock.curve_publickey = pair.public
        sock.curve_serverkey = server_public
    sock.connect(endpoint)
    return sock


def _frame(node_id: str, seq: int = 1) -> bytes:
    batch = pb.OoiBatch(time_s=float(seq), frame_index=seq, frame="site")
    env = encode_envelope(batch, node_id=node_id, boot_epoch=1, seq=seq, sensor_time_s=0.0)
    return pack_frame([env], "zlib")


def _drain(central: CentralLink, seconds: float) -> list:
    out: list = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        out += central.receive(50)
    return out


def test_allowed_node_gets_through_with_its_key_name_as_identity(central, keys, ctx):
    sock = _client(ctx, central.endpoint, keys.a, keys.server.public)
    sock.send(_frame("node-a"))
    got = _drain(central, 1.0)
    assert [(m.node_id, m.envelope.seq) for m in got] == [("node-a", 1)]
    assert central.send_ack("node-a", {1: 1})
    assert sock.poll(2000)
    assert sock.recv()  # the Ack came back over the same connection


def test_unknown_key_is_refused(central, keys, ctx):
    sock = _client(ctx, central.endpoint, keys.stranger, keys.server.public)
    sock.send(_frame("node-x"))
    assert _drain(central, 1.0) == []
    assert central.stats.frames == 0


def test_wrong_server_key_is_refused(central, keys, ctx):
    impostor = new_keypair("central", keys.allow.parent / "impostor")
    sock = _client(ctx, central.endpoint, keys.a, impostor.public)
    sock.send(_frame("node-a"))
    assert _drain(central, 1.0) == []
    assert central.stats.frames == 0


def test_plaintext_client_is_refused(central, ctx):
    sock = _client(ctx, central.endpoint, None, None)
    sock.send(_frame("node-a"))
    assert _drain(central, 1.0) == []
    assert central.stats.frames == 0


def test_node_claiming_another_id_is_rejected_and_counted(central, keys, ctx):
    sock = _client(ctx, central.endpoint, keys.a, keys.server.public)
    sock.send(_frame("node-b"))
    sock.send(_frame("node-a", 2))
    got = _drain(central, 1.0)
    assert [(m.node_id, m.envelope.node_id) for m in got] == [("node-a", "node-a")]
    assert central.stats.rejected["identity"] == 1
    assert central.stats.rejected_by_node["node-a"] == 1


def test_key_removed_from_the_allow_list_no_longer_connects(central, keys, ctx):
    (keys.allow / "node-b.key").unlink()
    assert central.reload_allow_list() == 1
    sock = _client(ctx, central.endpoint, keys.b, keys.server.public)
    sock.send(_frame("node-b"))
    assert _drain(central, 1.0) == []


def test_two_centrals_on_one_port(central, keys):
    with pytest.raises(LinkError, match="in use"):
        CentralLink(central.endpoint, keys.server, keys.allow)


def test_allow_list_errors(tmp_path, keys):
    from thermokit import ThermokitIOError

    with pytest.raises(ThermokitIOError, match="does not exist"):
        load_allow_list(tmp_path / "missing")
    (keys.allow / "copy.key").write_bytes((keys.allow / "node-a.key").read_bytes())
    with pytest.raises(ThermokitIOError, match="same public key"):
        load_allow_list(keys.allow)


def test_bad_key_names_and_existing_pairs(tmp_path):
    from thermokit import InvalidInputError, ThermokitIOError

    with pytest.raises(InvalidInputError, match="becomes the node_id"):
        new_keypair("-bad name", tmp_path)
    new_keypair("n1", tmp_path)
    with pytest.raises(ThermokitIOError, match="--overwrite"):
        new_keypair("n1", tmp_path)
    assert new_keypair("n1", tmp_path, overwrite=True).secret is not None


def test_replayed_frames_are_stored_once(central, keys, ctx, tmp_path):
    pytest.importorskip("sqlalchemy")
    from thermokit.store import Store

    sock = _client(ctx, central.endpoint, keys.a, keys.server.public)
    frame = _frame("node-a", 1)
    for _ in range(3):
        sock.send(frame)
    got = _drain(central, 1.0)
    assert len(got) == 3  # the link passes replays on ...
    with Store(f"sqlite:///{tmp_path / 's.sqlite'}") as store:
        result = store.ingest(got)  # ... the store keeps the first copy
        assert (result.stored, result.duplicates) == (1, 2)
        assert result.acks == {"node-a": {1: 1}}
        assert store.counts()["messages"] == 1


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(garbage=st.lists(st.binary(min_size=0, max_size=200), min_size=1, max_size=4))
def test_fuzzed_frames_are_rejected_and_counted_and_the_central_keeps_serving(
    central, keys, ctx, garbage
):
    sock = _client(ctx, central.endpoint, keys.a, keys.server.public)
    before = sum(central.stats.rejected.values())
    for g in garbage:
        sock.send(g)
        sock.send(b"TK\x01\x00" + g)
    sock.send(_frame("node-a", 7))
    got: list = []
    deadline = time.monotonic() + 5
    while not any(m.envelope.seq == 7 for m in got) and time.monotonic() < deadline:
        got += central.receive(50)
    assert any(m.envelope.seq == 7 for m in got)  # still serving
    assert [m.envelope.seq for m in got] == [7]
    assert sum(central.stats.rejected.values()) - before == 2 * len(garbage)
    sock.close()


def test_wrong_schema_version_and_oversized_frames_are_rejected_and_counted(central, keys, ctx):
    sock = _client(ctx, central.endpoint, keys.a, keys.server.public)
    env = pb.Envelope(schema_version=2, node_id="node-a", boot_epoch=1, seq=1)
    env.ooi_batch.frame = "site"
    sock.send(pack_frame([env.SerializeToString()], "none"))
    sock.send(pack_frame([b"\0" * (5 << 20)], "zlib"))  # 5 MiB once decompressed
    sock.send(_frame("node-a", 3))
    got = _drain(central, 1.5)
    assert [m.envelope.seq for m in got] == [3]
    assert central.stats.rejected["schema_version"] == 1
    assert central.stats.rejected["too_large"] == 1


def test_rate_limit_per_node_drops_frames_unacknowledged_and_counts_them(keys, ctx):
    link = CentralLink("tcp://127.0.0.1:0", keys.server, keys.allow, rate_limit_per_s=0.01,
                       burst=2)  # fmt: skip
    try:
        sock = _client(ctx, link.endpoint, keys.a, keys.server.public)
        for seq in range(1, 6):
            sock.send(_frame("node-a", seq))
        got = _drain(link, 1.5)
        assert [m.envelope.seq for m in got] == [1, 2]
        assert link.stats.rejected["rate_limited"] == 3
    finally:
        link.close()
