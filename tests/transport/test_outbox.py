"""The node's on-disk outbox: boot epochs, order, acks, bounded size with DataLost."""

from __future__ import annotations

import pytest

from thermokit import InvalidInputError, ThermokitIOError
from thermokit.transport import Outbox, decode_envelope, pb


def _ooi(n: int, i: int = 0) -> pb.OoiBatch:
    b = pb.OoiBatch(time_s=float(i), frame_index=i, frame="site")
    for k in range(n):
        o = b.oois.add(id=k, object_class=pb.OBJECT_CLASS_PERSON, track_id=k, confidence=0.5)
        o.position.x_m = float(k)
    return b


def _event(i: int) -> pb.EventBatch:
    b = pb.EventBatch()
    b.events.add(kind=pb.EVENT_KIND_ENTER, time_s=float(i), track_id=i, rule="z", frame="site")
    return b


def test_boot_epoch_increments_and_messages_survive_a_reboot(tmp_path):
    path = tmp_path / "ob.sqlite"
    with Outbox(path, "n1") as ob:
        assert ob.boot_epoch == 1
        seqs = [ob.append(_ooi(1, i), float(i)) for i in range(3)]
        assert seqs == [1, 2, 3]
        ob.ack(1, 1)
    with Outbox(path, "n1") as ob:  # the node rebooted
        assert ob.boot_epoch == 2
        assert ob.append(_event(0), 0.0) == 1  # seq restarts per epoch
        left = ob.unsent(None, 10)
        assert [(m.boot_epoch, m.seq) for m in left] == [(1, 2), (1, 3), (2, 1)]
        env = decode_envelope(left[0].data)  # the stored bytes are the envelope itself
        assert (env.node_id, env.boot_epoch, env.seq) == ("n1", 1, 2)
        assert env.WhichOneof("payload") == "ooi_batch"


def test_unsent_after_cursor_and_ack(tmp_path):
    with Outbox(tmp_path / "ob.sqlite", "n1") as ob:
        for i in range(10):
            ob.append(_ooi(0, i), float(i))
        assert [m.seq for m in ob.unsent((1, 4), 3)] == [5, 6, 7]
        assert ob.ack(1, 6) == 6
        assert ob.ack(1, 6) == 0  # an old Ack again deletes nothing
        assert len(ob) == 4
        assert ob.stats().messages == 4


def test_live_positions_are_never_stored(tmp_path):
    with Outbox(tmp_path / "ob.sqlite", "n1") as ob:
        with pytest.raises(InvalidInputError, match="send_live"):
            ob.append(pb.LivePositions(time_s=0.0, frame="site"), 0.0)
        assert len(ob) == 0


def test_bad_capacity_and_corrupt_file(tmp_path):
    with pytest.raises(InvalidInputError, match="at least 4096"):
        Outbox(tmp_path / "a.sqlite", "n1", capacity_bytes=100)
    bad = tmp_path / "bad.sqlite"
    bad.write_bytes(b"this is not an sqlite file at all" * 200)
    with pytest.raises(ThermokitIOError, match="move the file away"):
        Outbox(bad, "n1")


def test_full_outbox_drops_oldest_ooi_batches_first_and_reports_them(tmp_path):
    cap = 8192
    with Outbox(tmp_path / "ob.sqlite", "n1", capacity_bytes=cap, durable=False) as ob:
        events = [ob.append(_event(i), float(i)) for i in range(3)]
        kinds: dict[int, str] = dict.fromkeys(events, "event_batch")
        for i in range(200):
            seq = ob.append(_ooi(4, i), 100.0 + i)
            kinds[seq] = "ooi_batch"
        st = ob.stats()
        assert st.bytes <= cap + 512  # DataLost reports may overshoot a little
        assert st.dropped_messages > 0
        left = {(m.seq, m.kind) for m in ob.unsent(None, 10_000)}
        assert all((s, "event_batch") in left for s in events)  # events kept longest
        reports = [m for m in ob.unsent(None, 10_000) if m.kind == "data_lost"]
        assert reports
        declared = set()
        for m in reports:
            dl = decode_envelope(m.data).data_lost
            assert dl.reason == pb.LOSS_REASON_OUTBOX_FULL and dl.events == 0
            for r in dl.seq_ranges:
                declared.update(range(r.first, r.last + 1))
        present = {s for s, _ in left}
        dropped = {s for s in kinds if s not in present}
        assert declared == dropped  # every dropped seq is declared, nothing else
        assert min(dropped) == 4  # the oldest OOI batch went first
        assert st.dropped_messages == len(dropped)


def test_events_go_only_when_no_ooi_batch_is_left(tmp_path):
    with Outbox(tmp_path / "ob.sqlite", "n1", capacity_bytes=4096, durable=False) as ob:
        for i in range(300):
            ob.append(_event(i), float(i))
        reports = [decode_envelope(m.data).data_lost for m in ob.unsent(None, 10_000)
                   if m.kind == "data_lost"]  # fmt: skip
        assert sum(r.events for r in reports) == ob.stats().dropped_messages
        assert ob.stats().bytes <= 4096 + 512
