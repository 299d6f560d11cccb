"""The central's cumulative-ack bookkeeping."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from thermokit.transport import AckBook


def test_contiguous_prefix_and_duplicates():
    book = AckBook()
    assert book.is_new("a", 1, 1)
    book.mark_stored("a", 1, [1, 2, 4])
    assert book.contiguous("a", 1) == 2
    assert not book.is_new("a", 1, 2) and not book.is_new("a", 1, 4) and book.is_new("a", 1, 3)
    book.mark_stored("a", 1, [3])
    assert book.acks("a", [1]) == {1: 4}
    assert book.acks("a", [2]) == {}  # nothing of epoch 2 yet: no entry
    assert book.acks("b", [1]) == {}


def test_declared_lost_ranges_move_the_ack_past_a_gap():
    book = AckBook()
    book.mark_stored("a", 1, [1, 2, 10, 11])
    book.mark_lost("a", 1, [(3, 9)])
    assert book.contiguous("a", 1) == 11
    book.set_contiguous("a", 2, 5)
    assert book.contiguous("a", 2) == 5 and not book.is_new("a", 2, 5)


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 60), st.data())
def test_any_arrival_order_gives_the_largest_complete_prefix(n, data):
    seqs = list(range(1, n + 1))
    lost_upto = data.draw(st.integers(0, n))
    lost = [(a, a) for a in seqs if a <= lost_upto and data.draw(st.booleans())]
    arrived = data.draw(st.permutations(seqs))
    missing = data.draw(st.sets(st.sampled_from(seqs))) if seqs else set()
    book = AckBook()
    got = set()
    for s in arrived:
        if s in missing:
            continue
        book.mark_stored("n", 1, [s])
        got.add(s)
    book.mark_lost("n", 1, lost)
    covered = got | {a for a, _ in lost}
    expect = 0
    while expect + 1 in covered:
        expect += 1
    assert book.contiguous("n", 1) == expect
