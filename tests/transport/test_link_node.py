"""NodeLink against a real CentralLink: order, acks, live positions, reconnects, reboots."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("zmq")

from thermokit import InvalidInputError
from thermokit.transport import (
    AckBook,
    CentralLink,
    NodeLink,
    Outbox,
    new_keypair,
    pb,
)


class FakeCentral(threading.Thread):
    """A central without a database: AckBook bookkeeping, everything kept in memory."""

    def __init__(self, bind: str, root: Path) -> None:
        super().__init__(daemon=True)
        self.link = CentralLink(bind, self.server_keys(root), root / "allow")
        self.book = AckBook()
        self.stored: list[tuple[int, int, str]] = []
        self.live: list[int] = []
        self.stop = threading.Event()

    @staticmethod
    def server_keys(root: Path):
        from thermokit.transport import load_keypair

        return load_keypair(root / "central" / "central.key_secret")

    def run(self) -> None:
        while not self.stop.is_set():
            got = self.link.receive(20)
            epochs: dict[str, set[int]] = {}
            for m in got:
                e = m.envelope
                if e.WhichOneof("payload") == "live_positions":
                    self.live.append(e.seq)
                    continue
                epochs.setdefault(m.node_id, set()).add(e.boot_epoch)
                if self.book.is_new(m.node_id, e.boot_epoch, e.seq):
                    self.stored.append((e.boot_epoch, e.seq, e.WhichOneof("payload")))
                    self.book.mark_stored(m.node_id, e.boot_epoch, [e.seq])
                    if e.WhichOneof("payload") == "data_lost":
                        dl = e.data_lost
                        self.book.mark_lost(
                            m.node_id, dl.boot_epoch, [(r.first, r.last) for r in dl.seq_ranges]
                        )
            for node, eps in epochs.items():
                self.link.send_ack(node, self.book.acks(node, eps))
        self.link.close()

    def halt(self) -> None:
        self.stop.set()
        self.join(5)


@pytest.fixture
def setup(tmp_path: Path):
    server = new_keypair("central", tmp_path / "central")
    node = new_keypair("n1", tmp_path / "node")
    (tmp_path / "allow").mkdir()
    (tmp_path / "allow" / "n1.key").write_bytes((tmp_path / "node" / "n1.key").read_bytes())
    return tmp_path, server, node


def _ooi(i: int) -> pb.OoiBatch:
    return pb.OoiBatch(time_s=float(i), frame_index=i, frame="site")


def _wait(cond, timeout_s: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


def test_messages_arrive_once_in_order_and_the_outbox_drains(setup):
    root, server, node = setup
    central = FakeCentral("tcp://127.0.0.1:0", root)
    central.start()
    with (
        Outbox(root / "ob.sqlite", "n1", durable=False) as ob,
        NodeLink(central.link.endpoint, ob, node, server.public, compression="zstd") as link,
    ):
        seqs = [link.send(_ooi(i), float(i)) for i in range(200)]
        assert link.wait_drained(10)
        st = link.stats()
    central.halt()
    assert [s for _, s, _ in central.stored] == seqs
    assert st.acks >= 1 and st.outbox_messages == 0 and st.clock_offset_s is not None


def test_live_positions_are_latest_only_and_not_stored(setup):
    root, server, node = setup
    central = FakeCentral("tcp://127.0.0.1:0", root)
    central.start()
    with Outbox(root / "ob.sqlite", "n1", durable=False) as ob:
        link = NodeLink(central.link.endpoint, ob, node, server.public)
        for i in range(50):  # before the link runs: only the newest survives
            link.send_live(pb.LivePositions(time_s=float(i), frame="site"), float(i))
        assert len(ob) == 0
        link.start()
        assert _wait(lambda: central.live)
        link.close()
        with pytest.raises(InvalidInputError, match="LivePositions"):
            link.send_live(_ooi(0), 0.0)  # type: ignore[arg-type]
    central.halt()
    assert central.live == [50]
    assert link.stats().live_replaced == 49


def test_central_restart_mid_stream_loses_and_doubles_nothing(setup):
    root, server, node = setup
    central = FakeCentral("tcp://127.0.0.1:0", root)
    central.start()
    endpoint = central.link.endpoint
    with Outbox(root / "ob.sqlite", "n1", durable=False) as ob:
        link = NodeLink(endpoint, ob, node, server.public, resend_after_s=0.3).start()
        for i in range(100):
            link.send(_ooi(i), float(i))
        central.halt()  # the central goes away with messages in flight
        book, stored = central.book, central.stored
        for i in range(100, 200):
            link.send(_ooi(i), float(i))
        central = FakeCentral(endpoint, root)  # restarted, same port, its state persisted
        central.book, central.stored = book, stored
        central.start()
        assert link.wait_drained(20)
        link.close()
    central.halt()
    assert sorted(s for _, s, _ in central.stored) == list(range(1, 201))


def test_node_reboot_resends_the_old_epoch_then_the_new(setup):
    root, server, node = setup
    with Outbox(root / "ob.sqlite", "n1", durable=False) as ob:  # central down: nothing acked
        for i in range(5):
            ob.append(_ooi(i), float(i))
    central = FakeCentral("tcp://127.0.0.1:0", root)
    central.start()
    with Outbox(root / "ob.sqlite", "n1", durable=False) as ob:  # after the reboot
        assert ob.boot_epoch == 2
        with NodeLink(central.link.endpoint, ob, node, server.public) as link:
            link.send(_ooi(9), 9.0)
            assert link.wait_drained(10)
    central.halt()
    assert [(e, s) for e, s, _ in central.stored] == [
        (1, 1),
        (1, 2),
        (1, 3),
        (1, 4),
        (1, 5),
        (2, 1),
    ]


def test_cut_link_with_a_full_outbox_reports_data_lost_and_still_drains(setup):
    root, server, node = setup
    central = FakeCentral("tcp://127.0.0.1:0", root)
    central.start()
    with Outbox(root / "ob.sqlite", "n1", capacity_bytes=4096, durable=False) as ob:
        link = NodeLink(central.link.endpoint, ob, node, server.public).start()
        link.disconnect()
        batch = pb.OoiBatch(time_s=0.0, frame_index=0, frame="site")
        for k in range(5):
            batch.oois.add(id=k, object_class=pb.OBJECT_CLASS_CAR, track_id=k).position.x_m = k
        sent = [link.send(batch, 0.0) for _ in range(150)]
        assert ob.stats().dropped_messages > 0
        link.connect()
        assert link.wait_drained(10)  # the Ack moved past the declared gap
        link.close()
    central.halt()
    kinds = [k for _, _, k in central.stored]
    assert "data_lost" in kinds
    assert central.book.contiguous("n1", 1) >= max(sent)


def test_bad_arguments(setup):
    root, server, node = setup
    with Outbox(root / "ob.sqlite", "n1", durable=False) as ob:
        with pytest.raises(InvalidInputError, match="no secret key"):
            NodeLink("tcp://127.0.0.1:1", ob, type(node)(node.name, node.public), server.public)
        other = new_keypair("n2", root / "node")
        with pytest.raises(InvalidInputError, match="takes the node id from the key"):
            NodeLink("tcp://127.0.0.1:1", ob, other, server.public)
        with pytest.raises(InvalidInputError, match="window"):
            NodeLink("tcp://127.0.0.1:1", ob, node, server.public, window=0)
